"""The ``pendular`` command line interface.

Every command accepts ``--help``. Errors in the input print one line to
stderr and exit with status 2, no traceback.
Angles on the command line are in degrees; everything else is in the
package's units (lengths R0, volumes R0^3, pressures gamma/R0) unless an
option says SI.
"""

from __future__ import annotations

import sys

import click

from pendular import __version__
from pendular.cli.common import OneLineGroup, echo_json, user_errors


@click.group(cls=OneLineGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="pendular")
def main() -> None:
    """Liquid redistribution among capillary bridges with contact angle hysteresis.

    Units: lengths in R0 (bead radius), volumes R0^3, pressures gamma/R0
    (P = p_liquid - p_vapour < 0 for concave bridges), forces gamma R0, time
    in T0. Angles on the command line are in degrees.
    """


# --------------------------------------------------------------------------- timescales
@main.command()
@click.option("--R0", "R0", type=float, default=280e-6, show_default=True, help="Bead radius [m].")
@click.option("--gamma", type=float, default=72e-3, show_default=True, help="Surface tension [N/m].")
@click.option("--eta", type=float, default=1e-3, show_default=True, help="Liquid viscosity [Pa s].")
@click.option("--h0", type=float, default=None, help="Wetting-film thickness [m].")
@click.option("--T0", "T0", type=float, default=None,
              help="Measured time unit [s]; inverted for the film thickness h0.")
@click.option("--p-sat", type=float, default=None, help="Saturated vapour pressure p* [Pa].")
@click.option("--n-liquid", type=float, default=None, help="Liquid molar density n_l* [mol/m^3].")
@click.option("--n-vapour", type=float, default=None, help="Vapour molar density n_v* [mol/m^3].")
@click.option("--diffusivity", type=float, default=None, help="Vapour diffusivity D [m^2/s].")
@click.option("--water", is_flag=True, help="Use water at 300 K for the four vapour inputs.")
@click.option("--delta-rho", type=float, default=None,
              help="Density difference liquid - ambient [kg/m^3], for the hydrostatic length.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@user_errors
def timescales(R0, gamma, eta, h0, T0, p_sat, n_liquid, n_vapour, diffusivity, water, delta_rho, as_json):
    """Physical time scales T_v, T_d, T0, J and L_perp from SI inputs.

    Give --h0 (film thickness) or --T0 (a measured time unit, inverted for
    h0). Without vapour inputs only film flow is counted (T_d = inf).
    Default with neither: the paper's fitted T0 = 2.1e5 s.
    """
    from pendular import units

    if water:
        p_sat = units.WATER_P_SAT if p_sat is None else p_sat
        n_liquid = units.WATER_N_LIQUID if n_liquid is None else n_liquid
        n_vapour = units.WATER_N_VAPOUR if n_vapour is None else n_vapour
        diffusivity = units.WATER_DIFFUSIVITY if diffusivity is None else diffusivity
    if h0 is None and T0 is None:
        T0 = units.PAPER_T0
    ts = units.timescales(R0, gamma, eta, h0=h0, T0=T0, p_sat=p_sat, n_liquid=n_liquid,
                          n_vapour=n_vapour, diffusivity=diffusivity, delta_rho=delta_rho)
    if as_json:
        echo_json(ts.as_dict())
        return
    click.echo(f"R0     = {ts.R0:.6g} m")
    click.echo(f"h0     = {ts.h0:.6g} m   (wetting-film thickness)")
    click.echo(f"T_v    = {ts.T_v:.6g} s   (viscous film flow)")
    click.echo(f"T_d    = {ts.T_d:.6g} s   (vapour diffusion)")
    click.echo(f"T0     = {ts.T0:.6g} s   (= {ts.T0 / 3600:.4g} h; simulation time unit)")
    click.echo(f"J      = {ts.J:.6g}     (T_v/T_d; >> 1 vapour dominates, << 1 film dominates)")
    if ts.L_perp is not None:
        click.echo(f"L_perp = {ts.L_perp:.6g} m   (hydrostatic length)")


def _register_all() -> None:
    from pendular.cli import bridge as cli_bridge, config as cli_config, prepare as cli_prepare, run as cli_run

    cli_bridge.register(main)
    cli_config.register(main)
    cli_run.register(main)
    cli_prepare.register(main)


_register_all()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
