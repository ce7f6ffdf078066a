"""Exceptions raised by pendular.

Every error caused by bad input is a ``ValueError`` subclass whose message names
the offending value and the allowed range, so the CLI can print it as one line.
"""


class PendularError(Exception):
    """Base class of all pendular errors."""


class DomainError(PendularError, ValueError):
    """An input lies outside the range where the physics is defined."""


class NoSolutionError(DomainError):
    """No capillary bridge exists for the requested parameters (e.g. beyond rupture)."""


class ConfigError(PendularError, ValueError):
    """A configuration file or option is invalid (unknown key, bad value, bad file)."""


def check_range(name: str, value: float, lo: float, hi: float, *, lo_open: bool = False,
                hi_open: bool = False, unit: str = "") -> float:
    """Return ``float(value)`` or raise :class:`DomainError` naming value and allowed range."""
    v = float(value)
    bad = (v != v) or (v < lo) or (v > hi) or (lo_open and v == lo) or (hi_open and v == hi)
    if bad:
        lb = "(" if lo_open else "["
        rb = ")" if hi_open else "]"
        u = f" {unit}" if unit else ""
        raise DomainError(f"{name} = {value!r}{u} is outside the allowed range {lb}{lo:g}, {hi:g}{rb}{u}")
    return v


class OutputError(PendularError, OSError):
    """A file could not be written (full disk, read-only directory, ...); the message names the path."""
