"""CLI commands for single bridges: ``bridge``, ``tables build|info`` and ``cycle``."""

from __future__ import annotations

import math

import click


def register(group: click.Group) -> None:
    """Add this module's commands to the ``pendular`` group."""
    group.add_command(bridge)
    group.add_command(tables)
    group.add_command(cycle)


from pendular.cli.common import InputError, echo_json, user_errors


@click.command()
@click.option("--gap", "-S", "S", type=float, default=0.0, show_default=True,
              help="Surface-to-surface gap S [R0].")
@click.option("--volume", "-V", "V", type=float, required=True, help="Bridge volume V [R0^3].")
@click.option("--theta", type=float, default=None,
              help="Contact angle [deg]: sliding contact line (beta follows).")
@click.option("--beta", type=float, default=None,
              help="Filling angle [deg]: pinned contact line (theta follows).")
@click.option("--r1", type=float, default=1.0, show_default=True, help="Radius of bead 1 [R0].")
@click.option("--r2", type=float, default=1.0, show_default=True, help="Radius of bead 2 [R0].")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@user_errors
def bridge(S, V, theta, beta, r1, r2, as_json):
    """Exact Young-Laplace bridge between two spheres.

    Give --theta (sliding contact line) or --beta (pinned contact line).
    Unequal radii use the Derjaguin scaling with xi = 2 r1 r2 / (r1 + r2).
    """
    from pendular.bridge import scaling

    from pendular.bridge import solver as _solver
    from pendular.errors import PendularError

    if (theta is None) == (beta is None):
        raise InputError("give exactly one of --theta (sliding) or --beta (pinned), in degrees")
    for name, value in (("--r1", r1), ("--r2", r2)):
        if not (scaling.R_MIN <= value <= scaling.R_MAX):
            raise InputError(f"{name} = {value!r} R0 is outside the allowed range "
                             f"[{scaling.R_MIN:g}, {scaling.R_MAX:g}] R0")
    # angles are checked here, in the unit the user typed
    if theta is not None and not (0.0 <= theta <= math.degrees(_solver.THETA_MAX)):
        raise InputError(f"--theta = {theta!r} deg is outside the allowed range "
                         f"[0, {math.degrees(_solver.THETA_MAX):g}] deg")
    if beta is not None and not (math.degrees(_solver.BETA_MIN) <= beta <= math.degrees(_solver.BETA_MAX)):
        raise InputError(f"--beta = {beta!r} deg is outside the allowed range "
                         f"[{math.degrees(_solver.BETA_MIN):.3g}, {math.degrees(_solver.BETA_MAX):g}] deg")
    xi = scaling.derjaguin_xi(r1, r2)
    try:
        if theta is not None:
            sol = scaling.solve_sliding_scaled(V, S, math.radians(theta), xi)
        else:
            sol = scaling.solve_pinned_scaled(V, S, math.radians(beta), xi)
    except (PendularError, ValueError) as exc:
        msg = _in_degrees(str(exc))
        if xi != 1.0:
            msg += f" (values of the unit-sphere bridge after Derjaguin scaling, xi = {xi:.6g})"
        raise InputError(msg) from None
    S_w = scaling.rupture_gap_willett_scaled(V, sol.theta, xi)
    try:
        S_x = scaling.rupture_gap_exact_scaled(V, sol.theta, xi)
    except ValueError:  # outside the rupture solver's domain: reported as null, never NaN
        S_x = None
    out = {
        "V": sol.V, "P": sol.P, "beta_deg": math.degrees(sol.beta), "theta_deg": math.degrees(sol.theta),
        "neck_radius": sol.r_neck, "force": sol.force,
        "rupture_gap_willett": S_w, "rupture_gap_exact": S_x,
    }
    if as_json:
        echo_json(out)
        return
    kind = "sliding (theta imposed)" if theta is not None else "pinned (beta imposed)"
    click.echo(f"capillary bridge, {kind}; radii {r1:g}, {r2:g} (xi = {xi:.6g})")
    click.echo(f"  V           = {sol.V:.10g} R0^3")
    click.echo(f"  S           = {S:.10g} R0")
    click.echo(f"  P           = {sol.P:.10g} gamma/R0   (p_liquid - p_vapour)")
    click.echo(f"  beta        = {math.degrees(sol.beta):.8g} deg   (filling angle)")
    click.echo(f"  theta       = {math.degrees(sol.theta):.8g} deg   (contact angle)")
    click.echo(f"  neck radius = {sol.r_neck:.10g} R0")
    click.echo(f"  force       = {sol.force:.10g} gamma R0   (attractive > 0)")
    exact = "not available" if S_x is None else f"{S_x:.8g} R0"
    click.echo(f"  rupture gap = {exact} exact, {S_w:.8g} R0 Willett (1 + theta/2) V^(1/3)")


_NUM = r"[-+]?(?:\d+\.?\d*(?:[eE][-+]?\d+)?|\.\d+(?:[eE][-+]?\d+)?|nan|inf)"


def _in_degrees(msg: str) -> str:
    """The solver's messages quote angles in rad; the CLI user typed degrees."""
    import re

    def deg(x: str) -> str:
        return f"{math.degrees(float(x)):.6g}"

    msg = re.sub(rf"([\[(])({_NUM}), ({_NUM})([\])]) rad\b",
                 lambda m: f"{m[1]}{deg(m[2])}, {deg(m[3])}{m[4]} deg", msg)
    return re.sub(rf"({_NUM}) rad\b", lambda m: f"{deg(m[1])} deg", msg)


@click.group()
def tables():
    """Build or inspect the cached bridge tables."""


@tables.command("build")
@click.option("--preset", type=click.Choice(["default", "fine"]), default="default", show_default=True,
              help="Grid density: default or fine; `pendular tables info` prints the P error each reaches.")
@click.option("--force", is_flag=True, help="Rebuild even if a cached table exists.")
@user_errors
def tables_build(preset, force):
    """Build the bridge table from the exact solver and cache it on disk."""
    from pendular.bridge import tables as t

    tab = t.get_table(preset, rebuild=force, progress=True)
    _print_info(t.table_info(tab))


@tables.command("info")
@click.option("--preset", type=click.Choice(["default", "fine"]), default="default", show_default=True)
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@user_errors
def tables_info(preset, as_json):
    """Print grid, domain, cache file and the measured interpolation error of a table."""
    from pendular.bridge import tables as t

    info = t.table_info(t.get_table(preset, progress=True))
    if as_json:
        echo_json(info)
    else:
        _print_info(info)


def _print_info(info: dict) -> None:
    for k, v in info.items():
        if isinstance(v, dict):
            click.echo(f"{k}:")
            for kk, vv in v.items():
                click.echo(f"  {kk:<24} {vv}")
        else:
            click.echo(f"{k:<26} {v}")


@click.command()
@click.option("--theta-r", type=float, default=7.0, show_default=True, help="Receding angle [deg].")
@click.option("--theta-a", type=float, default=32.0, show_default=True, help="Advancing angle [deg].")
@click.option("--gap", "-S", "S", type=float, default=0.0, show_default=True, help="Gap S [R0].")
@click.option("--v-min", type=float, default=0.005, show_default=True, help="Smallest volume [R0^3].")
@click.option("--v-max", type=float, default=0.05, show_default=True, help="Largest volume [R0^3].")
@click.option("--out", type=click.Path(dir_okay=False, writable=True), default="cycle.png",
              show_default=True, help="PNG file to write.")
@click.option("--json", "as_json", is_flag=True, help="Print the cycle as one JSON object.")
@user_errors
def cycle(theta_r, theta_a, S, v_min, v_max, out, as_json):
    """P-V diagram of one bridge taken through a volume cycle (hysteresis loop).

    The bridge forms advancing at theta_a with V = v_min, grows to v_max,
    shrinks back to v_min, grows to the middle and shrinks again, so that
    advancing, receding and both kinds of pinned branches appear.
    """
    from pendular.analysis.cycle import cycle_figure, volume_cycle
    from pendular.bridge import tables as t
    from pendular.config import check_output_writable
    from pendular.errors import check_range

    check_range("--gap", S, 0.0, 1.0, unit="R0")            # the table's S runs to the rupture gap (< 1)
    check_range("--theta-r", theta_r, 0.0, 85.0, unit="deg")
    check_range("--theta-a", theta_a, theta_r, 85.0, unit="deg")
    check_range("--v-min", v_min, 1e-10, 1.0, unit="R0^3")
    check_range("--v-max", v_max, v_min, 1.0, lo_open=True, unit="R0^3")
    check_output_writable(out, "--out")                     # before the work
    tab = t.get_table(progress=True)
    res = volume_cycle(tab, math.radians(theta_r), math.radians(theta_a), S=S, v_min=v_min, v_max=v_max)
    fig = cycle_figure(tab, res, math.radians(theta_r), math.radians(theta_a), S=S)
    from pendular.analysis.plots import save_figure

    save_figure(fig, out, dpi=150)
    if as_json:
        echo_json({k: v.tolist() for k, v in res.items()} | {"figure": out})
    else:
        click.echo(f"wrote {out}")
