"""The ``pendular`` command line interface."""

from __future__ import annotations

import click

from pendular import __version__


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="pendular")
def main() -> None:
    """Liquid redistribution among capillary bridges with contact angle hysteresis.

    Units: lengths in R0 (bead radius), volumes R0^3, pressures gamma/R0
    (P = p_liquid - p_vapour < 0 for concave bridges), time in T0. Angles on
    the command line are in degrees.
    """


def _register_all() -> None:
    from pendular import cli_prepare, cli_run

    cli_run.register(main)
    cli_prepare.register(main)


_register_all()
