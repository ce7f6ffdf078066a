"""The engine: one :class:`Simulation` for every bridge network (lattices, prepared beds, packings).

A simulation owns the committed state of the bridges that exist, the liquid
held as films, the recorder and the output grid. ``run`` integrates the bridge
volumes with a registered scheme (``pendular.transport.INTEGRATORS``) through the
output times; bridges that drain to their rupture gap are *events*: they
rupture with the paper's liquid rule (:mod:`pendular.simulation.events`) and the
run goes on, on the network of the remaining bridges. Checkpoints hold
everything needed to continue bit for bit, and a continued run may end later
than the original one.

Units: lengths R0, volumes R0^3, pressures gamma/R0, time T0, angles radians.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pendular.errors import ConfigError, DomainError, PendularError
from pendular.simulation.events import AT_RUPTURE, FOLD_RATIO, RUPTURE_CRITERIA, Liquid, rupture_gaps
from pendular.simulation.grid import OutputGrid
from pendular.simulation.inputs import ExponentialVolumes, Hysteresis
from pendular.simulation.moving import GAP_RUPTURE_RTOL, LinearGaps
from pendular.simulation.recorder import Recorder

__all__ = ["Simulation", "RunFailed", "CheckpointWarning", "CHECKPOINT_FORMAT"]

#: Format tag of the engine's checkpoint payload. 3: the state carries the RKC step controller's
#: memory (rho, rho_age, rho_interval, err_old, h_old), without which a continued run would not
#: take the uninterrupted run's steps.
CHECKPOINT_FORMAT = "pendular-simulation-3"

Observer = Callable[[float, Any], None]


class CheckpointWarning(UserWarning):
    """A checkpoint could not be written (full disk, ...); the run went on and the previous file is kept."""


class RunFailed(PendularError):
    """A run met NaN/inf or left the bridge table other than by a rupture (message: where, when)."""


def eta_text(wall: float, t: float, t_ref: float, t_end: float) -> str:
    """Projected remaining wall time of a run that advances in log time, e.g. ``"eta 3.2 min"``.

    ``wall`` seconds took the run from ``t_ref`` to ``t`` [T0] (both > 0); the
    rest, log(t_end / t), is assumed to cost the same wall time per unit of
    log(t). '' when it cannot be estimated yet (t <= t_ref).
    """
    if not (t > t_ref > 0 and t_end > 0 and wall >= 0):
        return ""
    left = wall * max(math.log(t_end / t), 0.0) / math.log(t / t_ref)
    if not math.isfinite(left):
        return ""
    if left < 60:
        return f"eta {left:.0f} s"
    if left < 3600:
        return f"eta {left / 60:.1f} min"
    if left < 86400 * 3:
        return f"eta {left / 3600:.1f} h"
    return f"eta {left / 86400:.1f} d"


def _per_bridge(a: np.ndarray, n: int) -> np.ndarray:
    """A per-bridge view of a (n,) or uniform (1,) network parameter (no copy for the uniform case)."""
    a = np.asarray(a, dtype=np.float64)
    return np.broadcast_to(a, (n,)) if a.size == 1 else a


class Simulation:
    """Liquid transport with contact-line hysteresis on one bridge network.

    network : a :class:`pendular.network.BridgeNetwork` or
        :class:`pendular.network.CubicLattice` (bridges with their gaps S [R0] and
        Derjaguin factors xi; per-bead film conductances).
    hysteresis : :class:`pendular.Hysteresis` (theta_r, theta_a in radians).
    volumes : :class:`pendular.ExponentialVolumes` (default: <V> = 0.02 R0^3, seed 1)
        or an array (n_bridges,) of initial volumes [R0^3]. Every bridge starts
        advancing at theta_a, as in the paper.
    films : (n_beads,) liquid held by beads without bridges at t = 0 [R0^3] (default 0).
    model : "network" (dV_i/dt = sum_j C_ij (P_j - P_i)) or "meanfield"
        (dV_i/dt = C <N_c> (<P> - P_i), C the network's mean film conductance).
    integrator : a registered scheme ("rkc", the default, or "euler", the paper's).
    table : a bridge table (:func:`pendular.load_table`; default: the "default" preset).
    backend : "numba" or "numpy" (the slow, obviously correct reference).
    rtol, atol : tolerances of the adaptive schemes (atol [R0^3]; None = 1e-3 rtol <V>).
    rupture : the criterion for bridges at gaps S > 0, before and during the run: "exact"
        (at the Young-Laplace rupture gap, where the stable bridge ceases to exist) or
        "willett" (at Willett's S* when that comes first, checked after every step, as the
        paper's agitation does); bridges at contact (S = 0) never rupture.
    beyond : what to do with bridges that start beyond their rupture gap: "rupture"
        them with the liquid rule before the run, or "error".
    T0 : the time unit in seconds, for ``time_s`` coordinates in the results (optional).
    attrs : extra attributes for the results file (the run layer puts the
        configuration, the seed and the source of the network here).

    Raises DomainError / ConfigError naming the bad value before any work.
    """

    def __init__(self, network, hysteresis: Hysteresis, *, volumes: ExponentialVolumes | np.ndarray | None = None,
                 films: np.ndarray | None = None, model: str = "network", integrator: str = "rkc",
                 table=None, backend: str = "numba", rtol: float = 1e-4, atol: float | None = None,
                 rupture: str = "exact", beyond: str = "rupture", T0: float | None = None,
                 attrs: dict[str, Any] | None = None, progress_table: bool = True, _state=None):
        from pendular.transport import TransportParams, get_integrator

        if not isinstance(hysteresis, Hysteresis):
            raise ConfigError("hysteresis must be a pendular.Hysteresis(theta_r, theta_a) [rad] "
                              "(or Hysteresis.from_degrees(...))")
        if model not in ("network", "meanfield"):
            raise ConfigError(f"model = {model!r} is not one of network, meanfield")
        get_integrator(integrator)
        if rupture not in RUPTURE_CRITERIA:
            raise ConfigError(f"rupture = {rupture!r} is not one of {', '.join(RUPTURE_CRITERIA)}")
        if beyond not in ("rupture", "error"):
            raise ConfigError(f"beyond = {beyond!r} is not one of rupture, error")
        if T0 is not None and not (math.isfinite(T0) and T0 > 0):
            raise DomainError(f"T0 = {T0!r} s is outside the allowed range (0, inf) s")
        if network.n_bridges == 0:
            raise DomainError("the network has no bridges; nothing to run")
        from pendular.backends import get_backend

        get_backend(backend)
        if table is None:
            from pendular.bridge.tables import get_table

            table = get_table(progress=progress_table)
        C = np.asarray(getattr(network, "conductance", np.ones(1)), dtype=np.float64)
        self.network = network
        self.hysteresis = hysteresis
        self.table = table
        # the name for the results file; a backend object (engine benchmarks) is kept for the kernels
        self.model, self.integrator, self.backend = model, integrator, backend
        self.backend_name = backend if isinstance(backend, str) else getattr(backend, "name", type(backend).__name__)
        self.rupture, self.beyond, self.T0 = rupture, beyond, T0
        self.attrs: dict[str, Any] = dict(attrs or {})
        self.params = TransportParams(theta_r=hysteresis.theta_r, theta_a=hysteresis.theta_a,
                                      C_meanfield=float(C.mean()), rtol=rtol, atol=atol)
        n = network.n_bridges
        self._uniform = np.asarray(network.S).size == 1 and float(network.S[0]) == 0.0 \
            and np.asarray(network.xi).size == 1
        self.S = _per_bridge(network.S, n)
        self._willett = rupture == "willett" and not self._uniform and bool(np.any(np.asarray(network.S) > 0))
        self.xi = _per_bridge(network.xi, n)
        self.liquid = Liquid(self._ends, n, network.n_beads, films)
        #: the gap path of the starting bridges while gaps move (:meth:`move_gaps`), else None
        self._gaps: LinearGaps | None = None
        self._grow = None           # (n,) bool: the gap grows on the current path
        self._gaps_moved = False    # move_gaps was called: self.S is this simulation's own array
        self._gap_memo = None       # (S, S*) of each growing bridge at the last step (the secant aim)
        #: (t [T0], starting bridge, S [R0], V [R0^3]) of every bridge ruptured while gaps moved, in order
        #: (this process's runs only: not part of checkpoints)
        self.gap_ruptures: list[tuple[float, int, float, float]] = []
        self.n_redrawn = 0
        self.volume_source = "given"
        V0 = self._initial_volumes(volumes) if _state is None else np.array(_state.V, dtype=np.float64)
        self.n_ruptured_beyond = self._rupture_beyond(V0) if _state is None else 0
        self.n_ruptured_run = 0
        self._net = self._live_network()
        from pendular.transport import initial_state

        V_live = V0 if self.liquid.all_alive else V0[self.liquid.ids]
        # on a uniform network V0 is not kept (below): the state may take the drawn array itself
        self.state = (initial_state(self._net, table, self.params, volumes=V_live, backend=backend,
                                    copy=not (self._uniform and V_live is V0))
                      if _state is None else _state)
        # volumes at t = 0 (after the rupture of bridges beyond their gap), per original bridge; on a
        # uniform network nobody ruptures and state.V holds them until the first step (no copy kept)
        self.V0 = None if self._uniform else V0
        self.total0 = float(self.state.V.sum()) + self.liquid.film_total()
        self.recorder: Recorder | None = None
        self.grid: np.ndarray | None = None
        self.atol = atol
        self._bridge_rhs = 0.0        # sum over segments of live bridges x flux evaluations
        #: None (one process), or a :class:`pendular.parallel.launch.Ranks`: integrate on MPI ranks
        #: (each rank its local bridges) and gather the global state at every output time
        self.ranks = None

    # ------------------------------------------------------------------ construction helpers
    @classmethod
    def from_bed(cls, bed, hysteresis: Hysteresis, **kw) -> "Simulation":
        """A run on a prepared bed (set-up A): its bridges, agitation volumes and films."""
        kw.setdefault("volumes", bed.V)
        kw.setdefault("films", bed.film)
        conductance = kw.pop("conductance", 1.0)
        return cls(bed.to_network(conductance=conductance), hysteresis, **kw)

    @classmethod
    def from_state(cls, network, state, params, *, table, model: str = "network", integrator: str = "rkc",
                   backend: str = "numba", films=None, **kw) -> "Simulation":
        """A simulation that starts from a given state and exact TransportParams (engine-level use).

        ``state`` : a :class:`pendular.transport.TransportState` of every bridge of ``network``;
        ``params`` : :class:`pendular.transport.TransportParams` (kept as they are, numerics included).
        """
        from pendular.transport import TransportState

        if not isinstance(state, TransportState):
            raise ConfigError("state must be a TransportState (see pendular.transport.initial_state)")
        if state.n_bridges != network.n_bridges:
            raise DomainError(f"state has {state.n_bridges} bridges; the network has {network.n_bridges}")
        hyst = Hysteresis(params.theta_r, params.theta_a)
        sim = cls(network, hyst, volumes=state.V, films=films, model=model, integrator=integrator, table=table,
                  backend=backend, rtol=params.rtol, atol=params.atol, _state=state, **kw)
        sim.params = params
        return sim

    @classmethod
    def from_config(cls, cfg, **kw) -> "Simulation":
        """The simulation a :class:`pendular.RunConfig` describes (see :mod:`pendular.runs`)."""
        from pendular.runs import simulation_from_config

        return simulation_from_config(cfg, **kw)

    @classmethod
    def restart(cls, path: str | Path, **kw) -> "Simulation":
        """The simulation saved in a checkpoint of ``pendular run`` (it carries its configuration).

        ``sim.run()`` then continues it to its end time, ``sim.run(t_end)`` to a later one.
        Keywords as :func:`pendular.runs.simulation_from_checkpoint`.
        """
        from pendular.runs import simulation_from_checkpoint

        return simulation_from_checkpoint(path, **kw)[0]

    def _ends(self) -> tuple[np.ndarray, np.ndarray]:
        net = self.network
        if hasattr(net, "explicit") and getattr(net, "lattice_L", 0):
            e = net.explicit()
            return e.bead_a, e.bead_b
        return net.bead_a, net.bead_b

    def _initial_volumes(self, volumes) -> np.ndarray:
        n = self.network.n_bridges
        vmax = math.exp(self.table.x_max)
        xi = np.asarray(self.network.xi, dtype=np.float64)
        # the largest volume per bridge; a number on a uniform network (no (n,) temporaries)
        cap = vmax * float(xi[0]) ** 3 if xi.size == 1 else vmax * xi ** 3
        if volumes is None:
            volumes = ExponentialVolumes()
        if isinstance(volumes, ExponentialVolumes):
            V, self.n_redrawn = volumes.draw(n, cap)
            self.volume_source = "exponential"
            self.attrs.setdefault("seed", int(volumes.seed))
            self.attrs.setdefault("mean_volume_drawn", float(volumes.mean))
            return V
        V = np.array(volumes, dtype=np.float64).ravel()
        if V.size != n:
            raise DomainError(f"volumes has {V.size} entries; the network has {n} bridges")
        bad = ~((V > 0) & (V <= cap))     # NaN fails both comparisons
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise DomainError(f"volumes[{i}] = {V[i]!r} R0^3 is outside the allowed range "
                              f"(0, {vmax * self.xi[i] ** 3:g}] R0^3 (the table's V_max xi^3)")
        return V

    def _rupture_beyond(self, V: np.ndarray) -> int:
        """Rupture (or refuse) the bridges that start beyond their rupture gap; returns how many."""
        if self._uniform:
            return 0
        n_rupt = 0
        theta = self.hysteresis.theta_a
        for _ in range(1000):
            ids = self.liquid.ids
            gap = ids[self.S[ids] > 0]
            if gap.size == 0:
                return n_rupt
            s_star = rupture_gaps(self.table, V[gap], self.xi[gap], theta, self.rupture)
            bad = gap[self.S[gap] > s_star]
            if bad.size == 0:
                return n_rupt
            if self.beyond == "error":
                k = int(bad[0])
                raise DomainError(f"{bad.size} bridges start beyond their rupture gap at theta_a (bridge {k}: "
                                  f"V = {V[k]:.4g} R0^3, S = {self.S[k]:.4g} R0); allowed: S <= S*(V); "
                                  f"use beyond='rupture' to rupture them conserving liquid")
            self.liquid.rupture(bad, V)   # receiving liquid only raises S*; repeat until none is beyond
            n_rupt += int(bad.size)
        raise DomainError("the rupture of bridges beyond their gap did not settle in 1000 rounds")

    def _live_network(self):
        """The network of the existing bridges (the original object while none has ruptured).

        While gaps move it is always a new network whose S is this simulation's own array, set to
        the largest gap of each bridge on the path (the fast law's partition; the problem then
        writes S(t) into it at every stage); once gaps have moved, a new network of the current gaps.
        """
        if self.liquid.all_alive and not self._gaps_moved:
            return self.network
        from pendular.network.core import make_network

        ids = self.liquid.ids
        a, b = (x[ids] for x in self.liquid.ends())
        C = getattr(self.network, "conductance", 1.0)
        S = self.S[ids] if self._gaps is None else np.maximum(self._gaps.S0[ids], self._gaps.S1[ids])
        net = make_network(a, b, self.network.n_beads, S=S, xi=self.xi[ids], conductance=C,
                           box=getattr(self.network, "box", (0, 0, 0)),
                           periodic=getattr(self.network, "periodic", (False, False, False)))
        if not (np.array_equal(net.bead_a, a) and np.array_equal(net.bead_b, b)):
            raise DomainError("the bridges are not sorted by their first bead; the network would reorder them")
        return net

    # ------------------------------------------------------------------ checkpoints
    def payload(self) -> dict[str, Any]:
        """Everything needed to continue this simulation bit for bit (plain arrays and scalars)."""
        if self.recorder is None or self.grid is None:
            raise ConfigError("nothing to checkpoint before the first run")
        if self._gaps_moved:
            raise ConfigError("checkpoints of a run whose gaps moved (Simulation.move_gaps) are not supported: "
                              "the gap path is not part of the payload")
        return {"format": CHECKPOINT_FORMAT, "state": self.state.to_dict(), "liquid": self.liquid.to_dict(),
                "recorder": self.recorder.to_dict(), "grid": self.grid.copy(), "t_end": float(self.grid[-1]),
                "atol": self.atol, "integrator": self.integrator, "model": self.model,
                "n_ruptured_run": int(self.n_ruptured_run), "n_ruptured_beyond": int(self.n_ruptured_beyond),
                "V0": None if self.V0 is None else self.V0.copy(), "total0": self.total0, "bridge_rhs": float(self._bridge_rhs)}

    def resume(self, payload: dict[str, Any], *, source: str = "checkpoint") -> None:
        """Continue from ``payload`` (from :meth:`payload` or a checkpoint file's data).

        The payload is checked before anything is adopted (shapes, dtypes, ranges, mode
        codes, theta in [theta_r, theta_a], P consistent with the table; see
        :func:`pendular.io.checkpoint.validate_payload`); ``source`` names it in messages.
        """
        from pendular.transport import TransportState

        if payload.get("format") != CHECKPOINT_FORMAT:
            raise ConfigError(f"checkpoint payload has format {payload.get('format')!r}; "
                              f"this version reads {CHECKPOINT_FORMAT!r}")
        for key, val in (("integrator", self.integrator), ("model", self.model)):
            if payload.get(key) != val:
                raise ConfigError(f"checkpoint has {key} = {payload.get(key)!r}, not {val!r}")
        from pendular.io.checkpoint import validate_payload

        try:
            liquid = payload["liquid"]
            alive = np.asarray(liquid["alive"])
            film = np.asarray(liquid["film"])
            if alive.dtype != bool or film.dtype != np.float64 or not np.all(np.isfinite(film)) \
                    or (film.size and film.min() < 0):
                raise ConfigError("checkpoint liquid/alive must be booleans and liquid/film finite volumes >= 0")
            self.liquid.restore(liquid)
            if self.liquid.all_alive:
                S_live, xi_live = self.S, self.xi
            else:
                ids = self.liquid.ids
                S_live, xi_live = self.S[ids], self.xi[ids]
            validate_payload(payload, n_bridges=self.liquid.n_alive, table=self.table,
                             theta_r=self.params.theta_r, theta_a=self.params.theta_a, S=S_live, xi=xi_live,
                             source=source)
            st = TransportState.from_dict(payload["state"])
            recorder = Recorder.from_dict(payload["recorder"])
            grid = np.asarray(payload["grid"], dtype=np.float64)
            V0 = None if payload["V0"] is None else np.asarray(payload["V0"], dtype=np.float64)
            counts = int(payload["n_ruptured_run"]), int(payload["n_ruptured_beyond"])
            total0 = float(payload["total0"])
        except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
            if isinstance(exc, ConfigError):
                raise
            raise ConfigError(f"{source}: not a resume payload of this engine ({type(exc).__name__}: {exc})") from None
        if (grid.ndim != 1 or grid.size < 1 or recorder.n_recorded > grid.size
                or (V0 is None) != self._uniform or (V0 is not None and V0.shape != (self.network.n_bridges,))):
            raise ConfigError(f"{source}: grid, V0 or the recorder do not match this network")
        self.state, self.recorder, self.grid, self.V0, self.total0 = st, recorder, grid, V0, total0
        self.atol = payload["atol"]
        self.n_ruptured_run, self.n_ruptured_beyond = counts
        self._bridge_rhs = float(payload.get("bridge_rhs", 0.0))
        self._net = self._live_network()

    # ------------------------------------------------------------------ gaps in time
    def move_gaps(self, S_end, t_end: float) -> None:
        """Make the gaps move linearly from the current ones to ``S_end`` [R0], reached at ``t_end`` [T0].

        S_end : (n,) gaps >= 0 of every starting bridge (entries of ruptured bridges are ignored).
        The next :meth:`run` integrates with the gaps S(t) of each stage (xi fixed): a pinned contact
        line keeps beta while theta and P follow the gap, and slides at theta_a / theta_r. A bridge
        whose gap grows ruptures, by the liquid rule, when S reaches its rupture gap S*(V, theta)
        (the ``rupture`` criterion), within ``GAP_RUPTURE_RTOL`` (1e-6) relative below it: every
        step is limited to the earliest time a growing S reaches (1 - GAP_RUPTURE_RTOL / 2) S* of
        the committed (V, theta) (or the secant root of S = S*(S) where S* moves, see
        :meth:`_gap_stop`), and a trial that fails beyond the table's S* (when theta or V changed
        within the step) halves the step until the committed S is within that tolerance. Each such
        rupture is listed in :attr:`gap_ruptures`.
        Shrinking gaps do not rupture by the motion (a draining bridge still does, as in a static
        run). After ``t_end`` the gaps stay at S_end. On MPI ranks as serially, bit for bit
        (``parallel.launch.Ranks``); a run whose gaps moved takes no checkpoints.
        """
        t0 = float(self.state.t)
        t_end = float(t_end)
        if not (math.isfinite(t_end) and t_end > t0):
            raise DomainError(f"t_end = {t_end!r} T0 is outside the allowed range ({t0:g}, inf) T0 "
                              f"(the run is at t = {t0:g})")
        n = self.network.n_bridges
        if self._uniform:   # uniform S = 0 and xi: no per-bridge gaps, no events, no V0 kept so far
            if self.recorder is not None:
                raise ConfigError("move_gaps on a network with uniform gaps must come before its first run "
                                  "(give the network per-bridge gaps, S = np.zeros(n), to move them later)")
            self._uniform = False
            self.V0 = np.array(self.state.V, dtype=np.float64)   # no step taken yet: the start volumes
        if not self._gaps_moved:   # from now on self.S is this simulation's own array, never the network's
            self.S = np.array(np.broadcast_to(self.S, (n,)), dtype=np.float64)
            self._gaps_moved = True
        path = LinearGaps(self.S, S_end, t0, t_end)     # from the current gaps; checks S_end
        self._gaps, self._grow = path, path.S1 > path.S0
        self._gap_memo = None
        self._willett = self.rupture == "willett"
        self._net = self._live_network()

    def _make_problem(self):
        """The transport problem of the current segment (its gap path on the live bridges)."""
        from pendular.transport import TransportProblem

        gaps = None if self._gaps is None else self._gaps.subset(self.liquid.ids)
        pb = TransportProblem(self._net, self.table, self.params, model=self.model, backend=self.backend,
                              atol=self.atol, gaps=gaps)
        pb.event = self._at_rupture_gap
        return pb

    def _sync_gaps(self, pb, st) -> None:
        """self.S of the live bridges = their gaps at the committed time (while gaps move)."""
        pb.at_time(st.t)
        if self.ranks is not None:   # MPI: pb holds this rank's bridges; every rank keeps the global S
            self.ranks.sync_gaps(self, st.t)
        elif self.liquid.all_alive:
            self.S[:] = pb.net.S
        else:
            self.S[self.liquid.ids] = pb.net.S

    def _gap_stop(self, st, t_out: float):
        """(state after rupturing the growing bridges at their rupture gap, or None; time to step to).

        The time is the earliest at which a growing gap reaches (1 - GAP_RUPTURE_RTOL / 2) of its aim
        (S(t) is linear), or t_out if later. The aim is S* of the committed (V, theta); where S* also
        moved since the last step, the root of S = S*(S) by the secant through the last two steps
        (a pinned bridge pulled apart re-pins and its theta, hence S*, rises as it nears rupture: aiming
        at the present S* alone would creep up to it in hundreds of steps). An aim too far fails its
        trial beyond S*, and the step is halved.
        """
        g = self._gaps
        if st.t >= g.t1:
            return None, t_out
        ids = self.liquid.ids
        rk = self.ranks
        if rk is None:   # the growing live bridges k, at kl in st
            k = kl = np.flatnonzero(self._grow[ids])
            if k.size == 0:
                return None, t_out
        else:            # MPI: the ones this rank owns (one decision for all ranks below)
            k, kl = rk.owned_growing(self)
        i = ids[k]
        # below the table's V_min no bridge with S > 0 is tabulated (its S* < 5e-4 xi): it ruptures
        # as its gap opens
        s_star = np.zeros(k.size)
        big = st.V[kl] >= math.exp(self.table.x0) * self.xi[i] ** 3
        s_star[big] = rupture_gaps(self.table, st.V[kl][big], self.xi[i][big], st.theta[kl][big], self.rupture)
        S_now = self.S[i]
        due = S_now >= (1.0 - GAP_RUPTURE_RTOL) * s_star
        if rk is None and due.any():
            self._gap_memo = None
            return self._rupture_local(st, k[due]), t_out
        if self._gap_memo is None:
            self._gap_memo = (np.full(self.S.size, np.nan), np.full(self.S.size, np.nan))
        S_prev, star_prev = self._gap_memo
        with np.errstate(divide="ignore", invalid="ignore"):
            dS = S_now - S_prev[i]
            m = (s_star - star_prev[i]) / dS
            secant = (dS > 0) & (m < 1.0)       # NaN (no previous step) compares False
            aim = np.where(secant, (s_star - m * S_now) / (1.0 - m), s_star)
        S_prev[i], star_prev[i] = S_now, s_star
        t_hit = float(np.min(g.time_at(aim * (1.0 - 0.5 * GAP_RUPTURE_RTOL), i), initial=np.inf))
        if rk is not None:   # MPI: one reduction; the bridges due on any rank ruptured alike on all, or the
            good, t_hit = rk.gap_stop(self, st, k[due], t_hit)   # earliest t_hit of all ranks (exact)
            if good is not None:
                self._gap_memo = None
                return good, t_out
        # never a step of round-off length: one that overshoots fails its trial and is halved
        return None, min(t_out, max(t_hit, st.t + 1e-9 * (g.t1 - g.t0)))

    def _settle_gaps(self) -> None:
        """After the gap path's end: the gaps are S_end, and the run goes on with static gaps."""
        g = self._gaps
        if g is not None and self.state.t >= g.t1:
            self.S[:] = g.S1
            self._gaps = self._grow = None
            self._net = self._live_network()

    # ------------------------------------------------------------------ the run
    def run(self, t_end: float | None = None, *, output: OutputGrid | Sequence[float] | None = None,
            pdf_times: Sequence[float] | None = None, observers: Sequence[Observer] = (),
            checkpoint: str | Path | None = None, checkpoint_every: float | None = 300.0,
            checkpoint_cb: Callable[[dict], None] | None = None, checkpoint_meta: dict | None = None,
            progress: bool = True, threads: int | None = None, save_state: bool = False):
        """Integrate to ``t_end`` [T0], recording on the output grid; returns :class:`Results`.

        output : an :class:`OutputGrid` (default ``OutputGrid()``), or explicit output times
            [T0] (the current time is recorded first, t_end last). Ignored when continuing a
            run (its grid is kept; a later ``t_end`` extends it at the same log spacing).
        pdf_times : with explicit times only: times of the volume PDFs (default: the start
            and 5 log-spaced grid times; an OutputGrid takes the start and 4).
        observers : callables ``f(t, state)`` called at every output time (state: the
            :class:`pendular.transport.TransportState` of the existing bridges).
        checkpoint : a file written every ``checkpoint_every`` wall seconds (at step
            boundaries), on failure (the last good state) and at the end;
            ``checkpoint_cb(payload)`` is called instead of/in addition to it.
        threads : numba threads (default: all, but 1 below 50 000 bridges).
        save_state : store the final per-bridge state in the results.
        A run whose bridges have all ruptured goes on to ``t_end`` with none (the liquid held as
        films; nothing flows): its output times are recorded with n_alive = 0 and the empty-set
        observables of :func:`pendular.analysis.observables.summary` (moments 0, never NaN).
        Raises :class:`RunFailed`-free IntegrationError on NaN/inf or a bridge leaving the
        table other than by rupture (``.state``: the last good state).
        """
        from pendular.io.checkpoint import save_checkpoint
        from pendular.transport import IntegrationError, get_integrator

        st = self.state
        if self.grid is None:
            if t_end is None:
                raise ConfigError("run() needs t_end [T0]")
            self.grid, pdf = self._first_grid(float(t_end), output, pdf_times)
            go = OutputGrid() if not isinstance(output, OutputGrid) else output
            ids0 = None if self.liquid.all_alive else self.liquid.ids
            start = st.V if self.V0 is None else self.V0   # no step taken yet: st.V are the start volumes
            V0 = start if ids0 is None else start[ids0]
            h = self.hysteresis
            self.recorder = Recorder(V0, ids0, self.total0, pdf, go.n_volume_bins, go.n_initial_bins,
                                     (h.theta_a - go.theta_class, h.theta_r + go.theta_class))
        elif t_end is not None and t_end > self.grid[-1]:
            self.grid = OutputGrid.extend(self.grid, float(t_end))
            self.recorder.pdf_times = np.append(self.recorder.pdf_times, float(t_end))   # a PDF at the new end
        elif t_end is not None and not t_end >= st.t:
            raise DomainError(f"t_end = {t_end!r} T0 is outside the allowed range [{st.t:g}, inf) T0 "
                              f"(the run is at t = {st.t:g})")
        grid, rec = self.grid, self.recorder
        if self._gaps is not None and (checkpoint is not None or checkpoint_cb is not None):
            raise ConfigError("checkpoints of a run whose gaps move (Simulation.move_gaps) are not supported: "
                              "the gap path is not part of the payload")
        self._settle_gaps()
        if self.atol is None:
            self.atol = 1e-3 * self.params.rtol * float(np.mean(st.V)) if st.V.size else 0.0
        self.recorder.set_resolution(self.atol, self.params.rtol)
        ck_meta = dict(checkpoint_meta or {})

        def save(payload: dict) -> None:
            if self.ranks is not None and not self.ranks.root:   # MPI: rank 0 writes the gathered state
                return
            if checkpoint is not None:
                try:
                    save_checkpoint(checkpoint, payload, ck_meta)
                except (OSError, DomainError) as exc:   # the run goes on; the last good file is kept
                    import warnings

                    warnings.warn(f"checkpoint not written ({exc}); the run continues", CheckpointWarning,
                                  stacklevel=2)
            if checkpoint_cb is not None:
                checkpoint_cb(payload)

        Scheme = get_integrator(self.integrator)
        rk = self.ranks
        pb = scheme = None
        if self.liquid.n_alive == 0:
            pass     # no bridge left (a state, not a failure): nothing to integrate, time passes (below)
        elif rk is None:
            pb = self._make_problem()
        else:   # MPI: st is this rank's local state; self.state the global one, gathered at output times
            pb, st = rk.start(self, st)   # events, ruptures and gap stops decided alike on all ranks (parallel.launch)
        if pb is not None:
            scheme = Scheme(pb)
            pb.adopt(st)
            if self._gaps is not None:
                self._sync_gaps(pb, st)
        if rec.n_recorded == 0:
            self._record(st, observers) if rk is None or pb is None else rk.record(self, st, observers)
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=int(grid.size), initial=rec.n_recorded, desc="pendular", unit="out", leave=False)
        import numba

        threads_before = numba.get_num_threads()
        if threads is None:
            threads = 1 if self.network.n_bridges < 50_000 else threads_before
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
        n_rhs0, rhs_seg0, brhs0 = st.n_rhs, st.n_rhs, self._bridge_rhs
        w0 = time.perf_counter()
        last_ck = w0
        eta_ref: tuple[float, float] | None = None   # (first positive output time of this run, its wall clock)
        eta_n = 0
        first: tuple[float, float] | None = None   # (wall, bridge-flux evaluations) of the first step
        try:
            while rec.n_recorded < grid.size:
                t_out = float(grid[rec.n_recorded])
                while st.t < t_out:
                    if pb is None:   # no bridge left: the films hold the liquid; nothing flows until t_end
                        st.t = t_out
                        break
                    try:
                        good, t_stop = (None, t_out) if self._gaps is None else self._gap_stop(st, t_out)
                        if good is None:
                            scheme.step(st, t_stop)
                            if first is None:   # compiles (or loads from the numba cache) the kernels
                                first = (time.perf_counter() - w0, self._net.n_bridges * (st.n_rhs - n_rhs0))
                                if bar is not None:   # the bar's rate leaves the compilation out, as the stats do
                                    bar.unpause()
                            if self._gaps is not None:
                                self._sync_gaps(pb, st)
                            good = (None if not self._willett else self._willett_events(st) if rk is None
                                    else rk.willett_events(self, st))
                    except IntegrationError as exc:
                        if self._gaps is not None:
                            self._sync_gaps(pb, st)
                        good = self._rupture_at_failure(exc, st) if rk is None else rk.rupture_at_failure(self, exc, st)
                        if good is None:
                            raise
                    if good is not None and self.liquid.n_alive == 0:
                        # every bridge has ruptured: a state of the run (the liquid is in the films), which
                        # goes on to t_end with nothing to integrate; the state is the global, empty one
                        self._gap_memo = None
                        self._bridge_rhs += self._net.n_bridges * (st.n_rhs - rhs_seg0)
                        self._net = self._live_network()
                        self.state = st = good
                        rhs_seg0 = st.n_rhs
                        pb = scheme = None
                        continue
                    if good is not None:   # bridges ruptured: go on, on the network of the others
                        self._gap_memo = None
                        self._bridge_rhs += self._net.n_bridges * (st.n_rhs - rhs_seg0)
                        self._net = self._live_network()
                        self.state = st = good
                        rhs_seg0 = st.n_rhs
                        if rk is not None:   # MPI: a new decomposition of the survivors; st local again
                            pb, st = rk.after_rupture(self, good)
                        else:
                            pb = self._make_problem()
                        scheme = Scheme(pb)
                        pb.adopt(st)
                        if self._gaps is not None:
                            self._sync_gaps(pb, st)
                        continue
                    if checkpoint_every is not None and (checkpoint is not None or checkpoint_cb is not None):
                        now = time.perf_counter()
                        due = now - last_ck >= checkpoint_every
                        if rk is not None:    # one decision for all ranks (rank 0's clock); gather, rank 0 writes
                            due = rk.comm.bcast(due, root=0)
                            if due:
                                rk.gather(st, self.state)
                        if due:
                            save(self.payload())
                            last_ck = now
                self._record(st, observers) if rk is None or pb is None else rk.record(self, st, observers)
                if bar is not None:
                    now = time.perf_counter()
                    wall = now - w0
                    rate = self._net.n_bridges * (st.n_rhs - n_rhs0) / max(wall, 1e-9)
                    if eta_ref is None and st.t > 0:
                        eta_ref, eta_n = (float(st.t), now), 0
                    eta_n += 1
                    eta = eta_text(now - eta_ref[1], float(st.t), eta_ref[0], float(grid[-1])) if eta_n > 3 else ""
                    bar.set_postfix_str(f"t={st.t:.3g} h={st.h:.2g} {rate:.3g} br-rhs/s" + (f" {eta}" if eta else ""))
                    bar.update(1)
        except IntegrationError as exc:
            if rk is not None and pb is not None:   # every rank raises the same error (global decisions): gather is safe
                exc.index = rk.global_index(exc.index)
                st = rk.finish(self, st)
            exc.state = st
            if checkpoint is not None or checkpoint_cb is not None:
                save(self.payload())
            raise
        finally:
            numba.set_num_threads(threads_before)
            if bar is not None:
                bar.close()
        if rk is not None:   # MPI: the final state (unless every bridge ruptured) and rank 0's recorder on every rank
            rk.finish(self, st, gather=pb is not None)
        wall = time.perf_counter() - w0
        self._bridge_rhs += self._net.n_bridges * (st.n_rhs - rhs_seg0)
        self._settle_gaps()
        stats = self._stats(wall, st.n_rhs - n_rhs0, self._bridge_rhs - brhs0, first)
        if checkpoint is not None or checkpoint_cb is not None:
            save(self.payload())
        from pendular.simulation.results import Results

        return Results.build(self, stats, save_state=save_state)

    def _first_grid(self, t_end: float, output, pdf_times) -> tuple[np.ndarray, np.ndarray]:
        t0 = float(self.state.t)
        if output is None or isinstance(output, OutputGrid):
            go = output or OutputGrid()
            grid = go.times(t_end, t0)
            return grid, go.pdf_grid(grid)
        g = np.asarray(output, dtype=np.float64)
        if g.ndim != 1 or g.size == 0 or np.any(np.diff(g) <= 0) or not np.all(np.isfinite(g)):
            raise DomainError("output times must be a non-empty, strictly increasing, finite 1-d array")
        if g[-1] > t_end * (1 + 1e-12) or g[0] < 0:
            raise DomainError(f"output times must lie in [0, t_end = {t_end:g}] T0")
        if not t_end > t0:
            raise DomainError(f"t_end = {t_end!r} T0 is outside the allowed range ({t0:g}, inf) T0")
        grid = np.concatenate([[t0], g[g > t0]])
        if grid[-1] < t_end * (1 - 1e-12):
            grid = np.append(grid, t_end)
        grid[-1] = max(grid[-1], t_end) if grid.size > 1 else t_end
        if pdf_times is None:
            sel = np.unique(np.round(np.geomspace(1, grid.size - 1, min(5, grid.size - 1))).astype(int))
            pdf = np.concatenate([[t0], grid[sel]])
        else:
            pdf = np.asarray(sorted(pdf_times), dtype=np.float64)
        return grid, pdf

    def _record(self, st, observers: Sequence[Observer]) -> None:
        self.recorder.record(st, None if self.liquid.all_alive else self.liquid.ids, self.liquid.film_total())
        for f in observers:
            f(st.t, st)

    def _at_rupture_gap(self, st, k: int) -> bool:
        """Whether live bridge ``k`` is at its rupture gap in the committed state ``st``."""
        if self._uniform:
            return False
        i = int(self.liquid.ids[k])
        if not self.S[i] > 0:
            return False
        s_star = rupture_gaps(self.table, st.V[k:k + 1], self.xi[i:i + 1], st.theta[k:k + 1], "exact")[0]
        if self._grow is not None and self._grow[i]:   # a growing gap: halve the step until S is at S*
            return bool(self.S[i] >= (1.0 - GAP_RUPTURE_RTOL) * s_star)
        return bool(self.S[i] >= AT_RUPTURE * s_star)

    def _rupture_at_failure(self, exc, st):
        """The state after rupturing the bridge(s) that stopped the integrator, or None if none did."""
        if self._uniform:
            return None
        ids = self.liquid.ids
        gapped = self.S[ids] > 0
        if not gapped.any():
            return None
        ratio = np.zeros(ids.size)
        ratio[gapped] = self.S[ids][gapped] / rupture_gaps(self.table, st.V[gapped], self.xi[ids][gapped],
                                                           st.theta[gapped], "exact")
        q = int(exc.index) if exc.index is not None and exc.index >= 0 else int(np.argmax(ratio))
        if not ratio[q] >= AT_RUPTURE:
            return None
        fold = np.full(ids.size, FOLD_RATIO)
        if self._grow is not None:    # growing gaps rupture at their gap, not 1e-3 before it
            fold[self._grow[ids]] = 1.0 - GAP_RUPTURE_RTOL
        local = [q] + [int(k) for k in np.flatnonzero(ratio >= fold) if k != q]
        return self._rupture_local(st, np.asarray(local))

    def _willett_events(self, st):
        """With rupture = "willett": rupture the gap bridges now beyond Willett's S*; None if none is."""
        ids = self.liquid.ids
        gapped = np.flatnonzero(self.S[ids] > 0)
        if gapped.size == 0:
            return None
        i = ids[gapped]
        beyond = gapped[self.S[i] > rupture_gaps(self.table, st.V[gapped], self.xi[i], st.theta[gapped], "willett")]
        return self._rupture_local(st, beyond) if beyond.size else None

    def _rupture_local(self, st, local: np.ndarray):
        """Rupture the live bridges ``local`` (indices into ``st``, in this order); the new state."""
        from pendular.hysteresis import trial_state
        from pendular.transport import TransportState

        ids = self.liquid.ids
        V = np.zeros(self.liquid.n_bridges)
        V[ids] = st.V
        if self._gaps is not None:
            self.gap_ruptures.extend((float(st.t), int(ids[q]), float(self.S[ids[q]]), float(V[ids[q]]))
                                     for q in local)
        got = self.liquid.rupture(ids[local], V)
        self.n_ruptured_run += int(local.size)
        keep = self.liquid.alive[ids]
        new_ids = ids[keep]
        pos = np.searchsorted(ids, new_ids)
        beta, theta, mode, P = st.beta[pos], st.theta[pos], st.mode[pos], st.P[pos]
        Vn = V[new_ids]
        p = self.params
        where = np.searchsorted(new_ids, got)
        for r, k in zip(got, where):   # receivers' contact lines answer the jump in V (return mapping)
            m, b, th, pr, status = trial_state(self.table, Vn[k], self.S[r], self.xi[r], beta[k], theta[k],
                                               p.theta_r, p.theta_a)
            if status != 0:
                raise RunFailed(f"bridge {int(r)} receiving liquid from a rupture left the bridge table "
                                f"(V = {Vn[k]:.4g} R0^3, status {status})")
            mode[k], beta[k], theta[k], P[k] = m, b, th, pr
        return TransportState(Vn, beta.copy(), theta.copy(), mode.copy(), P.copy(), t=st.t, h=0.0,
                              n_steps=st.n_steps, n_rejected=st.n_rejected, n_rhs=st.n_rhs,
                              n_trials=st.n_trials)

    def _stats(self, wall: float, n_rhs_run: int, bridge_rhs_run: float,
               first: tuple[float, float] | None = None) -> dict[str, Any]:
        """Run statistics. Throughput leaves out the first step, which compiles the kernels (or
        loads them from the numba cache): ``bridge_steps_per_s`` is over the later steps and
        ``compile_s`` = the first step's wall time less its share at that rate (0 when the run
        has fewer than two steps: then the throughput is over all of them)."""
        st = self.state
        rate = bridge_rhs_run / wall if wall > 0 else 0.0
        compile_s = 0.0
        if first is not None and wall - first[0] > 0 and bridge_rhs_run - first[1] > 0:
            rate = (bridge_rhs_run - first[1]) / (wall - first[0])
            compile_s = max(0.0, first[0] - first[1] / rate)
        return {"compile_s": compile_s, "n_bridges": int(self.network.n_bridges), "n_bridges_final": int(st.n_bridges),
                "t_end": float(st.t), "integrator": self.integrator, "model": self.model,
                "backend": self.backend_name, "rhs_evaluations": int(st.n_rhs),
                "rhs_evaluations_run": int(n_rhs_run), "trial_evaluations": int(st.n_trials),
                "n_steps": int(st.n_steps), "n_rejected": int(st.n_rejected), "wall_s": wall,
                "bridge_steps_per_s": rate,
                "volume_drift": float(self.recorder.rows[-1]["volume_drift"]),
                "n_ruptured_beyond": int(self.n_ruptured_beyond), "n_ruptured_run": int(self.n_ruptured_run),
                "film_volume": self.liquid.film_total(), "n_volumes_redrawn": int(self.n_redrawn)}
