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


def check_angle(name: str, value: float, lo: float = 0.0, hi: float = 1.5707963267948966) -> float:
    """Return an angle [rad] in [lo, hi] as float, or raise :class:`DomainError` in rad and deg.

    The Python API takes radians. A value above pi/2 is almost always a number of
    degrees passed by mistake (no bridge of this model has such an angle), so the
    message says so and gives ``math.radians(value)``.
    """
    import math

    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DomainError(f"{name} = {value!r} is not a number (an angle in radians)") from None
    if not math.isfinite(v):
        raise DomainError(f"{name} = {value!r} is outside the allowed range [{lo:.6g}, {hi:.6g}] rad")
    if v > math.pi / 2 and hi <= math.pi / 2:
        raise DomainError(f"{name} = {v:g} rad is above pi/2; the Python API takes radians "
                          f"(for {v:g} degrees pass math.radians({v:g}) = {math.radians(v):.6g})")
    if not lo <= v <= hi:
        raise DomainError(f"{name} = {v:.6g} rad ({math.degrees(v):.4g} deg) is outside the allowed range "
                          f"[{lo:.6g}, {hi:.6g}] rad ([{math.degrees(lo):.4g}, {math.degrees(hi):.4g}] deg)")
    return v


class OutputError(PendularError, OSError):
    """A file could not be written (full disk, read-only directory, ...); the message names the path."""
