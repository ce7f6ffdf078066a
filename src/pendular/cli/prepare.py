"""CLI commands for bed preparation by Contact Dynamics (prepare).

``pendular prepare [CONFIG.toml] [--n-beads N --r-pol R --W W --cycles C --seed S ...] --out bed.nc [--json]``
Options override the ``[prepare]`` section of the run configuration file (the one schema of ``pendular run``). Angles in degrees,
R+ in metres, frequency in Hz. With ``--json`` exactly one JSON object goes to
stdout; the progress bar (simulated time) goes to stderr.
"""

from __future__ import annotations

import click

from pendular.cli.common import echo_json, user_errors

__all__ = ["register", "prepare_cmd"]

_OPTIONS = {
    # option name -> (PrepareConfig field, type, help)
    "--n-beads": ("n_beads", int, "Number of beads [default 2500]."),
    "--r-pol": ("r_pol", float, "Polydispersity R-/R+ (radii uniform in [r_pol, 1] R+) [default 0.8]."),
    "--W": ("W", float, "Liquid content: liquid volume / sample volume, in (0, 0.3) [default 0.02]."),
    "--cycles": ("cycles", int, "Wall oscillation periods [default 20]."),
    "--seed": ("seed", int, "Random seed of radii and deposit [default 1]."),
    "--gamma": ("gamma", float, "Wall acceleration A (2 pi f)^2 / g [default 3]."),
    "--frequency": ("frequency_hz", float, "Wall frequency [Hz; default 50]."),
    "--amplitude": ("amplitude_m", float, "Wall amplitude [m]; if given it replaces --gamma."),
    "--mu": ("mu", float, "Coulomb friction coefficient [default 0.3]."),
    "--theta-a": ("theta_a_deg", float, "Advancing contact angle of new bridges [deg; default 32]."),
    "--R-plus": ("R_plus_m", float, "Largest bead radius R+ = R0 [m; default 280e-6]."),
    "--box-xy": ("box_xy", float, "Lateral box size [R0; default 0: bed about as high as wide]."),
    "--steps-per-cycle": ("steps_per_cycle", int, "CD time steps per wall period [default 200]."),
    "--tol": ("tol", float, "Gauss-Seidel tolerance, relative impulse change per sweep [default 1e-3]."),
    "--v-new": ("v_new", float, "Minimum volume of a new bridge [R0^3, times xi^3; default 1e-3]."),
    "--ordering": ("ordering", str, "Gauss-Seidel sweep order: key, or slabs (parallel on several numba "
                                    "threads; only for idle cores) [default key]."),
}

#: shaking with flow (issue 15.3): option -> (PrepareConfig field, type, help); applied on top of the
#: [prepare] section (whose keys of the same names the run schema carries)
_FLOW_OPTIONS = {
    "--flow": ("flow", str, "Liquid flow while shaken and settling: none (the "
               "paper's set-up A, events only) or coupled (the network model's flow between the CD steps) "
               "[default none]."),
    "--T0": ("T0_s", float, "Flow time unit T0 [s] (see `pendular timescales`) [default 2.1e5, the paper's]."),
    "--theta-r": ("theta_r_deg", float, "Receding angle of the flowing bridges [deg, <= theta_a; default 7]."),
    "--flow-every": ("flow_every", int, "CD steps per flow segment [default 10]."),
}


_user_errors = user_errors


def _with_options(fn):
    for opt, (field, typ, help_) in reversed(list({**_OPTIONS, **_FLOW_OPTIONS}.items())):
        fn = click.option(opt, field, type=typ, default=None, help=help_)(fn)
    return fn


@click.command("prepare")
@click.argument("config", required=False, type=click.Path(exists=True, dir_okay=False))
@_with_options
@click.option("--out", type=click.Path(dir_okay=False), required=True, help="Output netCDF file.")
@click.option("--vtk", "vtk_prefix", type=click.Path(dir_okay=False), default=None,
              help="Also write PREFIX_beads.vtu and PREFIX_bridges.vtu for ParaView (needs meshio).")
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary on stdout.")
@click.option("--progress/--no-progress", default=True, help="Progress bar with simulated time on stderr.")
@_user_errors
def prepare_cmd(config, out, vtk_prefix, as_json, progress, **overrides) -> None:
    """Shake a wet bead bed by Contact Dynamics, let it settle, write packing and bridges.

    The liquid content W is spread over the contacts of the poured bed; during
    shaking bridges form at touching beads (theta_a, minimum volume from their
    neighbours) and rupture beyond the Willett distance; with --flow coupled the
    liquid also flows between the bridges while the bed is shaken and settles
    (period / T0 sets how much). Output: netCDF with
    bead centres/radii (R0 = R+), bridges (pairs, gap S, xi, volume V), the
    configuration and statistics in attributes.
    """
    from pendular.config import RunConfig, check_output_writable, load_config, replace_sections
    from pendular.particles.prepare import prepare

    # the [prepare] section of a run configuration (the one schema), options on top
    from dataclasses import replace

    run_cfg = load_config(config) if config else RunConfig()
    flow_fields = {f for f, _, _ in _FLOW_OPTIONS.values()}
    changes = {k: v for k, v in overrides.items() if v is not None and k not in flow_fields}
    if changes:
        run_cfg = replace_sections(run_cfg, prepare=changes)
    cfg = run_cfg.prepare.to_prepare_config()
    flow_changes = {k: v for k, v in overrides.items() if v is not None and k in flow_fields}
    if flow_changes:     # checked by PrepareConfig (one DomainError line naming the value and range)
        cfg = replace(cfg, **flow_changes)
    check_output_writable(out, "--out")          # before the work, not after
    if vtk_prefix:
        check_output_writable(vtk_prefix + "_beads.vtu", "--vtk")
    bed = prepare(cfg, progress=progress)
    bed.save(out)
    if vtk_prefix:
        from pendular.io.vtk import write_bed_vtk

        write_bed_vtk(bed, vtk_prefix)
    summary = bed.summary()
    if not summary["settled"]:
        click.echo(f"warning: the bed did not settle within max_settle_s = {cfg.max_settle_s} s "
                   f"(kinetic energy above settle_ke = {cfg.settle_ke:g})", err=True)
    for k in ("flow", "T0_s", "period_over_T0", "flow_segments", "flow_time_T0", "flow_time_shaking_T0",
              "n_ruptured_flow", "n_held"):
        if k in bed.stats:
            summary[k] = bed.stats[k]
    if as_json:
        echo_json({**summary, "out": str(out)})
    else:
        click.echo(f"wrote {out}: {summary['n_beads']} beads, {summary['n_bridges']} bridges, "
                   f"packing fraction {summary['packing_fraction']:.4f}, coordination "
                   f"{summary['mean_coordination']:.3f}, liquid drift {summary['liquid_drift']:.2e}, "
                   f"{summary['wall_s']:.1f} s", err=True)


def register(group: click.Group) -> None:
    """Add this module's commands to the ``pendular`` group."""
    group.add_command(prepare_cmd)
