"""CLI commands for configuration files: ``pendular config show`` and ``pendular config schema``.

``show`` prints a complete configuration (the defaults, or a file's) as TOML, so a
user can start from a file that names every key; ``schema`` prints the reference of
every section and key (type, default, allowed range) generated from the schema.
"""

from __future__ import annotations

import click

from pendular.cli.common import user_errors

__all__ = ["register", "config_group"]


@click.group("config")
def config_group() -> None:
    """Run configuration files (TOML): the defaults, a file's values, the schema."""


@config_group.command("show")
@click.argument("config", required=False, type=click.Path(dir_okay=False, exists=True), metavar="[CONFIG.toml]")
@user_errors
def show(config) -> None:
    """Print a complete configuration as TOML: the built-in defaults, or CONFIG with its defaults filled in.

    \b
      pendular config show > run.toml      # every key, ready to edit
      pendular run run.toml
    """
    from pendular.config import RunConfig, config_to_toml, load_config

    cfg = load_config(config) if config else RunConfig()
    click.echo(config_to_toml(cfg), nl=False)


@config_group.command("schema")
@user_errors
def schema() -> None:
    """Print the reference of every section and key (Markdown): type, default, allowed values, meaning."""
    from pendular.config import schema_markdown

    click.echo(schema_markdown())


def register(group: click.Group) -> None:
    """Add this module's commands to the ``pendular`` group."""
    group.add_command(config_group)
