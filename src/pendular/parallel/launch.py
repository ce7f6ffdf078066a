"""Whether this process runs under an MPI launcher, and the engine's hook for running on ranks.

:func:`world` returns ``MPI.COMM_WORLD`` when the process was started by ``mpiexec`` /
``srun`` with more than one rank, else None. It looks at the launchers' environment
variables first and imports mpi4py only when one of them says so (a plain ``pendular run``
never imports mpi4py, and never initialises MPI).

:class:`Ranks` is what ``runs.run_config`` hands to a :class:`pendular.Simulation`
(``sim.ranks``) under MPI: every rank has built the same global simulation (network,
volumes, recorder); the engine then integrates the rank's local bridges (owned + ghosts,
``decompose``) through :class:`~pendular.parallel.backend.MPIBackend`.

Output times (:meth:`Ranks.record`): the owned slices are gathered on rank 0 only
(``Gatherv``), and only rank 0 records them (the serial ``Simulation._record`` on the
global state, so the observables are the serial ones bit for bit); the other ranks only
count the output time. Recording is serial work (about 10 % of a serial set-up B run at
60 output times), so rank 0 owns fewer bridges (``root_share``, :func:`default_root_share`).
At the end of a run (:meth:`Ranks.finish`) the final state is gathered on every rank and
rank 0's recorder is broadcast once, so ``sim.state``, ``sim.recorder`` and the Results
are the same on every rank (a later ``run`` continues from them; rank 0 writes files).

Profiling: with ``PENDULAR_MPI_PROFILE=path`` every rank times its backend operations, halo
exchanges, reductions, gathers and recording, and rank 0 writes all ranks' figures to
``path`` (JSON) at the end of the run (``docs/mpi.md``).
"""

from __future__ import annotations

import json
import os
import time

import numpy as np

from pendular.errors import ConfigError, check_range

__all__ = ["LAUNCHER_SIZE_VARS", "launcher_size", "launcher_rank", "world", "Ranks", "default_root_share",
           "RECORD_WEIGHT", "PROFILE_ENV", "ROOT_SHARE_ENV"]

#: Rank 0's recording time per output time relative to the serial stepping time of one
#: output interval (set-up B, L = 60, t_end = 0.01, 60 output times, one thread: 5.7 s of
#: recording in a 54.6 s serial loop, session 7; docs/mpi.md). The root's share of the
#: bridges is chosen so that stepping plus recording on rank 0 takes the others' stepping time.
RECORD_WEIGHT = 0.1
#: environment variable: a file for the per-rank profile (JSON, written by rank 0)
PROFILE_ENV = "PENDULAR_MPI_PROFILE"
#: environment variable: rank 0's fraction of the bridges, in (0, 1) (overrides the default)
ROOT_SHARE_ENV = "PENDULAR_MPI_ROOT_SHARE"


def default_root_share(nranks: int, record_weight: float = RECORD_WEIGHT) -> float:
    """Rank 0's fraction of the bridges when it alone records: (1 - (P - 1) w) / P, at least 1 / (2P).

    With P ranks, c the stepping time per bridge and output interval and R = w c N rank 0's
    recording per output time, rank 0 (n_0 bridges) and the others (n bridges each) finish
    an interval together when c n_0 + R = c n, n_0 + (P - 1) n = N. ``PENDULAR_MPI_ROOT_SHARE``
    overrides it (any value in (0, 1): the results do not depend on it, only the balance).
    """
    env = os.environ.get(ROOT_SHARE_ENV, "").strip()
    if env:
        try:
            v = float(env)
        except ValueError:
            raise ConfigError(f"{ROOT_SHARE_ENV} = {env!r} is not a number in (0, 1)") from None
        return check_range(ROOT_SHARE_ENV, v, 0.0, 1.0, lo_open=True, hi_open=True)
    P = int(nranks)
    if P <= 1:
        return 1.0
    return max((1.0 - (P - 1) * float(record_weight)) / P, 0.5 / P)

#: Environment variables a launcher sets with the world size (MPICH / Intel MPI hydra,
#: OpenMPI, PMIx launchers such as srun --mpi=pmix, MPICH's MPI_LOCALNRANKS as a last resort).
LAUNCHER_SIZE_VARS = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "MPI_LOCALNRANKS")
_RANK_VARS = ("PMI_RANK", "OMPI_COMM_WORLD_RANK", "PMIX_RANK")


def launcher_size() -> int:
    """The rank count an MPI launcher announced in the environment (0: not under a launcher)."""
    for k in LAUNCHER_SIZE_VARS:
        v = os.environ.get(k, "")
        if v.strip().isdigit():
            return int(v)
    return 1 if any(os.environ.get(k) for k in _RANK_VARS) else 0


def launcher_rank() -> int:
    """This process's rank as the launcher announced it (0 when not under a launcher)."""
    for k in _RANK_VARS:
        v = os.environ.get(k, "")
        if v.strip().isdigit():
            return int(v)
    return 0


def world():
    """``MPI.COMM_WORLD`` when launched by MPI with more than one rank, else None.

    Under a launcher with several ranks but without mpi4py: ConfigError (one line), rather than
    N identical serial runs writing the same file.
    """
    n = launcher_size()
    if n <= 1 and not any(os.environ.get(k) for k in _RANK_VARS):
        return None
    try:
        from mpi4py import MPI
    except ImportError:
        if n > 1:
            raise ConfigError(f"launched by MPI with {n} ranks but mpi4py is not installed for this "
                              f"Python: pip install 'pendular[mpi]' (or run without mpiexec)") from None
        return None
    comm = MPI.COMM_WORLD
    return comm if comm.Get_size() > 1 else None


class Ranks:
    """The engine's view of an MPI run (see the module docstring).

    comm : the communicator; net : the global network of the live bridges; model : "network"
    or "meanfield" (no ghosts, no halo); MPI: the mpi4py module (default) or a stand-in.
    """

    def __init__(self, comm, net, model: str, *, MPI=None, root_share: float | None = None):
        if MPI is None:     # tests pass a stand-in module for a one-rank communicator
            from mpi4py import MPI
        self.MPI = MPI
        self.comm = comm
        self.rank, self.size = comm.Get_rank(), comm.Get_size()
        self.model = model
        self.backend = None
        self.n_ruptured_across = 0
        # the same on every rank (rank 0's value: an environment may differ between hosts)
        share = default_root_share(self.size) if root_share is None else float(root_share)
        self.root_share = float(comm.bcast(share, root=0))
        self.profile_path = os.environ.get(PROFILE_ENV, "").strip() or None
        #: wall-clock seconds and counts of this rank's part of the run (the backend's too, summed
        #: over the backends of a run with ruptures): what ``PENDULAR_MPI_PROFILE`` writes
        self.prof = {"gather_s": 0.0, "record_s": 0.0, "n_record": 0, "n_recorded_here": 0, "finish_s": 0.0}
        self._backend_stats: dict = {}
        self.decompose(net)

    def decompose(self, net) -> None:
        """(Re)build this rank's plan and local network for the global network ``net``
        (at the start, and on the surviving bridges after every rupture).

        A network of fewer serial chunks than ranks (fewer bridges than ranks: a trajectory's
        late frames, the last survivors of many ruptures) cannot be cut into whole chunks per
        rank: then every rank integrates all of it alone (``replicated``: its data collectives
        on ``MPI.COMM_SELF``), the serial arithmetic on every rank, so the same results.
        """
        from pendular.parallel.decompose import LocalNetwork, chunk_bounds, make_plan

        self.n_global = int(net.n_bridges)
        self.decomposed = net     # the network of this plan (``start`` decomposes again when the engine's changed)
        self.replicated = self.size > 1 and chunk_bounds(self.n_global).shape[0] - 1 < self.size
        #: the communicator of the decomposition (the state's gathers, the backend, the events)
        self.dcomm = self.MPI.COMM_SELF if self.replicated else self.comm
        self.plan = make_plan(net, self.dcomm.Get_size(), self.dcomm.Get_rank(), ghosts=(self.model == "network"),
                              root_share=self.root_share, lattice_rows=True)
        self.net = LocalNetwork(self.plan, net)
        self.counts = [int(c) for c in self.dcomm.allgather(self.plan.n_own)]
        self.displs = [int(d) for d in np.concatenate([[0], np.cumsum(self.counts)[:-1]])]

    @property
    def root(self) -> bool:
        return self.rank == 0

    def problem(self, table, params, model: str, atol, gaps=None):
        """The rank's TransportProblem: the local network with a fresh MPIBackend.

        gaps : None (static gaps) or the gap path of the live network's bridges (the serial
        problem's ``LinearGaps``); the problem gets its slice for this rank's local bridges.
        """
        from pendular.backends.numba_backend import NumbaBackend
        from pendular.parallel.backend import MPIBackend
        from pendular.transport import TransportProblem

        self._bank_backend_stats()
        self.backend = MPIBackend(NumbaBackend(), self.dcomm, self.plan, MPI=self.MPI,
                                  profile=self.profile_path is not None)
        local_gaps = None if gaps is None else gaps.subset(self.plan.bridges)
        return TransportProblem(self.net, table, params, model=model, backend=self.backend, atol=atol,
                                gaps=local_gaps)

    def start(self, sim, st):
        """(problem, local state) at the start of ``sim.run`` on ranks, from the global state ``st``.

        Decomposes ``sim._net`` again when it is not the network of the current plan (``move_gaps``
        gives the simulation a new network); the problem carries this rank's slice of the gap path
        (moving gaps) and the engine's event hook.
        """
        if self.decomposed is not sim._net:
            self.decompose(sim._net)
        return self._segment(sim), self.scatter(st)

    def _segment(self, sim):
        """The rank's problem for the engine's current live network (after :meth:`decompose`)."""
        #: the serial problem's gap path (all live bridges, in live order), or None: what
        #: :meth:`sync_gaps` evaluates to keep the global ``sim.S`` current on every rank
        self.live_gaps = None if sim._gaps is None else sim._gaps.subset(sim.liquid.ids)
        pb = self.problem(sim.table, sim.params, self.model, sim.atol, gaps=self.live_gaps)
        pb.event = self.event_hook(sim)   # events and ruptures decided alike on all ranks
        return pb

    # --- moving gaps on ranks (Simulation.move_gaps) ----------------------------------------------
    #
    # Each rank's problem evaluates the gaps of its local bridges (owned and ghosts) at every
    # stage time (its slice of the gap path: the same multiply-add per bridge as the serial
    # problem's, so the same gaps bit for bit). The engine's global ``sim.S`` of the live
    # bridges is kept at the committed time on every rank (``sync_gaps``: elementwise, O(n)),
    # so the serial event and rupture code reads the serial gaps. The gap stop (the earliest
    # time a growing gap reaches its aim) is found by each rank over the growing bridges it
    # owns, then one MIN reduction (exact in any order: every rank takes the serial step);
    # the bridges due to rupture (counted in the same reduction) are collected in global order
    # and ruptured on the gathered state by the serial ``Simulation._rupture_local`` on every rank.

    def sync_gaps(self, sim, t: float) -> None:
        """The gaps of the live bridges at time ``t`` into ``sim.S`` (every rank, no communication)."""
        g = self.live_gaps
        buf = np.empty(g.n)
        g.at(float(t), buf)
        if sim.liquid.all_alive:
            sim.S[:] = buf
        else:
            sim.S[sim.liquid.ids] = buf

    def owned_growing(self, sim) -> tuple[np.ndarray, np.ndarray]:
        """(live indices, positions in the local state) of the growing bridges this rank owns."""
        p = self.plan
        k = p.own_lo + np.flatnonzero(sim._grow[sim.liquid.ids[p.own_lo:p.own_hi]])
        return k, k - p.own_lo + p.own.start

    def gap_stop(self, sim, st, due: np.ndarray, t_hit: float):
        """(new global state or None, earliest t_hit over the ranks): the gap stop's one global decision.

        due : the growing bridges this rank owns that are due to rupture (live indices, increasing);
        t_hit : this rank's earliest time a growing gap reaches its aim. One Allreduce (MIN of
        [t_hit, -len(due)]: exact) tells every rank both. When some rank has bridges due, every rank
        ruptures all of them (in increasing live index, the serial order: ranks own increasing
        ranges) with the serial ``sim._rupture_local`` on the gathered state; else the serial step
        end is the least t_hit (the engine's ``_gap_stop``).
        """
        due = np.asarray(due, np.int64)
        mine = np.array([float(t_hit), -float(due.size)])
        red = np.empty(2)
        self.dcomm.Allreduce(mine, red, op=self.MPI.MIN)
        if red[1] == 0.0:
            return None, float(red[0])
        rup = np.concatenate(self.dcomm.allgather(due)).astype(np.int64)
        self.gather(st, sim.state)
        ids = sim.liquid.ids
        good = sim._rupture_local(sim.state, rup)
        self._note_rupture(sim, ids)
        return good, float(red[0])

    def scatter(self, st):
        """The rank's local state (its local bridges, copies) of the global state ``st``."""
        from pendular.transport import TransportState

        idx = self.plan.bridges
        arrs = [np.ascontiguousarray(getattr(st, k)[idx]) for k in ("V", "beta", "theta", "mode", "P")]
        return TransportState(*arrs, st.t, st.h, st.n_steps, st.n_rejected, st.n_rhs, st.n_trials,
                              st.rho, st.rho_age, st.rho_interval, st.err_old, st.h_old, dict(st.extra))

    def gather(self, local, into):
        """Gather the owned slices of ``local`` into the global state ``into`` on every rank
        (Allgatherv in global order) and copy the scalars; returns ``into``."""
        return _gather(self, local, into)

    def gather_root(self, local, into):
        """Gather the owned slices of ``local`` into ``into`` on rank 0 only (Gatherv in global
        order); every rank copies the scalars. Elsewhere the arrays of ``into`` are left as
        they were (stale). Returns ``into``."""
        return _gather(self, local, into, root_only=True)

    # --- output times: rank 0 records, the others count -------------------------------------------
    def record(self, sim, local, observers=()) -> None:
        """Record the output time of the local state ``local`` (the engine's ``_record`` on ranks).

        Rank 0 gathers the owned slices into ``sim.state`` (Gatherv) and records it with the
        serial ``sim._record``; the other ranks append the output time to their recorder's
        ``t`` only (``Recorder.n_recorded``, what the engine's loop counts; the rows come from
        rank 0 in :meth:`finish`). With ``observers`` the state is gathered on every rank and
        every rank calls them (an observer may be collective).
        """
        t0 = time.perf_counter()
        if observers:
            self.gather(local, sim.state)
        else:
            self.gather_root(local, sim.state)
        t1 = time.perf_counter()
        if self.root:
            sim._record(sim.state, observers)
            self.prof["n_recorded_here"] += 1
        else:
            sim.recorder.t.append(float(local.t))
            for f in observers:
                f(sim.state.t, sim.state)
        self.prof["gather_s"] += t1 - t0
        self.prof["record_s"] += time.perf_counter() - t1
        self.prof["n_record"] += 1

    def finish(self, sim, local, gather: bool = True):
        """End of a run on ranks (also after an IntegrationError, which every rank raises alike):
        the final state gathered into ``sim.state`` on every rank, and rank 0's recorder
        broadcast to the others (one Allgatherv and one broadcast per run). Returns ``sim.state``.

        Then every rank holds the serial run's state and recorder, so its Results, its
        checkpoint payload and a later ``run`` are the serial ones (only rank 0 writes files).
        With ``PENDULAR_MPI_PROFILE`` set, rank 0 writes every rank's profile there.
        gather=False: ``local`` is already the global state (every bridge ruptured during the run:
        the engine then records the films' output times on every rank); only the recorder is sent.
        """
        t0 = time.perf_counter()
        if gather:
            self.gather(local, sim.state)
        rec = self.comm.bcast(sim.recorder if self.root else None, root=0)
        if not self.root:
            sim.recorder = rec
        self.prof["finish_s"] += time.perf_counter() - t0
        if self.profile_path is not None:
            self.write_profile(local)
        return sim.state

    def _bank_backend_stats(self) -> None:
        """Add the current backend's counters to the run's (before a new backend replaces it)."""
        if self.backend is None:
            return
        for k, v in self.backend.stats.items():
            self._backend_stats[k] = self._backend_stats.get(k, 0) + v
        self.backend.stats = {k: type(v)() for k, v in self.backend.stats.items()}

    def profile(self, local=None) -> dict:
        """This rank's profile so far: the backend's counters (summed over the run's backends),
        the gathers and recording, the owned and ghost bridge counts."""
        self._bank_backend_stats()
        out = {"rank": self.rank, "n_own": int(self.plan.n_own), "n_ghost": int(self.plan.n_ghost),
               "halo_doubles": self.plan.halo_doubles(), "root_share": self.root_share}
        out.update(self._backend_stats)
        out.update(self.prof)
        if local is not None:
            out.update({"n_steps": int(local.n_steps), "n_rhs": int(local.n_rhs)})
        return out

    def write_profile(self, local=None) -> None:
        """Gather every rank's :meth:`profile` on rank 0 and write it (JSON list) to the profile path."""
        allp = self.comm.gather(self.profile(local), root=0)
        if self.root:
            from pendular.io.atomic import atomic_write

            text = json.dumps(allp, indent=1, default=float)
            atomic_write(self.profile_path, lambda f: f.write(text.encode()))

    def global_index(self, index) -> int:
        """The global index of the bridge an IntegrationError names (its local index here; on a
        rank that does not own the failing bridge, a stand-in): the same on every rank.

        An error that names a bridge follows the backend's last failure (possibly followed by
        a successful ``restore_pressures``, which ``MPIBackend.failed`` survives); -1 stays -1.
        """
        if index is None or index < 0:
            return -1
        g = self.backend.failed[0] if self.backend is not None else -1
        if g >= 0:
            return int(g)
        return int(self.plan.bridges[int(index)]) if 0 <= index < self.plan.n_local else -1

    # --- events (ruptures) on ranks: every rank takes the same decisions, in the same order ------
    #
    # Every rank holds the global liquid (``Liquid``: alive flags, films) and the global state
    # ``sim.state``; an event is decided on the serial arithmetic by one rank (the owner of
    # the failing bridge) or by all on the gathered state, and the rupture itself is the serial
    # ``Simulation._rupture_at_failure`` / ``_willett_events`` run on every rank on the same
    # gathered state: the same ruptured list, the same liquid moves (volume conserved to
    # round-off exactly as serially), the same surviving network, then a new decomposition.

    def event_hook(self, sim):
        """``TransportProblem.event`` on ranks: whether the failed trial is an event of ``sim``.

        Called by every rank at the same point (``check_event`` branches on the global failure
        code). The owner of the failing bridge (``MPIBackend.last_failure``, its global index)
        copies its owned slices into ``sim.state`` (no communication) and asks the serial
        ``sim._at_rupture_gap`` about that bridge; one ``Allreduce`` (MAX) gives its answer to all.
        """
        def event(st, index) -> bool:
            g = self.backend.last_failure[0]
            p = self.plan
            yes = 0
            if p.own_lo <= g < p.own_hi:
                _own_into(self, st, sim.state)
                yes = int(bool(sim._at_rupture_gap(sim.state, int(g))))
            return bool(self.dcomm.allreduce(yes, op=self.MPI.MAX))

        return event

    def rupture_at_failure(self, sim, exc, st):
        """``sim._rupture_at_failure`` on every rank: the new global state, or None (all ranks alike).

        The local state is gathered into ``sim.state`` first (collective); the failing bridge
        is named by its global index (``global_index``), the same on every rank.
        """
        from types import SimpleNamespace

        g = self.global_index(getattr(exc, "index", None))
        self.gather(st, sim.state)
        ids = sim.liquid.ids
        good = sim._rupture_at_failure(SimpleNamespace(index=g), sim.state)
        if good is not None:
            self._note_rupture(sim, ids)
        return good

    def willett_events(self, sim, st):
        """``sim._willett_events`` on every rank on the gathered state (one gather per step)."""
        self.gather(st, sim.state)
        ids = sim.liquid.ids
        good = sim._willett_events(sim.state)
        if good is not None:
            self._note_rupture(sim, ids)
        return good

    def _note_rupture(self, sim, ids_before) -> None:
        """Count the ruptured bridges whose liquid went to a bridge owned by another rank
        (``sim.attrs["mpi_ruptured_across_ranks"]``, this run; the tests check it is > 0)."""
        a, b, members, ptr = sim.liquid._incidence()
        alive = sim.liquid.alive
        starts = np.asarray(self.displs, np.int64)      # first live index owned by each rank

        def owner(orig):
            return np.searchsorted(starts, np.searchsorted(ids_before, orig), side="right") - 1

        for q in ids_before[~alive[ids_before]]:
            rec = np.concatenate([members[ptr[a[q]]:ptr[a[q] + 1]], members[ptr[b[q]]:ptr[b[q] + 1]]])
            rec = rec[alive[rec]]
            if rec.size and np.any(owner(rec) != owner(np.array([q]))[0]):
                self.n_ruptured_across += 1
        sim.attrs["mpi_ruptured_across_ranks"] = int(self.n_ruptured_across)

    def after_rupture(self, sim, good):
        """(problem, local state) to go on with after a rupture: a new decomposition of the
        surviving bridges (``sim._net``), a fresh MPIBackend, and this rank's part of ``good``."""
        self.decompose(sim._net)
        return self._segment(sim), self.scatter(good)


_SCALARS = ("t", "h", "n_steps", "n_rejected", "n_rhs", "n_trials", "rho", "rho_age", "rho_interval",
            "err_old", "h_old")


def _own_into(rk: Ranks, local, into):
    """Copy this rank's owned slices of ``local`` and the scalars into the global ``into`` (no communication)."""
    o, p = rk.plan.own, rk.plan
    for k in ("V", "beta", "theta", "mode", "P"):
        dst = getattr(into, k)
        if not dst.flags.writeable:
            dst = np.array(dst)
            setattr(into, k, dst)
        dst[p.own_lo:p.own_hi] = getattr(local, k)[o]
    for k in _SCALARS:
        setattr(into, k, getattr(local, k))
    return into


def _gather(rk: Ranks, local, into, root_only: bool = False):
    o = rk.plan.own
    types = {"mode": rk.MPI.SIGNED_CHAR}
    recv = not root_only or rk.dcomm.Get_rank() == 0
    for k in ("V", "beta", "theta", "mode", "P"):
        src = np.ascontiguousarray(getattr(local, k)[o])     # a slice of a 1-d array: no copy
        assert src.dtype == (np.int8 if k == "mode" else np.float64), (k, src.dtype)
        typ = types.get(k, rk.MPI.DOUBLE)
        if recv:
            dst = getattr(into, k)
            if not dst.flags.c_contiguous or not dst.flags.writeable:
                dst = np.array(dst)
                setattr(into, k, dst)
        if not root_only:
            rk.dcomm.Allgatherv([src, typ], [dst, rk.counts, rk.displs, typ])
        elif recv:
            rk.dcomm.Gatherv([src, typ], [dst, rk.counts, rk.displs, typ], root=0)
        else:
            rk.dcomm.Gatherv([src, typ], None, root=0)
    for k in _SCALARS:
        setattr(into, k, getattr(local, k))
    into.extra = dict(local.extra)
    return into
