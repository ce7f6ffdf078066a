"""The run loop: integrate to a log-spaced grid of output times, record observables, checkpoint."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from pendular.analysis import observables as obs
from pendular.errors import ConfigError, DomainError
from pendular.transport.integrators import TransportProblem, get_integrator
from pendular.transport.state import IntegrationError, TransportParams, TransportState

__all__ = ["simulate", "SimulationResult"]


@dataclass
class SimulationResult:
    """Observables on the output grid and run statistics.

    t : (k,) output times [T0] (the first is the start time).
    series : name -> (k,) arrays, names and units in ``pendular.analysis.observables.SCALARS``.
    pdf_t : (kp,) times of the volume PDFs; pdf_edges (nb+1,) [R0^3] log-spaced;
    pdf : (kp, nb) densities [1/R0^3]; theta_mean (kp, nb) [rad] (NaN where a bin is
    empty), theta_count (kp, nb).
    init_edges : (nbin+1,) initial-volume bin edges [R0^3]; binned_V : (k, nbin)
    mean current volume of each initial-volume bin (NaN where empty); init_count (nbin,).
    state : final TransportState. stats : run statistics (see :func:`simulate`).
    """

    t: np.ndarray
    series: dict
    pdf_t: np.ndarray
    pdf_edges: np.ndarray
    pdf: np.ndarray
    theta_mean: np.ndarray
    theta_count: np.ndarray
    init_edges: np.ndarray
    binned_V: np.ndarray
    init_count: np.ndarray
    state: TransportState
    stats: dict = field(default_factory=dict)

    def final(self) -> dict:
        """Final values of the scalar series plus the statistics (JSON-ready floats/ints)."""
        out = {k: float(v[-1]) for k, v in self.series.items()}
        out.update(self.stats)
        return out


class _Recorder:
    """Accumulates observables at output times; exportable for checkpoints."""

    def __init__(self, V0, total_V0, pdf_times, n_pdf_bins, n_initial_bins, V_lo=None, V_hi=None):
        self.total_V0 = float(total_V0)
        self.pdf_times = np.asarray(sorted(pdf_times), dtype=np.float64)
        lo = float(np.min(V0)) if V_lo is None else V_lo
        hi = float(np.max(V0)) if V_hi is None else V_hi
        self.pdf_edges = np.geomspace(lo * 0.5, hi * 2.0, n_pdf_bins + 1)
        self.init_edges, self.label = obs.initial_volume_bins(V0, n_initial_bins)
        self.t, self.rows, self.binned = [], [], []
        self.pdf, self.theta_mean, self.theta_count, self.pdf_t = [], [], [], []

    def record(self, st):
        self.t.append(float(st.t))
        self.rows.append(obs.summary(st.V, st.P, st.theta, st.mode, self.total_V0))
        self.binned.append(obs.binned_mean_volume(st.V, self.label, self.init_edges.size - 1)[0])

    def record_pdf(self, st):
        self.pdf_t.append(float(st.t))
        self.pdf.append(obs.volume_pdf(st.V, self.pdf_edges))
        m, c = obs.theta_vs_volume(st.V, st.theta, self.pdf_edges)
        self.theta_mean.append(m)
        self.theta_count.append(c)

    def to_dict(self):
        return {k: (v.copy() if isinstance(v, np.ndarray) else [x.copy() if isinstance(x, np.ndarray)
                                                             else (dict(x) if isinstance(x, dict) else x)
                                                             for x in v] if isinstance(v, list) else v)
                for k, v in self.__dict__.items()}

    @classmethod
    def from_dict(cls, d):
        r = cls.__new__(cls)
        r.__dict__.update(d)
        for k in ("t", "rows", "binned", "pdf", "theta_mean", "theta_count", "pdf_t"):
            r.__dict__[k] = list(d[k])
        return r

    def result(self, st, stats):
        nb = self.pdf_edges.size - 1
        ni = self.init_edges.size - 1
        series = {k: np.array([r[k] for r in self.rows]) for k in obs.SCALARS}
        stack = (lambda x, w: np.array(x) if x else np.zeros((0, w)))
        return SimulationResult(
            t=np.array(self.t), series=series, pdf_t=np.array(self.pdf_t), pdf_edges=self.pdf_edges,
            pdf=stack(self.pdf, nb), theta_mean=stack(self.theta_mean, nb),
            theta_count=stack(self.theta_count, nb), init_edges=self.init_edges,
            binned_V=stack(self.binned, ni), init_count=np.bincount(self.label, minlength=ni),
            state=st, stats=stats)


def simulate(network, state, params: TransportParams, *, table=None, model="network",
             integrator="rkc", t_end, output_times=None, n_output=40, pdf_times=None,
             n_pdf_bins=60, n_initial_bins=10, observers=(), checkpoint_every=None,
             checkpoint_cb=None, resume=None, progress=True, backend="numba",
             threads=None) -> SimulationResult:
    """Integrate the bridge volumes from ``state.t`` to ``t_end`` and record observables.

    network : BridgeNetwork. state : TransportState (updated in place), e.g. from
    :func:`pendular.transport.initial_state`. params : TransportParams (angles in rad).
    table : BridgeTable (default ``pendular.bridge.tables.get_table()``).
    model : "network" or "meanfield". integrator : a name in
    ``pendular.transport.INTEGRATORS`` ("euler", "rkc").
    t_end [T0]; output_times : increasing times [T0] (default: ``n_output``
    log-spaced from 1e-6 t_end, see ``observables.log_time_grid``); the start
    time is always recorded first. pdf_times : times (subset of the grid; default
    first, 4 log-spaced, last) at which volume PDFs and <theta>(V) are stored.
    observers : callables ``f(t, state)`` called at every output time.
    checkpoint_every : wall-clock seconds between checkpoints (taken at step
    boundaries; None = only at the end); checkpoint_cb(payload: dict) receives
    them, and also the last good state if the run fails. ``resume=payload``
    continues such a checkpoint bit-for-bit (pass the same network, params,
    table, integrator, backend and output grid; ``state`` is ignored).
    progress : tqdm bar on stderr (simulated time, step, throughput).
    threads : numba threads for the run (default: all, but 1 below 50 000
    bridges, where a parallel region costs more than it saves).

    Returns :class:`SimulationResult`; ``stats`` has n_bridges, t_end, integrator,
    model, backend, rhs_evaluations (flux evaluations of the whole network),
    trial_evaluations (hysteresis-trial passes incl. stiffness bounds and
    commits), n_steps, n_rejected, wall_s, bridge_steps_per_s (n_bridges *
    rhs_evaluations / wall_s), volume_drift.
    Raises IntegrationError (where, when; ``.state`` the last good state) on
    NaN/inf or when a bridge leaves the table.
    """
    Integrator = get_integrator(integrator)
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end)):
        raise DomainError(f"t_end = {t_end!r} is outside the allowed range (t0, inf)")
    if table is None:
        from pendular.bridge.tables import get_table
        table = get_table()
    if resume is not None:
        for key, val in (("integrator", integrator), ("model", model)):
            if resume.get(key) != val:
                raise ConfigError(f"resume checkpoint has {key} = {resume.get(key)!r}, not {val!r}")
        st = TransportState.from_dict(resume["state"])
        rec = _Recorder.from_dict(resume["recorder"])
        atol = resume["atol"]
    else:
        st = state
        if not isinstance(st, TransportState):
            raise ConfigError("state must be a TransportState (see pendular.transport.initial_state)")
        rec = None
        atol = params.atol
    if st.n_bridges != network.n_bridges:
        raise DomainError(f"state has {st.n_bridges} bridges; the network has {network.n_bridges}")
    if not t_end > st.t:
        raise DomainError(f"t_end = {t_end!r} is outside the allowed range ({st.t:g}, inf)")
    grid = (obs.log_time_grid(t_end - st.t, n_output) + st.t if output_times is None
            else np.asarray(output_times, dtype=np.float64))
    if resume is not None and output_times is None:
        grid = np.asarray(resume["grid"])
    if grid.ndim != 1 or grid.size == 0 or np.any(np.diff(grid) <= 0) or not np.all(np.isfinite(grid)):
        raise DomainError("output_times must be a non-empty, strictly increasing, finite 1-d array")
    if grid[-1] > t_end * (1 + 1e-12) or grid[0] < 0:
        raise DomainError(f"output_times must lie in [0, t_end = {t_end:g}]")
    if grid[-1] < t_end:
        grid = np.append(grid, float(t_end))
    if atol is None:
        atol = 1e-3 * params.rtol * float(np.mean(st.V))
    pb = TransportProblem(network, table, params, model=model, backend=backend, atol=atol)
    scheme = Integrator(pb)
    pb.adopt(st)
    if rec is None:
        if pdf_times is None:
            sel = np.unique(np.round(np.geomspace(1, grid.size, min(5, grid.size))).astype(int) - 1)
            pdf_times = [st.t] + list(grid[sel])
        rec = _Recorder(st.V, float(np.sum(st.V)), pdf_times, n_pdf_bins, n_initial_bins)
        rec.record(st)
        if rec.pdf_times.size and abs(rec.pdf_times[0] - st.t) <= 1e-12 * max(1.0, abs(st.t)):
            rec.record_pdf(st)
        for f in observers:
            f(st.t, st)

    def payload():
        return {"state": st.to_dict(), "recorder": rec.to_dict(), "integrator": integrator,
                "model": model, "atol": atol, "grid": grid.copy(), "t_end": float(t_end)}

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=int(grid.size), desc="pendular", unit="out", leave=False)
    import numba

    threads_before = numba.get_num_threads()
    if threads is None:
        threads = 1 if network.n_bridges < 50_000 else threads_before
    numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    n_rhs0 = st.n_rhs
    w0 = time.perf_counter()
    last_ck = w0
    pdf_todo = [t for t in rec.pdf_times if t > st.t]
    try:
        for t_out in grid:
            if t_out <= st.t:
                continue
            while st.t < t_out:
                scheme.step(st, t_out)
                if checkpoint_every is not None and checkpoint_cb is not None:
                    now = time.perf_counter()
                    if now - last_ck >= checkpoint_every:
                        checkpoint_cb(payload())
                        last_ck = now
            rec.record(st)
            while pdf_todo and pdf_todo[0] <= st.t * (1 + 1e-12):
                rec.record_pdf(st)
                pdf_todo.pop(0)
            for f in observers:
                f(st.t, st)
            if bar is not None:
                wall = time.perf_counter() - w0
                bar.set_postfix_str(f"t={st.t:.3g} h={st.h:.2g} "
                                    f"{network.n_bridges * (st.n_rhs - n_rhs0) / max(wall, 1e-9):.3g} br-rhs/s")
                bar.update(1)
    except IntegrationError as e:
        e.state = st
        if checkpoint_cb is not None:
            checkpoint_cb(payload())
        raise
    finally:
        numba.set_num_threads(threads_before)
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - w0
    n_rhs = st.n_rhs - n_rhs0
    stats = {"n_bridges": network.n_bridges, "t_end": float(st.t), "integrator": integrator,
             "model": model, "backend": pb.backend.name, "rhs_evaluations": int(st.n_rhs),
             "trial_evaluations": int(st.n_trials), "n_steps": int(st.n_steps),
             "n_rejected": int(st.n_rejected), "wall_s": wall,
             "bridge_steps_per_s": network.n_bridges * n_rhs / wall if wall > 0 else 0.0,
             "volume_drift": rec.rows[-1]["volume_drift"]}
    if checkpoint_cb is not None:
        checkpoint_cb(payload())
    return rec.result(st, stats)
