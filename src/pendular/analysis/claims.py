"""Measurements behind the paper's set-up B claims: late slopes, plateaus, power-law fits, bimodality.

Plain NumPy on results Datasets (:mod:`pendular.io.results`) and arrays; used by the
figure experiments (Figs. 6, 7) and by ``tests/experiments/test_paper_claims.py``.
Times T0, volumes R0^3.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from pendular.errors import DomainError

__all__ = ["local_slope", "window_slope", "Plateau", "plateau", "fit_power_law_se", "bimodality"]


def local_slope(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """d ln y / d ln t on the output grid (t > 0, y > 0 points only; NaN elsewhere)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    out = np.full(t.shape, np.nan)
    m = (t > 0) & (y > 0)
    if m.sum() >= 2:
        out[m] = np.gradient(np.log(y[m]), np.log(t[m]))
    return out


def window_slope(t: np.ndarray, y: np.ndarray, t1: float, t2: float) -> tuple[float, float, int]:
    """Least-squares slope of ln y against ln t over t1 <= t <= t2: (slope, its standard error, points)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    m = (t >= t1) & (t <= t2) & (y > 0)
    n = int(m.sum())
    if n < 3:
        raise DomainError(f"window [{t1:g}, {t2:g}] T0 holds {n} output times; need >= 3")
    x, z = np.log(t[m]), np.log(y[m])
    A = np.vstack([np.ones(n), x]).T
    coef, *_ = np.linalg.lstsq(A, z, rcond=None)
    r = z - A @ coef
    se = math.sqrt(float(r @ r) / (n - 2) / float(((x - x.mean()) ** 2).sum()))
    return float(coef[1]), se, n


class Plateau(NamedTuple):
    """Late-time check of a curve y(t): ``reached`` when |d ln y/d ln t| <= tol over the last decade."""

    value: float          # y at t_end
    late_slope: float     # slope over the last decade of t (window_slope)
    reached: bool
    spread: float         # (max - min)/value over the last decade: a bound on the value's drift


def plateau(ds: Any, name: str = "sigma_v2", tol: float = 0.01, decades: float = 1.0) -> Plateau:
    """Whether ``ds[name]`` has reached its plateau: slope over [t_end 10^-decades, t_end] within +-tol."""
    t, y = ds["time"].values, ds[name].values
    t2 = float(t[-1])
    t1 = t2 * 10.0 ** -decades
    s, _, _ = window_slope(t, y, t1, t2)
    w = y[t >= t1]
    return Plateau(float(y[-1]), s, abs(s) <= tol, float((w.max() - w.min()) / y[-1]))


def fit_power_law_se(x, y, yerr=None) -> dict[str, float]:
    """Fit ln y = ln A + a ln x (weighted by 1/(yerr/y)^2 when given, else unweighted) with >= 3 points.

    Returns exponent, exponent_se (from the covariance; unweighted: scaled by the residuals), prefactor,
    n_points, chi2_red. Two points have no error estimate: refused.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    m = (x > 0) & (y > 0)
    n = int(m.sum())
    if n < 3:
        raise DomainError(f"a power-law fit with an error needs >= 3 points with x, y > 0; got {n}")
    lx, ly = np.log(x[m]), np.log(y[m])
    A = np.vstack([np.ones(n), lx]).T
    if yerr is not None:
        s = np.asarray(yerr, float)[m] / y[m]
        if np.any(~(s > 0)):
            raise DomainError("yerr must be > 0 at every fitted point")
        w = 1.0 / s
        coef, *_ = np.linalg.lstsq(A * w[:, None], ly * w, rcond=None)
        cov = np.linalg.inv((A * w[:, None] ** 2).T @ A)
        chi2 = float((((ly - A @ coef) * w) ** 2).sum()) / (n - 2)
        cov = cov * max(1.0, chi2)   # errors too small for the scatter: scale them up, never down
    else:
        coef, *_ = np.linalg.lstsq(A, ly, rcond=None)
        r = ly - A @ coef
        chi2 = float(r @ r) / (n - 2)
        cov = np.linalg.inv(A.T @ A) * chi2
    return {"exponent": float(coef[1]), "exponent_se": float(math.sqrt(cov[1, 1])),
            "prefactor": float(math.exp(coef[0])), "n_points": n, "chi2_red": chi2}


def bimodality(V: np.ndarray, n_bins: int = 40) -> dict[str, float]:
    """Two-peakedness of the distribution of ln V on ``n_bins`` bins over [min, max]: the two highest local
    maxima of the counts, the lowest count between them, and ``dip`` = that count / the smaller peak
    (1: one mode; small: two well separated modes)."""
    lv = np.log(np.asarray(V, float))
    c, e = np.histogram(lv, bins=n_bins)
    pad = np.r_[-1, c, -1]
    peaks = [i for i in range(n_bins) if pad[i + 1] > pad[i] and pad[i + 1] >= pad[i + 2]]
    if len(peaks) < 2:
        return {"n_peaks": len(peaks), "dip": 1.0}
    top = sorted(sorted(peaks, key=lambda i: c[i])[-2:])
    valley = int(c[top[0]:top[1] + 1].min())
    x = np.exp(0.5 * (e[1:] + e[:-1]))
    return {"n_peaks": len(peaks), "dip": valley / float(min(c[top[0]], c[top[1]])),
            "V_peak_low": float(x[top[0]]), "V_peak_high": float(x[top[1]]),
            "peak_counts": [int(c[top[0]]), int(c[top[1]])], "valley_count": valley}
