"""MPIBackend: the backend protocol on one rank's local arrays (owned + ghost bridges).

The integrators stay unaware of MPI: a rank builds its :class:`TransportProblem` on the
:class:`~pendular.parallel.decompose.LocalNetwork` and local state arrays (layout in
``decompose``) with this backend, which

- runs every per-bridge operation (trial, commit, rhs, stage, stiffness) of the wrapped
  local backend on the *owned* slice only (views, no copies);
- fills the ghost slots of P from their owners (neighbour ``Isend``/``Irecv``) right after
  each trial, overlapped with the failure-flag reduction (or at the start of ``bead_sums``
  when P changed otherwise), then gathers the local bead sums in the serial order;
- makes every result the integrators branch on global and identical on all ranks: the
  first failing bridge (``Allreduce`` MIN of global index and code), ``stiffness`` (MAX),
  ``total`` and ``rkc_error_sq`` (serial chunk partials, ``Allgatherv``, combined in chunk
  order: ``parallel.reduce``), the commit failure count (SUM).

A failure on another rank is returned as local index ``own.start`` (the integrators need
an index >= 0 on every rank to take the same branch); the failing bridge's global index
and code are in ``last_failure`` (reset by every operation that succeeds) and ``failed``
(kept until the next failure: what an IntegrationError raised after a successful
``restore_pressures`` names). Communication is counted in ``stats``.
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from pendular._jit import jit
from pendular.parallel import reduce as red

__all__ = ["MPIBackend", "gather_sums"]

_NOFAIL = np.iinfo(np.int64).max


@jit
def gather_sums(ptr, idx, P, Sigma, lattice):
    """Sigma[a] = sum of P[idx[ptr[a]:ptr[a+1]]], in that order (the lattice kernel's grouping if lattice)."""
    m = ptr.shape[0] - 1
    if lattice:
        for a in range(m):
            p = ptr[a]
            Sigma[a] = ((P[idx[p]] + P[idx[p + 1]] + P[idx[p + 2]])
                        + (P[idx[p + 3]] + P[idx[p + 4]] + P[idx[p + 5]]))
    else:
        for a in range(m):
            s = 0.0
            for k in range(ptr[a], ptr[a + 1]):
                s += P[idx[k]]
            Sigma[a] = s


class MPIBackend:
    """A :class:`pendular.backends.protocol.Backend` over MPI ranks (see the module docstring).

    local : the backend of the rank's own bridges (a ``NumbaBackend``); comm : an mpi4py
    communicator of ``plan.nranks`` ranks; plan : this rank's ``decompose.Plan``; fused:
    RKC stages of the network model on the fast path in one pass (``parallel.kernels``).
    """

    name = "mpi"

    #: the protocol operations timed with ``profile=True`` (``stats["op_s"][name]``, ``stats["op_n"][name]``)
    PROFILED = ("trial_pressures", "commit", "bead_sums", "rhs", "stage", "stage_trial", "stiffness",
                "rkc_error_sq", "total", "project_sliding")

    def __init__(self, local, comm, plan, *, fused: bool = True, MPI=None, profile: bool = False):
        if MPI is None:     # tests pass a stand-in module for a one-rank communicator
            from mpi4py import MPI

        self.fused = bool(fused)      # the fused stage + fast trial (parallel.kernels)
        if comm.Get_size() != plan.nranks or comm.Get_rank() != plan.rank:
            raise ValueError(f"plan of rank {plan.rank}/{plan.nranks} on rank "
                             f"{comm.Get_rank()}/{comm.Get_size()}")
        self.MPI = MPI
        self.local = local
        self.comm = comm
        self.plan = plan
        o = plan.own
        self.o = o
        S = plan.S if plan.S.shape[0] == 1 else plan.S[o]
        xi = plan.xi if plan.xi.shape[0] == 1 else plan.xi[o]
        # what the local backend reads of a network, for the owned bridges (lattice_L = 0:
        # the general kernels, on local bead indices with the global bridge counts)
        self.own_net = SimpleNamespace(S=S, xi=xi, bead_a=plan.own_a, bead_b=plan.own_b,
                                       bridges_per_bead=plan.nb, conductance=plan.conductance,
                                       lattice_L=0)
        # lattice row plans: the lattice kernels on the owned rows (parallel.kernels); the
        # stiffness takes the serial lattice form (unweighted, times the uniform weight 12 C)
        self.L = int(plan.lattice_L)
        if self.L:
            self.C = float(plan.conductance[0])
            self.own_lat = SimpleNamespace(**vars(self.own_net))
            self.own_lat.lattice_L = self.L
        # the reduction chunks this rank meets (c0..c1-1); where a rank boundary cuts one (row
        # plans), the lower rank's partial is summed on by the upper one (cut_in / cut_out)
        c0, c1 = plan.chunks
        b = plan.bounds
        self.cut_in = bool(b[c0] < plan.own_lo)
        self.cut_out = bool(b[c1] > plan.own_hi)
        self.fin = (c0, c1 - int(self.cut_out))        # the chunks whose sums end here
        self.nchunk = b.shape[0] - 1
        self.counts = np.array(comm.allgather(self.fin[1] - self.fin[0]), np.int64)
        self.displs = np.concatenate([[0], np.cumsum(self.counts)[:-1]])
        self.part = np.zeros(max(c1 - c0, 1))
        self.allpart = np.zeros(int(self.counts.sum()))
        self._carry = np.zeros(1)
        self.rbuf = {q: np.empty(v.size) for q, v in plan.recv.items()}
        self.sbuf = {q: np.empty(v.size) for q, v in plan.send.items()}
        self.last_failure = (-1, 0)
        self.failed = (-1, 0)
        self._key = np.zeros(1, np.int64)
        self._gkey = np.zeros(1, np.int64)
        self._fresh = 0           # address of the array whose ghosts were filled by the last trial
        self.stats = {"halo_exchanges": 0, "halo_bytes_sent": 0, "halo_s": 0.0, "reductions": 0,
                      "reduce_s": 0.0, "local_units_inexact": 0}
        self._cpu = bool(profile)
        if profile:     # wall and CPU time of every protocol call (its halo and reductions included)
            self.stats["halo_cpu_s"] = 0.0
            self.stats["reduce_cpu_s"] = 0.0
            for name in self.PROFILED:
                self.stats[f"{name}_s"] = 0.0
                self.stats[f"{name}_cpu_s"] = 0.0
                self.stats[f"{name}_n"] = 0
                setattr(self, name, self._timed(name, getattr(self, name)))

    def _timed(self, name, fn):
        key_s, key_c, key_n = f"{name}_s", f"{name}_cpu_s", f"{name}_n"
        stats = self

        def timed(*args, **kw):
            t = time.perf_counter()
            c = time.process_time()
            try:
                return fn(*args, **kw)
            finally:
                st = stats.stats
                st[key_s] = st.get(key_s, 0.0) + time.perf_counter() - t
                st[key_c] = st.get(key_c, 0.0) + time.process_time() - c
                st[key_n] = st.get(key_n, 0) + 1

        timed.__doc__ = fn.__doc__
        return timed

    # --- helpers --------------------------------------------------------------------------------
    def _fail(self, bad, code, P=None):
        """The first failing bridge over all ranks (global order), as a local index; (-1, 0) if none.

        With P (after a trial): the halo exchange of P runs at the same time (one wait per
        stage instead of two), and ``bead_sums`` of that array skips its own exchange.
        """
        MPI = self.MPI
        self._key[0] = _NOFAIL if bad < 0 else (int(self.plan.own_lo + bad) * 8 + int(code))
        t = time.perf_counter()
        c = time.process_time() if self._cpu else None
        req = self.comm.Iallreduce(self._key, self._gkey, op=MPI.MIN)
        if P is not None:
            self.exchange(P, [req])
        else:
            req.Wait()
        self._count_reduce(t, c)
        key = int(self._gkey[0])
        if key == _NOFAIL:
            self.last_failure = (-1, 0)
            return -1, 0
        g, code = divmod(key, 8)
        self.last_failure = self.failed = (int(g), int(code))
        p = self.plan
        return (p.own.start + (g - p.own_lo) if p.own_lo <= g < p.own_hi else p.own.start), int(code)

    def _count_reduce(self, t, c=None):
        self.stats["reductions"] += 1
        self.stats["reduce_s"] += time.perf_counter() - t
        if c is not None:
            self.stats["reduce_cpu_s"] += time.process_time() - c

    def _global_partials(self, kernel, *args):
        """The serial chunked sum: ``kernel(*args, bounds, c0, c1, lo, hi, s0, part, p0)`` over this
        rank's chunks (whole chunks, and the parts of chunks cut by its boundaries, in order
        across the ranks), the finished partials gathered in chunk order and combined."""
        p = self.plan
        b, lo, hi = p.bounds, p.own_lo, p.own_hi
        c0, c1 = p.chunks
        part = self.part
        req = None
        wait = 0.0
        last = c1 - 1
        if self.cut_out and (last > c0 or not self.cut_in):
            # the cut chunk at the top first (from 0.0), so the rank above waits least for it
            kernel(*args, b, last, c1, lo, hi, 0.0, part, c0)
            req = self.comm.Isend(part[last - c0:last - c0 + 1], dest=p.rank + 1, tag=15)
        a = c0 + int(self.cut_in)
        e = last if self.cut_out else c1
        if e > a:
            kernel(*args, b, a, e, lo, hi, 0.0, part, c0)
        if self.cut_in:
            t = time.perf_counter()
            self.comm.Recv(self._carry, source=p.rank - 1, tag=15)
            wait = time.perf_counter() - t
            kernel(*args, b, c0, c0 + 1, lo, hi, float(self._carry[0]), part, c0)
            if self.cut_out and last == c0:          # a chunk over this whole rank: pass it on
                self.comm.Send(part[0:1], dest=p.rank + 1, tag=15)
        t = time.perf_counter() - wait
        c = time.process_time() if self._cpu else None
        if req is not None:
            req.Wait()
        D = self.MPI.DOUBLE
        f0, f1 = self.fin
        self.comm.Allgatherv([part[f0 - c0:f1 - c0], D], [self.allpart, self.counts, self.displs, D])
        self._count_reduce(t, c)
        return float(red.combine(self.allpart))

    #: False: the integrators divide global sums by ``network.n_global`` (TransportProblem.n_global),
    #: so sums are returned as they are; True only for integrators that divide by the local length
    divide_by_local_length = False

    def _local_units(self, S, n_local):
        if not self.divide_by_local_length:
            return S
        r = red.local_units(S, self.plan.n_global, n_local)
        if np.isfinite(S) and r / n_local != S / self.plan.n_global:
            self.stats["local_units_inexact"] += 1
        return r

    def exchange(self, P, reqs=None):
        """Fill the ghost slots of P from their owners (one message per neighbour rank, each way).

        ``reqs``: requests already started (waited for with the halo's).
        """
        t = time.perf_counter()
        c = time.process_time() if self._cpu else 0.0
        reqs = [] if reqs is None else list(reqs)
        for q, buf in self.rbuf.items():
            reqs.append(self.comm.Irecv(buf, source=q, tag=14))
        for q, idx in self.plan.send.items():
            buf = self.sbuf[q]
            np.take(P, idx, out=buf)
            reqs.append(self.comm.Isend(buf, dest=q, tag=14))
            self.stats["halo_bytes_sent"] += buf.nbytes
        self.MPI.Request.Waitall(reqs)
        for q, idx in self.plan.recv.items():
            P[idx] = self.rbuf[q]
        self._fresh = P.ctypes.data
        self.stats["halo_exchanges"] += 1
        self.stats["halo_s"] += time.perf_counter() - t
        if self._cpu:
            self.stats["halo_cpu_s"] += time.process_time() - c

    def global_total(self, x) -> float:
        """The serial chunked sum of the global array whose owned slice ``x[own]`` this rank holds."""
        return self._global_partials(red.span_partials_sum, x[self.o])

    # --- the protocol -----------------------------------------------------------------------------
    def fast_path(self, tab, net, params):
        ft = self.local.fast_path(tab, self.own_net, params)
        ok = self.comm.allreduce(ft is not None, op=self.MPI.LAND)
        return ft if ok else None

    def project_sliding(self, fast, V, beta, theta, mode, P):
        o = self.o
        self._fresh = 0
        self.local.project_sliding(fast, V[o], beta[o], theta[o], mode[o], P[o])

    def trial_pressures(self, tab, net, V0, D, cD, beta, theta, theta_r, theta_a, P, fast=None):
        o = self.o
        bad, code = self.local.trial_pressures(tab, self.own_net, V0[o], D[o], cD, beta[o], theta[o],
                                               theta_r, theta_a, P[o], fast=fast)
        # no halo here: after a trial Euler commits (P changes again), RKC's first stage
        # exchanges in bead_sums; the stages' trials (stage_trial) overlap theirs. The owned P
        # changed, so ghosts filled before (by a failed stage, before restore_pressures) are stale
        self._fresh = 0
        return self._fail(bad, code)

    def commit(self, tab, net, V0, D, cD, beta, theta, mode, theta_r, theta_a, P, fast=None):
        o = self.o
        nbad = self.local.commit(tab, self.own_net, V0[o], D[o], cD, beta[o], theta[o], mode[o],
                                 theta_r, theta_a, P[o], fast=fast)
        self._fresh = 0
        return int(self.comm.allreduce(int(nbad), op=self.MPI.SUM))

    def _halo_of(self, P):
        """P when its ghosts feed bead sums (network model with a halo), else None."""
        return P if (self.plan.recv or self.plan.send) else None

    def bead_sums(self, net, P, Sigma):
        if self._fresh != P.ctypes.data:
            self.exchange(P)
        self._fresh = 0           # the next trial or commit changes P
        p = self.plan
        if self.L:
            from pendular.parallel.kernels import lattice_sums_rows

            lattice_sums_rows(self.L, p.pmap, p.sum_rows, P, Sigma)
        else:
            gather_sums(p.sum_ptr, p.sum_idx, P, Sigma, p.lattice)

    def total(self, x):
        """The global sum, in local units: total(x) / x.shape[0] is the global mean (see reduce)."""
        return self._local_units(self.global_total(x), x.shape[0])

    def rhs(self, model, net, P, Sigma, Pbar, CNc, F):
        o = self.o
        if model == 0 and self.L:
            from pendular.parallel.kernels import lattice_rhs_rows

            p = self.plan
            bad, code = lattice_rhs_rows(self.L, p.pmap, p.rows[0], p.rows[1], self.C, P, Sigma, F)
            return self._fail(bad - o.start if bad >= 0 else -1, code)
        bad, code = self.local.rhs(model, self.own_net, P[o], Sigma, Pbar, CNc, F[o])
        return self._fail(bad, code)

    def stage(self, model, net, P, Sigma, Pbar, CNc, Dprev, Dcur, F0, mu, nu, mut, gt, h):
        o = self.o
        bad, code = self.local.stage(model, self.own_net, P[o], Sigma, Pbar, CNc, Dprev[o], Dcur[o],
                                     F0[o], mu, nu, mut, gt, h)
        return self._fail(bad, code)

    def stage_trial(self, model, tab, net, V0, beta, theta, theta_r, theta_a, P, Sigma, Pbar, CNc,
                    Dprev, Dcur, F0, mu, nu, mut, gt, h, fast=None):
        o = self.o
        if model == 0 and fast is not None and self.L:
            from pendular.bridge.fastpath import pressure_args
            from pendular.parallel.kernels import lattice_stage_trial_rows

            p = self.plan
            bad, code = lattice_stage_trial_rows(*pressure_args(fast), tab, self.L, p.pmap, p.rows[0],
                                                 p.rows[1], o.start, self.C, V0, beta, theta,
                                                 float(theta_r), float(theta_a), P, Sigma, Dprev, Dcur,
                                                 F0, mu, nu, mut, gt, h)
            return self._fail(bad - o.start if bad >= 0 else -1, code, self._halo_of(P))
        # the fused own-bridge kernel knows only the xi = 1, S = 0 law: packings with Derjaguin
        # factors or gap bridges (fast.gen) take the local backend's stage + trial
        if (model == 0 and fast is not None and self.fused and fast.gen.size == 0
                and bool(np.all(fast.xi == 1.0))):
            from pendular.bridge.fastpath import pressure_args
            from pendular.parallel.kernels import stage_trial_fast_own

            n = self.own_net
            bad, code = stage_trial_fast_own(*pressure_args(fast), tab, n.bead_a, n.bead_b,
                                             n.bridges_per_bead, n.conductance, V0[o], beta[o],
                                             theta[o], float(theta_r), float(theta_a), P[o], Sigma,
                                             Dprev[o], Dcur[o], F0[o], float(mu), float(nu),
                                             float(mut), float(gt), float(h))
            return self._fail(bad, code, self._halo_of(P))
        bad, code = self.local.stage_trial(model, tab, self.own_net, V0[o], beta[o], theta[o], theta_r,
                                           theta_a, P[o], Sigma, Pbar, CNc, Dprev[o], Dcur[o], F0[o],
                                           mu, nu, mut, gt, h, fast=fast)
        return self._fail(bad, code, self._halo_of(P))

    def stiffness(self, model, tab, net, V0, beta, theta, theta_r, theta_a, P0, rel, fast=None):
        o = self.o
        net_o = self.own_lat if self.L else self.own_net
        v, bad, code = self.local.stiffness(model, tab, net_o, V0[o], beta[o], theta[o],
                                            theta_r, theta_a, P0[o], rel, fast=fast)
        t = time.perf_counter()
        c = time.process_time() if self._cpu else None
        v = float(self.comm.allreduce(float(v), op=self.MPI.MAX))
        self._count_reduce(t, c)
        bad, code = self._fail(bad, code)
        return v, bad, code

    def rkc_error_sq(self, V0, D, F0, F1, h, atol, rtol):
        o = self.o
        S = self._global_partials(red.span_partials_rkc, V0[o], D[o], F0[o], F1[o], float(h), float(atol),
                                  float(rtol))
        return self._local_units(S, V0.shape[0])
