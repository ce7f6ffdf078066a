"""Liquid transport on a DEM trajectory: one engine segment per frame interval (issue 15).

A :class:`TrajectoryRun` takes a :class:`pendular.io.trajectory.Trajectory` (beads
tracked by id, frames read lazily) and runs the network model along it:

* Frame 0: a bridge at every pair with surface gap <= ``bridge_gap``
  (``network_from_packing``), initial volumes as :class:`pendular.Simulation` draws
  them, every contact line advancing at theta_a; bridges beyond their rupture gap
  rupture by the liquid rule before the first interval.
* Each interval [t_k, t_k+1]: the gaps of the existing bridges move from frame k's
  to frame k+1's (minimum image in each frame's box) while the engine integrates the
  flow; a bridge whose gap reaches its rupture gap ruptures by the liquid rule (its
  volume split equally between its two beads, each half shared by the bridges left
  on that bead, or kept as a film).
* At frame k+1: beads that touch (gap <= 0, overlaps accepted by the reader
  included) and carry no bridge form one, at theta_a, with the formation volume of
  the liquid rule (the films of the two beads, topped up to v_new xi^3 from the
  bridges on them; ``v_new`` = 1e-3 R0^3 as ``PrepareConfig``). Bridges are kept in
  sorted (bead_a, bead_b) order; surviving ones carry (V, beta, theta, mode) by pair
  key; donors and new bridges are return-mapped at their new volumes.

Time: t [T0] = (TIMESTEP - TIMESTEP_0) x ``dt`` / ``T0`` (``dt`` = seconds per unit of
the dump's TIMESTEP, i.e. the DEM time step; ``T0`` [s] from :func:`pendular.units.timescales`).
Liquid (bridges + films) is conserved to round-off through every event.

Limitations: beads keep their radii (xi of a bridge is fixed when it forms; frames whose
radii differ from the first are refused); formation needs a frame at which the beads touch
(contacts shorter than the frame spacing are missed).

Lengths R0, volumes R0^3, time T0, angles radians.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from pendular.errors import ConfigError, DomainError, check_range
from pendular.simulation.inputs import ExponentialVolumes, Hysteresis

__all__ = ["TrajectoryRun", "TrajectoryResults", "FRAME_SERIES", "V_NEW", "trial_many"]

#: Default formation volume scale [R0^3] (a new bridge holds at least V_NEW xi^3; PrepareConfig's v_new).
V_NEW = 1e-3

#: Per-frame series of the results Dataset: name -> (units, long name).
FRAME_SERIES = {
    "timestep": ("1", "DEM TIMESTEP of the frame"),
    "n_bridges": ("1", "bridges existing after the frame's events"),
    "n_formed": ("1", "bridges formed at the frame"),
    "n_ruptured": ("1", "bridges ruptured in the interval ending at the frame and at the frame"),
    "liquid_total": ("R0^3", "liquid in bridges and films"),
    "film_V": ("R0^3", "liquid held as films by beads without bridges"),
    "volume_drift": ("1", "(liquid_total - liquid_total at frame 0) / liquid_total at frame 0"),
    "mean_V": ("R0^3", "mean bridge volume"),
    "sigma_v2": ("R0^6", "variance of the bridge volumes"),
    "fraction_advancing": ("1", "fraction of bridges advancing"),
    "fraction_pinned": ("1", "fraction of bridges pinned"),
    "fraction_receding": ("1", "fraction of bridges receding"),
    "time_neighbours_s": ("s", "wall time of the neighbour search and gaps at the frame"),
    "time_events_s": ("s", "wall time of formation, rupture and the network rebuild at the frame"),
    "time_flow_s": ("s", "wall time of the engine over the interval ending at the frame"),
    "time_read_s": ("s", "wall time of reading the frame"),
}


@dataclass
class _Bridges:
    """The existing bridges, sorted by (a, b): incidence, gaps, Derjaguin factors and committed state."""

    a: np.ndarray
    b: np.ndarray
    S: np.ndarray
    xi: np.ndarray
    state: Any        # TransportState of these bridges (same order)

    @property
    def n(self) -> int:
        return int(self.a.size)


@dataclass
class TrajectoryResults:
    """What :meth:`TrajectoryRun.run` returns: the per-frame Dataset and run statistics.

    ``dataset``: xarray Dataset on dimension ``frame`` (coordinate ``time`` [T0], ``time_s``
    [s]) with :data:`FRAME_SERIES`; attributes: the run's options, counts, pendular_version,
    sources. ``stats``: n_frames, n_formed, n_ruptured, wall and per-part times.
    """

    dataset: Any
    stats: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary: the ``pendular run --json`` keys that apply, plus the trajectory counts
        (n_formed, n_ruptured, n_frames) and the per-frame cost split (mean seconds per frame)."""
        ds = self.dataset
        a = ds.attrs

        def last(k: str) -> float:
            return float(ds[k].values[-1])

        out: dict[str, Any] = {
            "n_bridges": int(ds["n_bridges"].values[0]), "n_bridges_final": int(ds["n_bridges"].values[-1]),
            "t_end": float(ds["time"].values[-1]), "sigma_v2": last("sigma_v2"), "mean_V": last("mean_V"),
            "volume_drift": last("volume_drift"), "fraction_advancing": last("fraction_advancing"),
            "fraction_pinned": last("fraction_pinned"), "fraction_receding": last("fraction_receding"),
            "film_volume": last("film_V"), "model": str(a["model"]), "integrator": str(a["integrator"]),
            "theta_r_deg": math.degrees(float(a["theta_r"])), "theta_a_deg": math.degrees(float(a["theta_a"])),
            "seed": int(a.get("seed", -1)), "n_frames": int(ds.sizes["frame"]),
            "n_formed": int(ds["n_formed"].values.sum()), "n_ruptured": int(ds["n_ruptured"].values.sum()),
            "wall_s": float(a["wall_s"]), "R0": float(a["R0"]), "T0_s": float(a["T0_s"]),
        }
        n_int = max(1, out["n_frames"] - 1)
        for k in ("time_neighbours_s", "time_events_s", "time_flow_s", "time_read_s"):
            out[k] = float(ds[k].values[1:].sum()) / n_int     # per frame interval
        out["max_abs_volume_drift"] = float(np.abs(ds["volume_drift"].values).max())
        if "output_path" in a:
            out["out"] = str(a["output_path"])
        out["series"] = {"t": ds["time"].values.tolist(), "n_bridges": ds["n_bridges"].values.tolist(),
                         "sigma_v2": ds["sigma_v2"].values.tolist()}
        return out

    def write(self, path) -> Any:
        """Write the Dataset to netCDF-4 (atomically, through :func:`pendular.io.results.write_results`)."""
        from pendular.io.results import write_results

        return write_results(self.dataset, path)


class TrajectoryRun:
    """The network model along a DEM trajectory: one engine segment per frame interval.

    trajectory : :class:`pendular.io.trajectory.Trajectory` (:func:`pendular.io.trajectory.read_trajectory`).
    hysteresis : :class:`pendular.Hysteresis` (radians).
    volumes : initial volumes of frame 0's bridges: :class:`pendular.ExponentialVolumes` (default
        <V> = 0.02, seed 1) or an array (one per bridge of ``network_from_packing(frame 0)``).
    bridge_gap : frame 0 bridges at gaps <= this [R0] (later bridges form only at contact, gap <= 0).
    v_new : formation volume scale [R0^3] (a new bridge holds at least v_new xi^3 where its beads'
        films and bridges have it; default 1e-3 as PrepareConfig).
    dt : seconds per unit of the dump's TIMESTEP (the DEM time step). T0 : the model time unit [s].
    rupture : "exact" or "willett" (as :class:`pendular.Simulation`).
    model, integrator, table, backend, rtol, atol, conductance : as :class:`pendular.Simulation`;
        atol None = 1e-3 rtol <V> of frame 0, fixed for the whole run.
    attrs : extra attributes of the results Dataset.
    Raises ConfigError / DomainError naming a bad option before any work.
    """

    def __init__(self, trajectory, hysteresis: Hysteresis, *, volumes: ExponentialVolumes | np.ndarray | None = None,
                 bridge_gap: float = 0.0, v_new: float = V_NEW, dt: float = 1.0, T0: float = 1.0,
                 rupture: str = "exact", model: str = "network", integrator: str = "rkc", table=None,
                 backend: str = "numba", rtol: float = 1e-4, atol: float | None = None, conductance: float = 1.0,
                 attrs: dict[str, Any] | None = None):
        from pendular.simulation.events import RUPTURE_CRITERIA

        if not isinstance(hysteresis, Hysteresis):
            raise ConfigError("hysteresis must be a pendular.Hysteresis(theta_r, theta_a) [rad]")
        if not hasattr(trajectory, "frame") or not hasattr(trajectory, "timesteps"):
            raise ConfigError("trajectory must be a pendular.io.trajectory.Trajectory (see read_trajectory)")
        if trajectory.n_frames < 2:
            raise DomainError(f"the trajectory has {trajectory.n_frames} frame(s); a run needs at least 2")
        if rupture not in RUPTURE_CRITERIA:
            raise ConfigError(f"rupture = {rupture!r} is not one of {', '.join(RUPTURE_CRITERIA)}")
        self.trajectory = trajectory
        self.hysteresis = hysteresis
        self.volumes = volumes
        self.bridge_gap = check_range("bridge_gap", bridge_gap, 0.0, math.inf, unit="R0")
        self.v_new = check_range("v_new", v_new, 0.0, 1.0, lo_open=True, unit="R0^3")
        self.dt = check_range("dt", dt, 0.0, math.inf, lo_open=True, hi_open=True, unit="s")
        self.T0 = check_range("T0", T0, 0.0, math.inf, lo_open=True, hi_open=True, unit="s")
        self.rupture, self.model, self.integrator = rupture, model, integrator
        self.backend, self.rtol, self.atol = backend, rtol, atol
        self.conductance = check_range("conductance", conductance, 0.0, math.inf, lo_open=True, hi_open=True)
        self.table = table
        self.attrs: dict[str, Any] = dict(attrs or {})

    def times(self) -> np.ndarray:
        """Model time of every frame [T0]."""
        ts = self.trajectory.timesteps
        return (ts - ts[0]).astype(np.float64) * (self.dt / self.T0)

    # ------------------------------------------------------------------ the run
    def run(self, *, progress: bool = False, threads: int | None = None, flow: bool = True,
            comm=None) -> TrajectoryResults:
        """Run along every frame; returns :class:`TrajectoryResults` (per-frame series, counts, timings).

        flow=False: the events only, without transport between the frames (the limit T0 -> inf:
        at each frame the bridges are return-mapped at the new gaps, ruptured beyond their rupture
        gap and formed at new contacts); used to time everything but the engine.
        comm: an MPI communicator (``mpiexec``): every rank runs the frames' events alike and the
        engine integrates each interval on the ranks (``parallel.launch.Ranks``, decomposed per
        frame); the results are the serial ones bit for bit on every rank (docs/mpi.md).
        """
        from pendular.network.packing import network_from_packing
        from pendular.simulation.engine import Simulation

        w0 = time.perf_counter()
        traj, h = self.trajectory, self.hysteresis
        times = self.times()
        if self.table is None:
            from pendular.bridge.tables import get_table

            self.table = get_table(progress=progress)
        tab = self.table
        f0 = traj.frame(0)
        radii0 = f0.packing.radii.copy()
        n_beads = int(radii0.size)
        net0 = network_from_packing(f0.packing, bridge_gap=self.bridge_gap, conductance=self.conductance)
        sim = Simulation(net0, h, volumes=self.volumes, model=self.model, integrator=self.integrator, table=tab,
                         backend=self.backend, rtol=self.rtol, atol=self.atol, rupture=self.rupture,
                         beyond="rupture", progress_table=progress)
        a0, b0 = sim.liquid.ends()
        ids = sim.liquid.ids
        br = _Bridges(a0[ids], b0[ids], np.array(sim.S[ids]), np.array(sim.xi[ids]), sim.state)
        self.attrs.update({k: v for k, v in sim.attrs.items() if k not in self.attrs})
        film = sim.liquid.film.copy()
        atol = self.atol if self.atol is not None else 1e-3 * self.rtol * float(np.mean(sim.state.V))
        params = replace(sim.params, atol=atol)
        total0 = _total(br.state.V, film)
        rows: list[dict[str, float]] = []
        rows.append(self._row(times[0], int(traj.timesteps[0]), br, film, total0, 0, sim.n_ruptured_beyond,
                              0.0, 0.0, 0.0, 0.0))
        box, periodic = f0.packing.box, f0.packing.periodic
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=traj.n_frames - 1, desc="pendular trajectory", unit="frame", leave=False)
        for k in range(1, traj.n_frames):
            tr = time.perf_counter()
            f = traj.frame(k)
            pk = f.packing
            if not np.array_equal(pk.radii, radii0):
                i = int(np.flatnonzero(pk.radii != radii0)[0])
                raise DomainError(f"{pk.source}: frame at TIMESTEP {f.timestep}: the radius of bead id "
                                  f"{int(traj.ids[i])} changed from {radii0[i] * traj.R0:g} to "
                                  f"{pk.radii[i] * traj.R0:g}; beads must keep their radii along a trajectory")
            tn = time.perf_counter()
            S_next = np.maximum(_gaps(pk, br.a, br.b), 0.0)
            ta, tb = _touching(pk)
            t_neigh = time.perf_counter() - tn
            tf = time.perf_counter()
            n_rupt = 0
            t_jump = 0.0
            if br.n and not flow:
                tj = time.perf_counter()
                br, film, n_rupt = _at_gaps(self.table, params, self.rupture, br, film, S_next, n_beads)
                br.state.t = float(times[k])
                t_jump = time.perf_counter() - tj
            elif br.n:
                from pendular.network.core import make_network

                net = make_network(br.a, br.b, n_beads, S=br.S, xi=br.xi, conductance=self.conductance,
                                   box=box, periodic=periodic)
                sim = Simulation.from_state(net, br.state, params, table=tab, films=film, model=self.model,
                                            integrator=self.integrator, backend=self.backend, rupture=self.rupture)
                sim, S_sim, n_pre = _advance_interval(sim, S_next, float(times[k]), threads=threads, comm=comm)
                n_rupt += n_pre + int(sim.n_ruptured_run)
                live = sim.liquid.ids
                ea, eb = sim.liquid.ends()
                film = sim.liquid.film.copy()
                br = _Bridges(ea[live], eb[live], S_sim[live], np.array(sim.xi[live]), sim.state)
            else:
                br.state.t = float(times[k])
            t_flow = time.perf_counter() - tf - t_jump
            te = time.perf_counter()
            br, film, n_form, n_r2 = self._frame_events(br, film, pk, ta, tb, params, n_beads)
            n_rupt += n_r2
            t_ev = time.perf_counter() - te + t_jump
            box, periodic = pk.box, pk.periodic
            rows.append(self._row(times[k], int(f.timestep), br, film, total0, n_form, n_rupt, t_neigh, t_ev,
                                  t_flow, tn - tr))
            if bar is not None:
                bar.set_postfix_str(f"{br.n} bridges, drift {rows[-1]['volume_drift']:.1e}")
                bar.update(1)
        if bar is not None:
            bar.close()
        wall = time.perf_counter() - w0
        self._final = br
        return self._results(rows, wall, total0)

    def _frame_events(self, br: _Bridges, film: np.ndarray, pk, ta: np.ndarray, tb: np.ndarray, params,
                      n_beads: int):
        """Form bridges at touching pairs without one; return-map the donors; rupture what the rule says."""
        from pendular.transport import TransportState

        n = n_beads + 1
        keys = br.a * n + br.b
        tk = ta * n + tb
        pos = np.searchsorted(keys, tk)
        has = (pos < keys.size) & (keys[np.minimum(pos, max(keys.size - 1, 0))] == tk) if keys.size else \
            np.zeros(tk.size, bool)
        na, nb = ta[~has], tb[~has]
        if na.size == 0:
            return br, film, 0, 0
        r = pk.radii
        xi_new = 2.0 * r[na] * r[nb] / (r[na] + r[nb])
        st = br.state
        V = st.V.copy()
        film = film.copy()
        V_new, formed, donors, film = _form_bridges(na, nb, xi_new, br.a, br.b, V, film, self.v_new, n_beads)
        na, nb, xi_new, V_new = na[formed], nb[formed], xi_new[formed], V_new[formed]
        m = na.size
        if m == 0:           # no liquid on the beads of any new pair: nobody gave anything
            return br, film, 0, 0
        th_a = self.hysteresis.theta_a
        a = np.concatenate([br.a, na])
        b = np.concatenate([br.b, nb])
        order = np.argsort(a * n + b, kind="stable")
        a, b = a[order], b[order]
        S = np.concatenate([br.S, np.zeros(m)])[order]
        xi = np.concatenate([br.xi, xi_new])[order]
        Vm = np.concatenate([V, V_new])[order]
        beta = np.concatenate([st.beta, np.zeros(m)])[order]
        theta = np.concatenate([st.theta, np.full(m, th_a)])[order]
        mode = np.concatenate([st.mode, np.ones(m, st.mode.dtype)])[order]
        P = np.concatenate([st.P, np.zeros(m)])[order]
        where = np.empty(order.size, np.int64)
        where[order] = np.arange(order.size)
        new_idx = where[br.n + np.arange(m)]
        fresh = np.zeros(order.size, bool)
        fresh[new_idx] = True
        todo = np.union1d(where[np.asarray(donors, dtype=np.int64)], new_idx)
        alive, film, n_r = _settle(self.table, params, self.rupture, a, b, S, xi, Vm, beta, theta, mode, P, film,
                                   n_beads, todo, fresh)
        keep = np.flatnonzero(alive)
        new_state = TransportState(Vm[keep], beta[keep], theta[keep], mode[keep], P[keep], t=st.t, h=0.0,
                                   n_steps=st.n_steps, n_rejected=st.n_rejected, n_rhs=st.n_rhs, n_trials=st.n_trials)
        return _Bridges(a[keep], b[keep], S[keep], xi[keep], new_state), film, m, n_r

    def _row(self, t, timestep, br: _Bridges, film, total0, n_form, n_rupt, t_neigh, t_ev, t_flow, t_read):
        st = br.state
        n = br.n
        tot = _total(st.V, film)
        counts = [int(np.count_nonzero(st.mode == q)) for q in (1, 0, -1)] if n else [0, 0, 0]
        return {"time": float(t), "timestep": timestep, "n_bridges": n, "n_formed": n_form, "n_ruptured": n_rupt,
                "liquid_total": tot, "film_V": float(np.sum(film)), "volume_drift": (tot - total0) / total0,
                "mean_V": float(np.mean(st.V)) if n else 0.0, "sigma_v2": float(np.var(st.V)) if n else 0.0,
                "fraction_advancing": counts[0] / max(n, 1), "fraction_pinned": counts[1] / max(n, 1),
                "fraction_receding": counts[2] / max(n, 1), "time_neighbours_s": t_neigh, "time_events_s": t_ev,
                "time_flow_s": t_flow, "time_read_s": t_read}

    def _results(self, rows, wall: float, total0: float) -> TrajectoryResults:
        import xarray as xr

        from pendular import __version__

        t = np.array([r["time"] for r in rows])
        data = {}
        for name, (units, long) in FRAME_SERIES.items():
            v = np.array([r[name] for r in rows])
            data[name] = xr.DataArray(v, dims=("frame",), attrs={"units": units, "long_name": long})
        coords = {"time": ("frame", t, {"units": "T0", "long_name": "model time"}),
                  "time_s": ("frame", t * self.T0, {"units": "s", "long_name": "DEM time"})}
        h = self.hysteresis
        attrs = {"title": "pendular trajectory run", "pendular_version": __version__, "model": self.model,
                 "integrator": self.integrator, "backend": str(self.backend), "theta_r": h.theta_r,
                 "theta_a": h.theta_a, "dtheta_deg": math.degrees(h.dtheta), "rupture_criterion": self.rupture,
                 "bridge_gap": self.bridge_gap, "v_new": self.v_new, "dt_s": self.dt, "T0_s": self.T0,
                 "R0": float(self.trajectory.R0), "n_beads": int(self.trajectory.n_beads),
                 "n_frames": len(rows), "liquid_total0": total0, "rtol": self.rtol, "wall_s": wall,
                 "sources": "\n".join(self.trajectory.paths),
                 "n_formed": int(sum(r["n_formed"] for r in rows)),
                 "n_ruptured": int(sum(r["n_ruptured"] for r in rows)),
                 "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        for k, v in self.attrs.items():
            if isinstance(v, (bool, int, float, str, np.integer, np.floating)):
                attrs.setdefault(k, int(v) if isinstance(v, bool) else v)
        ds = xr.Dataset(data, coords=coords, attrs=attrs)
        stats = {"n_frames": len(rows), "n_formed": attrs["n_formed"], "n_ruptured": attrs["n_ruptured"],
                 "wall_s": wall}
        return TrajectoryResults(ds, stats)

    @property
    def final_bridges(self) -> tuple[np.ndarray, np.ndarray, Any]:
        """(bead_a, bead_b, TransportState) of the bridges after the last frame (after :meth:`run`)."""
        br = getattr(self, "_final", None)
        if br is None:
            raise ConfigError("final_bridges is available after run()")
        return br.a, br.b, br.state


# ---------------------------------------------------------------------- geometry
def _gaps(pk, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Surface gaps [R0] of bead pairs (a, b) in packing ``pk`` (minimum image on its periodic axes)."""
    if a.size == 0:
        return np.zeros(0)
    d = pk.centres[b] - pk.centres[a]
    for ax in range(3):
        if pk.periodic[ax]:
            L = pk.box[ax]
            d[:, ax] -= L * np.round(d[:, ax] / L)
    return np.sqrt(np.einsum("ij,ij->i", d, d)) - pk.radii[a] - pk.radii[b]


def _touching(pk) -> tuple[np.ndarray, np.ndarray]:
    """Pairs (a < b, sorted) of touching beads (gap <= 0) in ``pk``: one cKDTree search."""
    from pendular.network.packing import candidate_pairs

    # the reader's overlap check made the same search (same centres, box and reach): reuse its pairs
    cand = getattr(pk, "candidates", None)
    if cand is not None and cand[0] is pk.centres:
        ia, ib = cand[1], cand[2]
    else:
        ia, ib = candidate_pairs(pk.centres, pk.box, np.array(pk.periodic), 2.0 * float(pk.radii.max()))
    keep = _gaps(pk, ia, ib) <= 0.0
    return ia[keep], ib[keep]


def _total(V: np.ndarray, film: np.ndarray) -> float:
    return math.fsum(V) + math.fsum(film)


# ---------------------------------------------------------------------- the engine and the liquid rule
def _advance_interval(sim, S_next: np.ndarray, t_next: float, *, threads: int | None = None, comm=None):
    """Integrate ``sim`` to ``t_next`` [T0] while the gaps of its bridges move linearly to ``S_next`` [R0] (n,).

    The engine's moving gaps (:meth:`pendular.Simulation.move_gaps`, issue 15.1): a bridge ruptures,
    by the liquid rule, where its gap reaches its rupture gap (counted in ``sim.n_ruptured_run``).
    Returns (sim, the gaps (n,) of its network's bridges at t_next, 0 further ruptures).
    """
    S_next = np.asarray(S_next, dtype=np.float64)
    sim.move_gaps(S_next, float(t_next))
    if comm is not None:    # MPI: this interval's network on the ranks (a new one every frame)
        from pendular.parallel.launch import Ranks

        sim.ranks = Ranks(comm, sim._net, sim.model)
    sim.run(float(t_next), output=[float(t_next)], pdf_times=(), progress=False, threads=threads)
    return sim, S_next, 0


def _at_gaps(tab, params, criterion, br: _Bridges, film, S_next, n_beads: int):
    """The bridges return-mapped at new gaps ``S_next`` (no flow); those beyond their rupture gap rupture
    by the liquid rule. Returns (bridges, film, n_ruptured)."""
    from pendular.transport import TransportState

    todo = np.flatnonzero(S_next != br.S)
    if todo.size == 0:
        return br, film, 0
    st = br.state
    V, beta, theta, mode, P = (np.array(getattr(st, k)) for k in ("V", "beta", "theta", "mode", "P"))
    S = np.array(S_next, dtype=np.float64)
    alive, film, n_r = _settle(tab, params, criterion, br.a, br.b, S, br.xi, V, beta, theta, mode, P,
                               film.copy(), n_beads, todo, np.zeros(S.size, bool))
    keep = np.flatnonzero(alive)
    new = TransportState(V[keep], beta[keep], theta[keep], mode[keep], P[keep], t=st.t, h=0.0,
                         n_steps=st.n_steps, n_rejected=st.n_rejected, n_rhs=st.n_rhs, n_trials=st.n_trials)
    return _Bridges(br.a[keep], br.b[keep], S[keep], br.xi[keep], new), film, n_r


def _form_bridges(na, nb, xi_new, a, b, V, film, v_new: float, n_beads: int):
    """The liquid rule at formation (:meth:`pendular.simulation.events.Liquid.form`) for new pairs (na, nb).

    Each new bridge, in order, takes the films of its two beads and, if they hold less than
    v_new xi^3, the rest from the bridges on its beads (existing and just formed), each giving
    the same fraction of its volume (none more than half); a pair whose beads and bridges hold
    no liquid forms no bridge. ``V`` (existing bridges (a, b)) is lowered in place for the donors.
    Returns (V_new (k,), formed (k,) bool, donors (indices of existing bridges that gave), film).
    """
    from pendular.simulation.events import Liquid

    liquid = Liquid((a, b), a.size, n_beads, film)
    before = V.copy()
    V_new = liquid.form(na, nb, V, v_new * np.asarray(xi_new, dtype=np.float64) ** 3)
    return V_new, V_new > 0.0, np.flatnonzero(V != before), liquid.film


def trial_many(tab, V, S, xi, beta, theta, mode, P, idx, th_r, th_a, a, b) -> list[int]:
    """Return-map bridges ``idx`` at (V, S) from their (beta, theta), in place; the ones outside the table.

    One general-law kernel call over the list (``numba_kernels.commit``, the return mapping of
    ``hysteresis.trial_state``); only if some bridge fails, bridge by bridge to find which."""
    from pendular.backends import numba_kernels as nk
    from pendular.hysteresis import trial_state

    if idx.size == 0:
        return []
    Vs, Ss, xs = V[idx].copy(), S[idx].copy(), xi[idx].copy()
    bs, ts, ms, Ps = beta[idx].copy(), theta[idx].copy(), mode[idx].copy(), P[idx].copy()
    Z = np.zeros(idx.size)
    first, _ = nk.trial_pressures(tab, Vs, Z, 0.0, Ss, xs, bs, ts, th_r, th_a, Ps)
    if first < 0:
        nk.commit(tab, Vs, Z, 0.0, Ss, xs, bs, ts, ms, th_r, th_a, Ps)
        beta[idx], theta[idx], mode[idx], P[idx] = bs, ts, ms, Ps
        return []
    bad = []
    for i in idx.tolist():
        m, bt, th, p, status = trial_state(tab, V[i], S[i], xi[i], beta[i], theta[i], th_r, th_a)
        if status != 0:
            if not S[i] > 0:
                raise DomainError(f"bridge of beads {int(a[i])}-{int(b[i])} at contact left the bridge table "
                                  f"(V = {V[i]:.4g} R0^3, status {status}); allowed V <= the table's V_max xi^3")
            bad.append(i)
            continue
        mode[i], beta[i], theta[i], P[i] = m, bt, th, p
    return bad


def _settle(tab, params, criterion: str, a, b, S, xi, V, beta, theta, mode, P, film, n_beads: int,
            todo: np.ndarray, fresh: np.ndarray):
    """Return-map bridges ``todo`` at their (V, S) (``fresh`` ones: sliding at theta_a from beta = 0);
    rupture by the liquid rule those beyond their rupture gap or outside the table, then the
    receivers in turn, until none is left. Arrays are updated in place; returns (alive (n,)
    bool, film, n_ruptured)."""
    from pendular.simulation.events import Liquid, rupture_gaps

    n = a.size
    liquid = Liquid((a, b), n, n_beads, film)
    th_r, th_a = params.theta_r, params.theta_a
    todo = np.asarray(todo, dtype=np.int64)
    n_rupt = 0
    for _ in range(1000):
        if todo.size == 0:
            break
        bad = []
        new = todo[fresh[todo]]
        if new.size:        # new bridges: sliding at theta_a, the return mapping from beta = 0
            beta[new] = 0.0
            theta[new] = th_a
            bad += trial_many(tab, V, S, xi, beta, theta, mode, P, new, th_a, th_a, a, b)
            fresh[new] = False
        old = todo[~np.isin(todo, new)] if new.size else todo
        bad += trial_many(tab, V, S, xi, beta, theta, mode, P, old, th_r, th_a, a, b)
        gap = todo[S[todo] > 0]
        if gap.size:
            s_star = rupture_gaps(tab, V[gap], xi[gap], theta[gap], criterion)
            bad.extend(gap[S[gap] >= s_star].tolist())
        if not bad:
            break
        bad = sorted(set(bad))
        got = liquid.rupture(np.asarray(bad, dtype=np.int64), V)
        n_rupt += len(bad)
        todo = got
    else:
        raise DomainError("the ruptures at a frame did not settle in 1000 rounds")
    alive = np.ones(n, bool) if liquid.alive is None else liquid.alive.copy()
    return alive, liquid.film, n_rupt
