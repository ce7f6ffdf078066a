"""Pieces shared by all CLI command modules: the input-error type and JSON output."""

from __future__ import annotations

import functools
import json
import math

import click

from pendular.errors import PendularError


class InputError(click.ClickException):
    """A bad input: printed as one ``Error: ...`` line on stderr, exit status 2."""

    exit_code = 2


def user_errors(fn):
    """Turn pendular's input errors into one-line click errors (exit status 2, no traceback)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (PendularError, ValueError) as exc:
            raise InputError(str(exc)) from None

    return wrapper


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_clean(x) for x in v]
    return v


def echo_json(obj: dict) -> None:
    """Print exactly one JSON object on stdout (non-finite numbers become null)."""
    click.echo(json.dumps(_clean(obj)))
