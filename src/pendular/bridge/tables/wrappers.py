"""Python wrappers over the array kernels: broadcast arrays in, values out, one-line errors on bad input."""

from __future__ import annotations

import math

import numpy as np

from pendular.bridge.tables.lookups import (pinned_lookup_many, rupture_lookup_many, sliding_dPdV_many,
                                            sliding_lookup_many)
from pendular.bridge.tables.spec import (STATUS_NO_CONVERGENCE, STATUS_RUPTURED, STATUS_TEXT, STATUS_THETA_ABOVE,
                                         STATUS_THETA_BELOW, BridgeTable)
from pendular.errors import DomainError, NoSolutionError


def _raise_for(status, names_values, tab):
    """Raise the error for the first non-zero status of an array lookup."""
    bad = np.flatnonzero(np.asarray(status).ravel())
    if bad.size == 0:
        return
    i = bad[0]
    s = int(np.asarray(status).ravel()[i])
    vals = ", ".join(f"{n} = {np.asarray(v).ravel()[i]!r}" for n, v in names_values)
    ranges = (f"table range V in [{math.exp(tab.x0):.3g}, {math.exp(tab.x_max):.3g}] "
              f"(below V_min only at S = 0), theta in [{tab.t0:.6g}, {tab.t_max:.6g}] rad, S in [0, S*(V, theta)]")
    msg = f"{STATUS_TEXT.get(s, 'status ' + str(s))} at {vals} ({bad.size} bad of {np.size(status)}); {ranges}"
    if s in (STATUS_RUPTURED, STATUS_NO_CONVERGENCE):
        raise NoSolutionError(msg)
    raise DomainError(msg)


def _flat(*arrays):
    b = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in arrays))
    return b[0].shape, [np.ascontiguousarray(a).ravel() for a in b]


def sliding(tab: BridgeTable, V, S, theta):
    """P [gamma/R] and beta [rad] of sliding bridges (broadcast arrays); raises on bad input."""
    shape, (v, s, t) = _flat(V, S, theta)
    P, beta, st = sliding_lookup_many(tab, v, s, t)
    _raise_for(st, (("V", v), ("S", s), ("theta", t)), tab)
    return P.reshape(shape), beta.reshape(shape)


def sliding_dPdV_array(tab: BridgeTable, V, S, theta):
    """P [gamma/R] and dP/dV at fixed S, theta [gamma/R^4] of sliding bridges; raises on bad input."""
    shape, (v, s, t) = _flat(V, S, theta)
    P, d, st = sliding_dPdV_many(tab, v, s, t)
    _raise_for(st, (("V", v), ("S", s), ("theta", t)), tab)
    return P.reshape(shape), d.reshape(shape)


def pinned(tab: BridgeTable, V, S, beta, theta_guess=None, *, allow_outside=False):
    """theta [rad] and P~ [gamma/R] of pinned bridges (broadcast arrays).

    Raises when the contact angle falls outside the table's theta range unless
    ``allow_outside`` (then theta is clamped to the edge; use the kernels' status
    to tell). Other bad input always raises.
    """
    if theta_guess is None:
        theta_guess = 0.5 * (tab.t0 + tab.t_max)
    shape, (v, s, b, g) = _flat(V, S, beta, theta_guess)
    th, P, st = pinned_lookup_many(tab, v, s, b, g)
    if allow_outside:
        st = np.where((st == STATUS_THETA_BELOW) | (st == STATUS_THETA_ABOVE), 0, st)
    _raise_for(st, (("V", v), ("S", s), ("beta", b)), tab)
    return th.reshape(shape), P.reshape(shape)


def rupture_gap(tab: BridgeTable, V, theta):
    """Exact rupture gap S*(V, theta) [R] from the table (broadcast arrays); raises on bad input."""
    shape, (v, t) = _flat(V, theta)
    s, st = rupture_lookup_many(tab, v, t)
    _raise_for(st, (("V", v), ("theta", t)), tab)
    return s.reshape(shape)
