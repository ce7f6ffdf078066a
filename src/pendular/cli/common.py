"""Pieces shared by all CLI command modules: the input-error type and JSON output."""

from __future__ import annotations

import functools
import json
import math
import warnings

import click

from pendular.errors import PendularError


class InputError(click.ClickException):
    """A bad input: printed as one ``Error: ...`` line on stderr, exit status 2."""

    exit_code = 2


class Interrupted(click.exceptions.Exit):
    """Ctrl-C: "interrupted" on stderr, exit status 130 (128 + SIGINT), no traceback."""


def _os_error_line(exc: OSError) -> str:
    """One line for an OSError: the reason and the file it concerns."""
    why = exc.strerror or " ".join(str(exc).split()) or type(exc).__name__
    return f"{why}: {str(exc.filename)!r}" if exc.filename is not None else why


def _one_line_warning(fallback):
    """showwarning that prints pendular's own warnings as one ``Warning: ...`` line on stderr."""

    def show(message, category, filename, lineno, file=None, line=None):
        if getattr(category, "__module__", "").startswith("pendular"):
            click.echo(f"Warning: {' '.join(str(message).split())}", err=True)
        else:
            fallback(message, category, filename, lineno, file, line)

    return show


def user_errors(fn):
    """Turn pendular's errors into one-line click errors (exit status 2, no traceback).

    Input errors (PendularError, ValueError), file errors (OutputError, other
    OSErrors: full disk, read-only folder, missing file), a RecursionError
    (e.g. a pathologically nested input) and MemoryError each print one
    ``Error: ...`` line and exit 2. Ctrl-C prints "interrupted" and exits 130.
    Warnings of pendular's own categories (e.g. a rebuilt table cache) print
    as one ``Warning: ...`` line.
    A broken pipe is left to click (quiet exit).
    """

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            with warnings.catch_warnings():
                warnings.showwarning = _one_line_warning(warnings.showwarning)
                return fn(*args, **kwargs)
        except click.exceptions.ClickException:
            raise
        except (PendularError, ValueError) as exc:  # OutputError is a PendularError: "no space left writing X"
            raise InputError(" ".join(str(exc).split()) or type(exc).__name__) from None
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise InputError(_os_error_line(exc)) from None
        except RecursionError:
            raise InputError("the input is nested too deeply to process (recursion limit reached)") from None
        except MemoryError:
            raise InputError("out of memory") from None
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            raise Interrupted(130) from None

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


class OneLineGroup(click.Group):
    """The ``pendular`` group: every error, click's own usage errors included, is one line.

    click prints a usage error as three lines (usage, a hint, the error); a user who typed
    ``--L x`` needs only ``Error: Invalid value for '--L': 'x' is not a valid integer.``
    Exit status 2 as for every bad input; ``--help`` is unchanged.
    """

    def main(self, *args, standalone_mode: bool = True, **kwargs):
        if not standalone_mode:
            return super().main(*args, standalone_mode=False, **kwargs)
        import sys

        try:
            rv = super().main(*args, standalone_mode=False, **kwargs)
        except click.ClickException as exc:
            click.echo(f"Error: {' '.join(exc.format_message().split())}", err=True)
            sys.exit(exc.exit_code)
        except click.Abort:
            click.echo("interrupted", err=True)
            sys.exit(130)
        sys.exit(rv if isinstance(rv, int) else 0)
