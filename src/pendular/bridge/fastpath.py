"""Per-run fast path of the hysteresis trial for touching equal beads (S = 0, xi = 1).

For a run whose bridges all have S = 0, xi = 1 and one pair (theta_r, theta_a)
(set-up B), the return mapping of :func:`pendular.hysteresis.trial_state`
needs only three functions of the volume, all resampled once per run from the
bridge table (``bridge.tables``) onto a uniform grid in u = V^(1/4):

- sliding at theta_a and theta_r: g = beta/u and p_hat = P sqrt(2V/pi)
  (1-D, ``G[i] = (g_a, p_a, g_r, p_r)``);
- pinned: theta and p_hat as functions of (u, sigma), sigma = (beta_old -
  beta_a(V)) / (beta_r(V) - beta_a(V)) in [0, 1] (2-D, ``T[i, j] = (theta,
  p_hat)``): beta decreases with theta at fixed V, so sigma is a monotone
  normalised coordinate of the pinned contact angle and the pinned inversion
  becomes a direct bicubic lookup (no Newton, no log/exp).

Why u = V^(1/4): at S = 0 the table's own variables are p_hat and c_hat with
beta = beta_ref (1 + u c_hat), beta_ref = (2/pi)^(1/4) u, and below V_min the
table continues both as quadratics in u (docs/DESIGN.md), so g and p_hat are
smooth in u down to V -> 0 (the interpolant reproduces the continuation
exactly) and u costs two square roots instead of a logarithm. With the default
2048 u-nodes the u spacing (4.9e-4 for V_max = 1) is finer than the table's ln V
spacing (du = u h_x / 4) for all V above ~5e-9; below, the table itself is
the quadratic continuation. Resampling a piecewise cubic (O(h_T^4)) with a
finer cubic adds at most O(h_u/h_T) times the table error, so the fast path
agrees with the reference within the table's interpolation error
(``tests/unit/bridge/test_fastpath.py`` measures it on random states).

The sliding and pinned tables share the u nodes and the pinned edges sigma =
0, 1 are the sliding values, so P is continuous across mode switches exactly.
Any volume outside (0, V_max] gives status 1, and callers fall back to the
general path (``backends.numba_kernels``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba import prange

from pendular.bridge._interp import weights as _w  # cubic Lagrange weights, one definition
from pendular._jit import jit, pjit
from pendular.bridge import tables as _t
from pendular.errors import DomainError, check_range

__all__ = ["FastPath", "build_fast_path", "eligible", "fast_trial", "fast_trial_np",
           "FAST_OK", "FAST_OUTSIDE"]

#: Like ``pendular._jit.jit`` but inlined at the numba-IR level into the prange kernels: as
#: ordinary calls these per-bridge functions measured 1.5-2x slower (the call boundary
#: keeps numba from hoisting the table array accesses out of the bridge loop).
_inline = numba.njit(cache=True, nogil=True, inline="always")

FAST_OK = 0
FAST_OUTSIDE = 1        # V outside (0, V_max]: use the general path

_P_FAC = math.sqrt(math.pi / 2.0)       # P = p_hat / sqrt(2V/pi) = _P_FAC p_hat / u^2
_B_FAC = (2.0 / math.pi) ** 0.25        # beta_ref = _B_FAC u at S = 0


class FastPath(NamedTuple):
    """Resampled trial tables of one run (numba-typable).

    G (n_u, 4): g_a, p_a, g_r, p_r on u_i = i h_u (g = beta/u [rad], p_hat = P sqrt(2V/pi));
    T (n_u, n_s, 2): theta [rad] and p_hat of the pinned bridge at (u_i, sigma_j = j h_s).
    """

    h_u: float
    h_s: float
    V_max: float
    theta_r: float
    theta_a: float
    G: np.ndarray
    T: np.ndarray


def eligible(net, theta_r, theta_a, tab) -> bool:
    """True when every bridge has S = 0 and xi = 1 and [theta_r, theta_a] lies in the table."""
    S = np.asarray(net.S)
    xi = np.asarray(net.xi)
    return (bool(np.all(S == 0.0)) and bool(np.all(xi == 1.0))
            and tab.t0 <= theta_r <= theta_a <= tab.t_max)


@jit
def _build_sliding(tab, u, V, theta, G, col):
    for i in range(1, u.shape[0]):
        P, beta, st = _t.sliding_lookup(tab, V[i], 0.0, theta)
        if st != 0:
            return i
        G[i, col] = beta / u[i]
        G[i, col + 1] = P * math.sqrt(2.0 * V[i] / math.pi)
    return -1


@pjit
def _build_pinned(tab, u, V, G, sig, theta_r, theta_a, T, status):
    n = u.shape[0]
    ns = sig.shape[0]
    for i in prange(1, n):
        ba = G[i, 0] * u[i]
        br = G[i, 2] * u[i]
        T[i, 0, 0] = theta_a
        T[i, 0, 1] = G[i, 1]
        T[i, ns - 1, 0] = theta_r
        T[i, ns - 1, 1] = G[i, 3]
        guess = theta_a
        for j in range(1, ns - 1):
            beta = ba + sig[j] * (br - ba)
            th, P, st = _t.pinned_lookup(tab, V[i], 0.0, beta, guess)
            if st != 0:
                status[i] = st
                break
            T[i, j, 0] = th
            T[i, j, 1] = P * math.sqrt(2.0 * V[i] / math.pi)
            guess = th


def build_fast_path(tab, theta_r, theta_a, *, n_u=2048, n_s=17) -> FastPath:
    """Resample the table's S = 0 trial functions for one (theta_r, theta_a) [rad].

    n_u nodes in u = V^(1/4) on [0, V_max^(1/4)], n_s nodes in sigma on [0, 1].
    About n_u n_s pinned inversions (~0.1 s). Raises DomainError if an angle lies
    outside the table or a resampled node has no bridge.
    """
    check_range("theta_r", theta_r, tab.t0, tab.t_max, unit="rad")
    check_range("theta_a", theta_a, theta_r, tab.t_max, unit="rad")
    check_range("n_u", n_u, 8, 1e6)
    check_range("n_s", n_s, 4, 1e4)
    n_u, n_s = int(n_u), int(n_s)
    V_max = math.exp(tab.x_max)
    h_u = V_max ** 0.25 / (n_u - 1)
    u = np.arange(n_u) * h_u
    V = np.minimum(u ** 4, V_max)
    G = np.zeros((n_u, 4))
    for col, th in ((0, theta_a), (2, theta_r)):
        bad = _build_sliding(tab, u, V, float(th), G, col)
        if bad >= 0:
            raise DomainError(f"fast path: no sliding bridge at V = {V[bad]:g}, "
                              f"theta = {math.degrees(th):g} deg")
    sig = np.linspace(0.0, 1.0, n_s)
    T = np.zeros((n_u, n_s, 2))
    status = np.zeros(n_u, np.int64)
    if theta_a > theta_r:
        _build_pinned(tab, u, V, G, sig, float(theta_r), float(theta_a), T, status)
        if status.any():
            i = int(np.flatnonzero(status)[0])
            raise DomainError(f"fast path: pinned inversion failed at V = {V[i]:g} "
                              f"(status {int(status[i])})")
    else:   # no pinned range: every sigma node is the sliding bridge
        T[:, :, 0] = theta_a
        T[:, :, 1] = G[:, 1:2]
    # u = 0: below V_min the table is quadratic in u, so extrapolate exactly from nodes 1-3
    G[0] = 3.0 * G[1] - 3.0 * G[2] + G[3]
    T[0] = 3.0 * T[1] - 3.0 * T[2] + T[3]
    if not (np.isfinite(G).all() and np.isfinite(T).all()):
        raise DomainError("fast path: non-finite resampled table")
    return FastPath(float(h_u), 1.0 / (n_s - 1), float(V_max), float(theta_r), float(theta_a), G, T)


@_inline
def _locate(x, inv_h, n):
    """Cubic stencil start s in [0, n-4] and local coordinate t = x/h - s (uniform grid from 0)."""
    t = x * inv_h      # a multiply: a division here sits on the loop's latency chain
    s = int(t) - 1
    if s < 0:
        s = 0
    if s > n - 4:
        s = n - 4
    return s, t - s


@_inline
def fast_trial(ft, V, beta_old):
    """Return mapping of one bridge at volume V [R0^3] from its committed beta_old [rad].

    Same rules and outputs as :func:`pendular.hysteresis.trial_state` at S = 0,
    xi = 1: (mode, beta, theta, P [gamma/R0], status); status FAST_OUTSIDE (V not
    in (0, V_max]) means: use the general path.

    Branch-free on purpose: sigma is clamped to [0, 1] and the 2-D lookup is done for
    every mode, because its sigma = 0 / 1 node columns *are* the sliding bridges at
    theta_a / theta_r (Lagrange weights are exactly (1, 0, 0, 0) / (0, 0, 0, 1) there).
    With the mode random from bridge to bridge, a branch per mode was mispredicted so
    often that the loop ran latency-bound (measured ~2x slower).
    """
    if not (V > 0.0) or not (V <= ft.V_max):
        return 0, 0.0, 0.0, 0.0, FAST_OUTSIDE
    u = math.sqrt(math.sqrt(V))
    G = ft.G
    T = ft.T
    s, t = _locate(u, 1.0 / ft.h_u, G.shape[0])
    w0, w1, w2, w3 = _w(t)
    ba = (w0 * G[s, 0] + w1 * G[s + 1, 0] + w2 * G[s + 2, 0] + w3 * G[s + 3, 0]) * u
    br = (w0 * G[s, 2] + w1 * G[s + 1, 2] + w2 * G[s + 2, 2] + w3 * G[s + 3, 2]) * u
    den = br - ba          # > 0 for theta_r < theta_a (beta decreases with theta)
    sig = (beta_old - ba) / den if den > 0.0 else 0.0
    sig = min(max(sig, 0.0), 1.0)
    k, r = _locate(sig, T.shape[1] - 1.0, T.shape[1])
    v0, v1, v2, v3 = _w(r)
    th = 0.0
    ph = 0.0
    for a in range(4):
        wa = w0 if a == 0 else (w1 if a == 1 else (w2 if a == 2 else w3))
        row = s + a
        th += wa * (v0 * T[row, k, 0] + v1 * T[row, k + 1, 0] + v2 * T[row, k + 2, 0]
                    + v3 * T[row, k + 3, 0])
        ph += wa * (v0 * T[row, k, 1] + v1 * T[row, k + 1, 1] + v2 * T[row, k + 2, 1]
                    + v3 * T[row, k + 3, 1])
    adv = ba >= beta_old
    rec = (not adv) and br <= beta_old
    mode = 1 if adv else (-1 if rec else 0)
    beta = ba if adv else (br if rec else beta_old)
    # sliding: the bound itself (the u-weights sum to 1 only to round-off); pinned: the
    # interpolated angle, which may overshoot a bound by the interpolation error
    th = ft.theta_a if adv else (ft.theta_r if rec else min(max(th, ft.theta_r), ft.theta_a))
    return mode, beta, th, ph * (_P_FAC / (u * u)), FAST_OK


def _locate_np(x, h, n):
    t = x / h
    s = np.clip(np.floor(t).astype(np.int64) - 1, 0, n - 4)
    return s, t - s


def _w_np(t):
    a, b, c, d = t, t - 1.0, t - 2.0, t - 3.0
    return np.stack([-b * c * d / 6.0, a * c * d / 2.0, -a * b * d / 2.0, a * b * c / 6.0])


def fast_trial_np(ft: FastPath, V, beta_old):
    """NumPy twin of :func:`fast_trial` for (n,) arrays: (mode int8, beta, theta, P, status) (n,)."""
    V = np.asarray(V, dtype=np.float64)
    beta_old = np.asarray(beta_old, dtype=np.float64)
    ok = (V > 0.0) & (V <= ft.V_max)
    u = np.sqrt(np.sqrt(np.where(ok, V, ft.V_max)))
    s, t = _locate_np(u, ft.h_u, ft.G.shape[0])
    w = _w_np(t)                                          # (4, n)
    rows = s[None, :] + np.arange(4)[:, None]             # (4, n)
    g = np.einsum("an,anc->nc", w, ft.G[rows])            # (n, 4)
    ba, br = g[:, 0] * u, g[:, 2] * u
    den = br - ba
    with np.errstate(invalid="ignore", divide="ignore"):
        sig = np.where(den > 0.0, (beta_old - ba) / np.where(den > 0.0, den, 1.0), 0.0)
    sig = np.clip(sig, 0.0, 1.0)
    k, r = _locate_np(sig, ft.h_s, ft.T.shape[1])
    v = _w_np(r)
    cols = k[None, :] + np.arange(4)[:, None]             # (4, n)
    blk = ft.T[rows[:, None, :], cols[None, :, :]]        # (4, 4, n, 2)
    tp = np.einsum("an,bn,abnc->nc", w, v, blk)
    adv = ba >= beta_old
    rec = ~adv & (br <= beta_old)
    mode = np.where(adv, 1, np.where(rec, -1, 0)).astype(np.int8)
    beta = np.where(adv, ba, np.where(rec, br, beta_old))
    theta = np.where(adv, ft.theta_a, np.where(rec, ft.theta_r,
                                                np.clip(tp[:, 0], ft.theta_r, ft.theta_a)))
    P = tp[:, 1] * _P_FAC / (u * u)
    status = np.where(ok, FAST_OK, FAST_OUTSIDE).astype(np.int64)
    for arr in (mode, beta, theta, P):
        arr[~ok] = 0
    return mode, beta, theta, P, status
