"""Observables of a bridge population (the paper's analyses, SPEC section 7).

Plain NumPy on (n,) arrays, called at output times only. Empty histogram bins
carry NaN means together with zero counts (the xarray missing-value convention),
never a made-up value.

An empty bridge set (every bridge ruptured, the liquid held as films: a state of a
run, not a failure) has defined observables: :func:`summary` gives 0 for every mean,
variance, extreme, total and fraction (the bridge count, recorded beside it as
``n_alive`` / ``n_bridges`` = 0, tells this apart from real zeros), :func:`volume_pdf`
a density of 0 in every bin, :func:`theta_vs_volume` zero counts with NaN means (the
histogram convention above), :func:`adaptive_edges` the given fallback range. No
scalar series holds a NaN.
"""

from __future__ import annotations

import numpy as np

from pendular.errors import DomainError

__all__ = ["summary", "log_time_grid", "volume_pdf", "theta_vs_volume", "initial_volume_bins",
           "binned_mean_volume", "adaptive_edges", "SCALARS"]

#: Names (and units) of the scalar series recorded at every output time.
SCALARS = {
    "mean_V": "R0^3", "mean_P": "gamma/R0", "sigma_v2": "R0^6", "sigma_p2": "(gamma/R0)^2",
    "total_V": "R0^3", "volume_drift": "1", "V_min": "R0^3", "V_max": "R0^3",
    "fraction_advancing": "1", "fraction_pinned": "1", "fraction_receding": "1", "mean_theta": "rad",
}


def summary(V, P, theta, mode, total_V0=None) -> dict:
    """Scalar observables of one snapshot.

    V [R0^3], P [gamma/R0], theta [rad] float (n,); mode int8 (n,) (+1/0/-1).
    sigma_v2, sigma_p2 are population variances (two-pass). volume_drift is
    (sum V - total_V0) / total_V0 (0 if total_V0 is None). An empty set (n = 0) gives 0 for
    every moment, extreme and fraction (see the module docstring), never NaN.
    """
    n = V.shape[0]
    if n == 0:
        out = dict.fromkeys(("mean_V", "mean_P", "sigma_v2", "sigma_p2", "total_V", "V_min", "V_max",
                             "fraction_advancing", "fraction_pinned", "fraction_receding", "mean_theta"), 0.0)
        out["volume_drift"] = 0.0 if total_V0 is None else -1.0
        return out
    tot = float(np.sum(V))
    # counted without an int64 copy of the modes (16 B per bridge of temporaries at 1e7+ bridges)
    counts = [np.count_nonzero(mode == k) for k in (-1, 0, 1)]
    return {
        "mean_V": tot / n, "mean_P": float(np.mean(P)), "sigma_v2": float(np.var(V)),
        "sigma_p2": float(np.var(P)), "total_V": tot,
        "volume_drift": 0.0 if total_V0 is None else (tot - total_V0) / total_V0,
        "V_min": float(np.min(V)), "V_max": float(np.max(V)),
        "fraction_advancing": counts[2] / n, "fraction_pinned": counts[1] / n,
        "fraction_receding": counts[0] / n, "mean_theta": float(np.mean(theta)),
    }


def log_time_grid(t_end: float, n: int = 40, t_first: float | None = None) -> np.ndarray:
    """n log-spaced output times from t_first (default t_end * 1e-6) to t_end [T0]."""
    if not (t_end > 0 and np.isfinite(t_end)):
        raise DomainError(f"t_end = {t_end!r} is outside the allowed range (0, inf)")
    if n < 1:
        raise DomainError(f"n = {n!r} output times is outside the allowed range [1, inf)")
    t_first = t_end * 1e-6 if t_first is None else float(t_first)
    if not (0 < t_first <= t_end):
        raise DomainError(f"t_first = {t_first!r} is outside the allowed range (0, t_end = {t_end:g}]")
    if n == 1:
        return np.array([float(t_end)])
    g = np.geomspace(t_first, t_end, n)
    g[-1] = t_end
    return g


def volume_pdf(V, edges) -> np.ndarray:
    """Probability density of V on bins ``edges`` (k+1,) [R0^3]: (k,) [1/R0^3], over all n bridges
    (0 in every bin when n = 0)."""
    cnt, _ = np.histogram(V, bins=edges)
    return cnt / (max(V.shape[0], 1) * np.diff(edges))


def theta_vs_volume(V, theta, edges):
    """Mean contact angle [rad] of the bridges in each volume bin: (mean (k,), count (k,)); NaN where empty."""
    idx = np.searchsorted(edges, V, side="right") - 1
    ok = (idx >= 0) & (idx < edges.size - 1)
    cnt = np.bincount(idx[ok], minlength=edges.size - 1)
    s = np.bincount(idx[ok], weights=theta[ok], minlength=edges.size - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(cnt > 0, s / np.maximum(cnt, 1), np.nan)
    return mean, cnt


def initial_volume_bins(V0, n_bins: int = 10):
    """Log-spaced bins over the initial volumes: (edges (n_bins+1,), label int16 (n,))."""
    if not 1 <= n_bins <= 32767:
        raise DomainError(f"n_bins = {n_bins!r} is outside the allowed range [1, 32767]")
    lo, hi = float(np.min(V0)), float(np.max(V0))
    edges = np.geomspace(lo, hi * (1 + 1e-12), n_bins + 1) if hi > lo else np.array([lo, hi * (1 + 1e-12) + 1e-300])
    lab = np.clip(np.searchsorted(edges, V0, side="right") - 1, 0, edges.size - 2).astype(np.int16)
    return edges, lab


def binned_mean_volume(V, label, n_bins: int):
    """Mean current volume of the bridges of each initial-volume bin: (mean (n_bins,), count); NaN where empty."""
    cnt = np.bincount(label, minlength=n_bins)
    s = np.bincount(label, weights=V, minlength=n_bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(cnt > 0, s / np.maximum(cnt, 1), np.nan), cnt


def adaptive_edges(V: np.ndarray, k: int, empty: tuple[float, float] = (1e-6, 1.0)) -> np.ndarray:
    """k equal-count bin edges (k+1,) over the volumes V [R0^3]: quantiles, the last edge just above max V
    (so the largest bridge is in the last bin); log-spaced over [min, max] where quantiles coincide.
    An empty V: k log-spaced bins over ``empty`` = (lo, hi) [R0^3] (the recorder passes its fixed bins' range)."""
    V = np.asarray(V, dtype=np.float64)
    if V.size == 0:
        return np.geomspace(float(empty[0]), float(empty[1]), k + 1)
    lo, hi = float(V.min()), float(V.max())
    e = np.quantile(V, np.linspace(0.0, 1.0, k + 1))
    e[0], e[-1] = lo, np.nextafter(hi, np.inf)
    if not np.all(np.diff(e) > 0):
        e = np.geomspace(lo * (1 - 1e-9), hi * (1 + 1e-9), k + 1)
    return e
