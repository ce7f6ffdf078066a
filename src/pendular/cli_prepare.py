"""CLI commands for bed preparation by Contact Dynamics (prepare)."""

import click


def register(group: click.Group) -> None:
    """Add this module's commands to the ``pendular`` group."""
