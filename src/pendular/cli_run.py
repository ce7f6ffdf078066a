"""CLI commands for network runs (run, sweep, plot, bench)."""

import click


def register(group: click.Group) -> None:
    """Add this module's commands to the ``pendular`` group."""
