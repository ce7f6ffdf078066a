"""The one recorder: observables of a run on its output grid, over the bridges it started with.

Bridges may rupture during a run. Scalar series, PDFs and <theta>(V) are over
the bridges that exist at the output time; the binned relaxation <V>(t) of each
initial-volume class counts a ruptured bridge with V = 0 (its liquid went to its
neighbours or to films), so the classes keep their members. ``volume_drift``
includes the liquid held as films by beads without bridges. The recorder is
plain data (``to_dict`` / ``from_dict``) so checkpoints carry it exactly.

Mode labels. The fractions advancing / pinned / receding count *kept* labels:
a bridge takes the integrator's current mode only once its volume has moved by
more than the integrator resolves since its label was last set,
|V - V_ref| > atol + (rtol + eps_32) |V_ref| (atol [R0^3], rtol of the run; eps_32
= 1.19e-7 covers V_ref's float32 storage); otherwise it keeps its label. After the
flows stop, the sign of dV is round-off and the raw mode flips with it; the kept
label is the last one the dynamics resolved. Memory: 1 B (int8 label) + 4 B
(float32 V_ref) per starting bridge.

PDFs come twice: on the fixed log bins over [0.5 min V0, 2 max V0] (``volume_pdf``)
and on bins chosen per PDF time (``adaptive_*``): k equal-count bins between that
time's quantiles, k = min(n_volume_bins, n0 // 10) (at least 1), so every bin holds
about n / k >= 10 bridges and late, narrow distributions keep k points instead of
the 2-3 fixed bins they fall into. <theta>(V) is taken on both.

No bridges left (every one ruptured: a state of the run, not a failure). The output
times are recorded as usual with n_alive = 0: the scalar series follow
:func:`pendular.analysis.observables.summary`'s empty-set convention (every mean,
variance, extreme and fraction 0, never NaN; volume_drift and film_V as always), the
PDFs are 0, <theta>(V) has zero counts (NaN means, the histogram convention) and the
adaptive bins are log-spaced over the fixed bins' range. A recorder started on no
bridges at all takes fixed bins over [1e-6, 1] R0^3 and one initial-volume class.
"""

from __future__ import annotations

import numpy as np

from pendular.analysis import observables as ob

__all__ = ["Recorder", "SERIES"]

_EPS32 = float(np.finfo(np.float32).eps)

#: Scalar series of every run: the observables' SCALARS plus the bridge count and the films.
SERIES = tuple(ob.SCALARS) + ("n_alive", "film_V", "fraction_theta_near_a", "fraction_theta_mid",
                               "fraction_theta_near_r")


class Recorder:
    """Accumulates the observables of one run (see the module docstring).

    V0 : (n0,) volumes of the bridges that exist at t = 0 [R0^3]; ids0 : (n0,) their indices
    among the network's bridges (ascending), or None when they are all of them; total0 : all liquid at t = 0 (bridges + films) [R0^3];
    pdf_times : times [T0] at which PDFs are taken; n_volume_bins, n_initial_bins as in
    :class:`pendular.simulation.OutputGrid`; tolerances : (atol [R0^3], rtol) of the
    integrator, the resolution of the kept mode labels (default: the engine's defaults
    rtol = 1e-4, atol = 1e-3 rtol <V0>; :meth:`set_resolution` changes it).
    """

    def __init__(self, V0: np.ndarray, ids0: np.ndarray, total0: float, pdf_times, n_volume_bins: int,
                 n_initial_bins: int, theta_classes: tuple[float, float] = (-np.inf, np.inf),
                 tolerances: tuple[float, float] | None = None):
        V0 = np.asarray(V0, dtype=np.float64)
        if tolerances is None:
            tolerances = (1e-3 * 1e-4 * float(V0.mean()) if V0.size else 0.0, 1e-4)
        self.set_resolution(*tolerances)
        self.kept_mode: np.ndarray | None = None   # (n0,) int8, set at the first record
        self.V_ref: np.ndarray | None = None       # (n0,) float32: volume when the label was set
        self.n0 = int(V0.size)
        self.ids0 = None if ids0 is None else np.asarray(ids0, dtype=np.int64)
        # a bridge is near theta_a above the first, near theta_r below the second, else mid [rad]
        self.theta_classes = (float(theta_classes[0]), float(theta_classes[1]))
        self.total0 = float(total0)
        self.pdf_times = np.asarray(sorted(pdf_times), dtype=np.float64)
        if V0.size:
            self.pdf_edges = np.geomspace(float(V0.min()) * 0.5, float(V0.max()) * 2.0, int(n_volume_bins) + 1)
            self.init_edges, self.label = ob.initial_volume_bins(V0, int(n_initial_bins))
        else:   # no bridge at the start (see the module docstring)
            self.pdf_edges = np.geomspace(1e-6, 1.0, int(n_volume_bins) + 1)
            self.init_edges, self.label = np.array([1e-6, 1.0]), np.zeros(0, np.int16)
        self.t: list[float] = []
        self.rows: list[dict] = []
        self.binned: list[np.ndarray] = []
        self.pdf_t: list[float] = []
        self.pdf: list[np.ndarray] = []
        self.theta_mean: list[np.ndarray] = []
        self.theta_count: list[np.ndarray] = []
        self.n_adaptive = max(1, min(int(n_volume_bins), self.n0 // 10))
        self.apdf_edges: list[np.ndarray] = []
        self.apdf: list[np.ndarray] = []
        self.atheta_mean: list[np.ndarray] = []
        self.atheta_count: list[np.ndarray] = []

    def set_resolution(self, atol: float, rtol: float) -> None:
        """The integrator's tolerances (atol [R0^3], rtol): volume changes below atol + rtol |V|
        leave a bridge's mode label as it was."""
        if not (atol >= 0 and rtol >= 0 and np.isfinite(atol) and np.isfinite(rtol)):
            from pendular.errors import DomainError

            raise DomainError(f"label resolution atol = {atol!r}, rtol = {rtol!r} is outside [0, inf)")
        self.resolution = (float(atol), float(rtol))

    def kept_labels(self, V: np.ndarray, mode: np.ndarray, pos) -> np.ndarray:
        """Update and return the kept mode labels of the live bridges at positions ``pos`` (slice or
        index array into the starting bridges) with volumes V and current modes ``mode``."""
        if self.kept_mode is None:
            self.kept_mode = np.zeros(self.n0, np.int8)
            self.V_ref = np.zeros(self.n0, np.float32)
            self.kept_mode[pos] = mode
            self.V_ref[pos] = V
            return np.asarray(mode, np.int8)
        ref = self.V_ref[pos].astype(np.float64)
        atol, rtol = self.resolution
        moved = np.abs(V - ref) > atol + (rtol + _EPS32) * np.abs(ref)
        keep = self.kept_mode[pos]
        keep[moved] = mode[moved]
        self.kept_mode[pos] = keep
        r32 = self.V_ref[pos]
        r32[moved] = V[moved]
        self.V_ref[pos] = r32
        return keep

    def _record_pass(self, st, pos):
        """(kept labels of the live bridges, number near theta_a, number near theta_r, the
        initial-volume classes' mean volumes): one numba pass (``_record_kernels.record_pass``)
        where the live bridges' positions are ascending, else :meth:`_record_pass_np` (the same
        bits)."""
        V = np.ascontiguousarray(st.V, dtype=np.float64)
        if self.kept_mode is None or V.size == 0:
            return self._record_pass_np(st, pos)
        if isinstance(pos, slice):
            p = np.zeros(0, np.int64)
        else:
            p = np.ascontiguousarray(pos, dtype=np.int64)
            if p.size > 1 and not np.all(p[1:] > p[:-1]):
                return self._record_pass_np(st, pos)
        from pendular.simulation._record_kernels import record_pass

        nb = self.init_edges.size - 1
        sums = np.zeros(nb)
        labels = np.empty(V.size, np.int8)
        atol, rtol = self.resolution
        hi, lo = self.theta_classes
        n_hi, n_lo = record_pass(V, np.ascontiguousarray(st.mode, dtype=np.int8),
                                 np.ascontiguousarray(st.theta, dtype=np.float64), p, self.kept_mode,
                                 self.V_ref, self.label, float(atol), float(rtol + _EPS32), float(hi),
                                 float(lo), labels, sums)
        cnt = self._class_counts()
        with np.errstate(invalid="ignore", divide="ignore"):
            binned = np.where(cnt > 0, sums / np.maximum(cnt, 1), np.nan)
        return labels, int(n_hi), int(n_lo), binned

    def _class_counts(self) -> np.ndarray:
        """Members of each initial-volume class (fixed for a run: ruptured bridges stay members)."""
        c = getattr(self, "_cnt", None)
        if c is None:
            c = self._cnt = np.bincount(self.label, minlength=self.init_edges.size - 1)
        return c

    def _record_pass_np(self, st, pos):
        """The NumPy twin of :meth:`_record_pass` (and its path for the first record)."""
        labels = self.kept_labels(st.V, st.mode, pos)
        hi, lo = self.theta_classes
        near_a = st.theta > hi
        near_r = (st.theta < lo) & ~near_a
        if st.V.size == self.n0:
            Vfull = st.V
        else:
            Vfull = np.zeros(self.n0)
            Vfull[pos] = st.V
        binned = ob.binned_mean_volume(Vfull, self.label, self.init_edges.size - 1)[0]
        return labels, int(near_a.sum()), int(near_r.sum()), binned

    @property
    def n_recorded(self) -> int:
        """Output times recorded so far (the next grid index to record)."""
        return len(self.t)

    def record(self, st, ids: np.ndarray | None, film_total: float) -> None:
        """Record the state ``st`` of the live bridges ``ids`` (indices into the network's bridges;
        None: every bridge exists)."""
        pos = slice(None) if st.V.size == self.n0 else (ids if self.ids0 is None
                                                         else np.searchsorted(self.ids0, ids))
        labels, n_hi, n_lo, binned = self._record_pass(st, pos)
        row = ob.summary(st.V, st.P, st.theta, labels, None)
        row["volume_drift"] = (row["total_V"] + film_total - self.total0) / self.total0
        row["n_alive"] = float(st.V.size)
        row["film_V"] = float(film_total)
        n = max(st.V.size, 1)
        row["fraction_theta_near_a"] = float(n_hi) / n
        row["fraction_theta_near_r"] = float(n_lo) / n
        row["fraction_theta_mid"] = (1.0 - row["fraction_theta_near_a"] - row["fraction_theta_near_r"]
                                     if st.V.size else 0.0)
        self.t.append(float(st.t))
        self.rows.append(row)
        self.binned.append(binned)
        while (self.pdf_times.size > len(self.pdf_t)
               and self.pdf_times[len(self.pdf_t)] <= st.t * (1 + 1e-12) + 1e-300):
            self.pdf_t.append(float(st.t))
            self.pdf.append(ob.volume_pdf(st.V, self.pdf_edges))
            m, c = ob.theta_vs_volume(st.V, st.theta, self.pdf_edges)
            self.theta_mean.append(m)
            self.theta_count.append(c)
            e = ob.adaptive_edges(st.V, self.n_adaptive, (self.pdf_edges[0], self.pdf_edges[-1]))
            self.apdf_edges.append(e)
            self.apdf.append(ob.volume_pdf(st.V, e))
            m, c = ob.theta_vs_volume(st.V, st.theta, e)
            self.atheta_mean.append(m)
            self.atheta_count.append(c)

    # ---- checkpoints ------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Plain data (arrays copied) for a checkpoint."""
        d = {}
        for k, v in self.__dict__.items():
            if k.startswith("_"):   # caches derived from the data (``_cnt``)
                continue
            if isinstance(v, np.ndarray):
                d[k] = v.copy()
            elif isinstance(v, list):
                d[k] = [x.copy() if isinstance(x, np.ndarray) else (dict(x) if isinstance(x, dict) else x)
                        for x in v]
            else:
                d[k] = v
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "Recorder":
        r = cls.__new__(cls)
        r.__dict__.update(d)
        for k in ("t", "rows", "binned", "pdf_t", "pdf", "theta_mean", "theta_count"):
            r.__dict__[k] = list(d[k])
        for k in ("apdf_edges", "apdf", "atheta_mean", "atheta_count"):   # absent in older checkpoints
            r.__dict__[k] = list(d.get(k, []))
        r.n_adaptive = int(d.get("n_adaptive", max(1, min(len(d["pdf_edges"]) - 1, r.n0 // 10))))
        r.n0, r.total0 = int(d["n0"]), float(d["total0"])
        r.theta_classes = tuple(float(x) for x in d["theta_classes"])
        if "resolution" not in d:   # a checkpoint written before labels were kept: they start afresh
            r.kept_mode, r.V_ref = None, None
            r.resolution = (0.0, 0.0)
        return r

    # ---- output -----------------------------------------------------------------------
    def data(self) -> dict[str, np.ndarray]:
        """Named arrays in the results schema (:data:`pendular.io.results.VARIABLES`)."""
        nb, ni = self.pdf_edges.size - 1, self.init_edges.size - 1

        def stack(x, w):
            return np.array(x) if x else np.zeros((0, w))

        out: dict[str, np.ndarray] = {k: np.array([r[k] for r in self.rows]) for k in SERIES}
        e = self.pdf_edges
        out.update({
            "time": np.array(self.t), "pdf_time": np.array(self.pdf_t), "volume_edge": e,
            "volume": np.sqrt(e[1:] * e[:-1]), "volume_pdf": stack(self.pdf, nb),
            "theta_vs_V": stack(self.theta_mean, nb), "theta_count": stack(self.theta_count, nb),
            "binned_mean_V": stack(self.binned, ni), "initial_bin_lo": self.init_edges[:-1],
            "initial_bin_hi": self.init_edges[1:],
            "initial_bin_count": np.bincount(self.label, minlength=ni)})
        if len(self.apdf) == len(self.pdf):   # a run continued from an older checkpoint has none
            ka = self.n_adaptive
            ea = stack(self.apdf_edges, ka + 1)
            out.update({"adaptive_volume_edge": ea, "adaptive_volume": np.sqrt(ea[:, 1:] * ea[:, :-1]),
                        "adaptive_volume_pdf": stack(self.apdf, ka), "adaptive_theta_vs_V": stack(self.atheta_mean, ka),
                        "adaptive_theta_count": stack(self.atheta_count, ka)})
        return out

