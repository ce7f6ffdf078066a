"""The output grid of a run: when observables are recorded, and how a restart extends it."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pendular.errors import DomainError

__all__ = ["OutputGrid"]

#: Output times closer than this (relative) are one time: a grid time a round-off below t_end
#: would otherwise ask the integrator for a step of 1e-17.
_SAME = 1e-12


def _merge(times: np.ndarray) -> np.ndarray:
    """Sorted unique times, with times within round-off of a later one dropped (the later kept)."""
    t = np.unique(np.asarray(times, dtype=np.float64))
    if t.size < 2:
        return t
    keep = np.ones(t.size, bool)
    keep[:-1] = np.diff(t) > _SAME * np.maximum(np.abs(t[1:]), 1e-300)
    return t[keep]


@dataclass(frozen=True)
class OutputGrid:
    """What is recorded and when.

    n_times : points of the time grid: t = 0, then n_times - 1 log-spaced times from
        t_first to t_end [T0] (t_end exact).
    t_first : first non-zero output time [T0] (clipped to t_end).
    pdf_times : times [T0] of the volume PDFs and <theta>(V) (added to the grid);
        empty: t = 0 and 4 log-spaced grid times.
    n_volume_bins : bins of the volume PDFs (log-spaced over 0.5 min V0 .. 2 max V0).
    n_initial_bins : classes of bridges by initial volume for the binned relaxation <V>(t).
    theta_class : width [rad] of the contact-angle classes: a bridge is "near theta_a" if
        theta > theta_a - theta_class, else "near theta_r" if theta < theta_r + theta_class,
        else "mid" (the paper's Fig. 5c counts angles, not mode labels).
    """

    n_times: int = 60
    t_first: float = 1e-5
    pdf_times: tuple[float, ...] = field(default=())
    n_volume_bins: int = 40
    n_initial_bins: int = 10
    theta_class: float = 0.03490658503988659   # 2 deg

    def __post_init__(self) -> None:
        if isinstance(self.n_times, bool) or int(self.n_times) != self.n_times or not 2 <= self.n_times <= 100000:
            raise DomainError(f"n_times = {self.n_times!r} is outside the allowed range [2, 100000] (integer)")
        if not (math.isfinite(self.t_first) and self.t_first > 0):
            raise DomainError(f"t_first = {self.t_first!r} T0 is outside the allowed range (0, inf) T0")
        for t in self.pdf_times:
            if not (math.isfinite(t) and t >= 0):
                raise DomainError(f"pdf_times contains {t!r}; allowed: finite times >= 0 T0")
        if not 2 <= int(self.n_volume_bins) <= 10000:
            raise DomainError(f"n_volume_bins = {self.n_volume_bins!r} is outside the allowed range [2, 10000]")
        if not 1 <= int(self.n_initial_bins) <= 1000:
            raise DomainError(f"n_initial_bins = {self.n_initial_bins!r} is outside the allowed range [1, 1000]")
        if not (math.isfinite(self.theta_class) and 0 < self.theta_class <= math.pi / 4):
            raise DomainError(f"theta_class = {self.theta_class!r} rad is outside the allowed range (0, pi/4] rad")
        object.__setattr__(self, "pdf_times", tuple(float(t) for t in self.pdf_times))

    def times(self, t_end: float, t_start: float = 0.0) -> np.ndarray:
        """Output times [T0] from t_start (recorded first) to t_end (exact, last)."""
        if not (math.isfinite(t_end) and t_end > t_start):
            raise DomainError(f"t_end = {t_end!r} T0 is outside the allowed range ({t_start:g}, inf) T0")
        lo = max(self.t_first, t_start)
        span = np.geomspace(lo, t_end, self.n_times - 1) if lo < t_end else np.array([t_end])
        extra = [t for t in self.pdf_times if t_start < t <= t_end]
        grid = _merge(np.concatenate([[t_start], span[span > t_start], extra, [t_end]]))
        grid[-1] = t_end
        return grid

    def pdf_grid(self, times: np.ndarray) -> np.ndarray:
        """Times of the volume PDFs: the configured ones on the grid, or t_0 and 4 log-spaced grid times."""
        if self.pdf_times:
            want = np.asarray(self.pdf_times)
            idx = np.unique(np.clip(np.searchsorted(times, want * (1 - _SAME)), 0, times.size - 1))
            return times[idx]
        sel = np.unique(np.round(np.geomspace(1, times.size - 1, min(4, times.size - 1))).astype(int))
        return np.concatenate([[times[0]], times[sel]])

    @staticmethod
    def extend(times: np.ndarray, t_end_new: float) -> np.ndarray:
        """A grid ending at t_end_new that keeps ``times`` and continues at their last log spacing."""
        times = np.asarray(times, dtype=np.float64)
        t_old = float(times[-1])
        if not t_end_new > t_old:
            return times
        pos = times[times > 0]
        ratio = pos[-1] / pos[-2] if pos.size >= 2 else 10.0
        ratio = ratio if ratio > 1.0 + 1e-9 else 10.0
        k = max(1, math.ceil(math.log(t_end_new / t_old) / math.log(ratio) - 1e-9))
        new = t_old * ratio ** np.arange(1, k + 1)
        grid = _merge(np.concatenate([times, new[new < t_end_new], [t_end_new]]))
        grid[-1] = t_end_new
        return grid
