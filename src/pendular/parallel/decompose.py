"""Domain decomposition: owned bridges, ghost bridges, bead-sum lists, halo lists.

Ownership. A rank owns a *contiguous range of the serial reduction chunks*: the serial
kernels (``backends.numba_kernels``) split the n bridges into ``_NCHUNK`` = 64 fixed
chunks of ``ceil(n / 64)`` and combine per-chunk partial sums in chunk order. A rank that
owns whole chunks computes exactly the serial chunk partials, and the rank-count
independent combination in chunk order (``parallel.reduce``) gives the serial sums bit
for bit. Chunk ranges are cut to balance the bridge count.

Geometry. On the set-up B lattice (bridge 3 c + k from bead c = (x L + y) L + z to its
+x/+y/+z neighbour) a contiguous bridge range is an x slab (with ragged end planes): its
halo is about 4 L^2 ghost bridges per neighbour rank. A packing's bridges are sorted by
(bead_a, bead_b), so a contiguous range is a range of first beads: compact where the
beads are numbered in space (LAMMPS ids of a pour are roughly by height;
:func:`rcb_order` gives a numbering that makes every range an RCB-like brick). See
docs/mpi.md for why ownership is not an arbitrary RCB partition (it would cost bit
identity of the reductions).

Ghosts. The flux of an owned bridge needs the bead sums of its two beads, so a rank keeps
every bridge on those beads: the ghosts are the ones it does not own. Their trial
pressures are *received* after every trial (halo exchange inside ``bead_sums``), not
recomputed: recomputing them would need their stage increments, hence their fluxes, hence
the ghosts' ghosts, one more layer per RKC stage.

Local layout (every per-bridge array of a rank): the local bridges sorted by global
index, so the owned ones are one contiguous slice ``own`` with the ghosts below and
above it; local beads are the beads of owned bridges, sorted by global index. The bead
sums gather in the serial order (the lattice kernel's grouping on lattices), so they
equal the serial bead sums bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pendular.errors import DomainError, check_range

__all__ = ["NCHUNK", "chunk_bounds", "split_chunks", "Plan", "make_plans", "make_plan", "lattice_rows_eligible",
           "rcb_partition", "rcb_order", "LocalNetwork"]

#: the serial kernels' fixed chunk count (``backends.numba_kernels._NCHUNK``; checked by the tests)
NCHUNK = 64


def chunk_bounds(n: int) -> np.ndarray:
    """Bounds (nch + 1,) of the serial kernels' fixed chunks of n bridges (``_nchunks``)."""
    nch = NCHUNK if n >= NCHUNK else max(n, 1)
    size = (n + nch - 1) // nch
    return np.minimum(np.arange(nch + 1, dtype=np.int64) * size, n)


def split_chunks(bounds: np.ndarray, nranks: int, weights=None, root_share: float | None = None) -> np.ndarray:
    """Chunk cuts (nranks + 1,): rank r owns chunks cuts[r]:cuts[r+1], at least one each.

    ``weights`` (n,) per bridge (default 1): the cuts balance their sums (nearest chunk
    boundary to each quantile, kept strictly increasing). ``root_share``: rank 0's fraction
    of the total weight (the other ranks share the rest equally); default 1 / nranks. Rank 0
    records the output times (``launch.Ranks.record``), so it is given fewer bridges.
    """
    nch = bounds.shape[0] - 1
    nranks = int(check_range("nranks", nranks, 1, nch))
    f0 = 1.0 / nranks if root_share is None or nranks == 1 else float(
        check_range("root_share", root_share, 0.0, 1.0, lo_open=True, hi_open=True))
    if weights is None:
        w = np.diff(bounds).astype(np.float64)
    else:
        cw = np.concatenate([[0.0], np.cumsum(np.asarray(weights, dtype=np.float64))])
        w = cw[bounds[1:]] - cw[bounds[:-1]]
    cum = np.concatenate([[0.0], np.cumsum(w)])
    cuts = np.zeros(nranks + 1, np.int64)
    cuts[-1] = nch
    for r in range(1, nranks):
        q = f0 + (1.0 - f0) * (r - 1) / (nranks - 1)      # cumulative share of ranks 0..r-1
        c = int(np.argmin(np.abs(cum - cum[-1] * q)))
        cuts[r] = min(max(c, cuts[r - 1] + 1), nch - (nranks - r))
    return cuts


def _lattice_bead_lists(L: int, beads: np.ndarray):
    """Global bridges of each bead in the lattice kernel's order (+x, +y, +z, -x, -y, -z)."""
    L2 = L * L
    x, y, z = beads // L2, (beads // L) % L, beads % L
    lists = np.stack([3 * beads, 3 * beads + 1, 3 * beads + 2,
                      3 * (((x - 1) % L) * L2 + y * L + z),
                      3 * (x * L2 + ((y - 1) % L) * L + z) + 1,
                      3 * (x * L2 + y * L + (z - 1) % L) + 2], axis=1)
    return np.arange(beads.size + 1, dtype=np.int64) * 6, lists.ravel()


def _general_bead_lists(net, beads: np.ndarray):
    """Global bridges of each bead in ``numba_kernels.bead_sums`` order (by first bead, then second)."""
    a_ptr = np.asarray(net.a_ptr, np.int64)
    b_ptr = np.asarray(net.b_ptr, np.int64)
    na = a_ptr[beads + 1] - a_ptr[beads]
    nb = b_ptr[beads + 1] - b_ptr[beads]
    ptr = np.concatenate([[0], np.cumsum(na + nb)]).astype(np.int64)
    out = np.empty(ptr[-1], np.int64)
    b_perm = np.asarray(net.b_perm, np.int64)
    for j, a in enumerate(beads):
        p = ptr[j]
        out[p:p + na[j]] = np.arange(a_ptr[a], a_ptr[a + 1])
        out[p + na[j]:ptr[j + 1]] = b_perm[b_ptr[a]:b_ptr[a + 1]]
    return ptr, out


def _bridge_beads(net, lo: int, hi: int):
    """(bead_a, bead_b) of global bridges lo..hi-1 (computed on the implicit lattice)."""
    L = int(getattr(net, "lattice_L", 0) or 0)
    if L:
        i = np.arange(lo, hi, dtype=np.int64)
        c, k = i // 3, i % 3
        x, y, z = c // (L * L), (c // L) % L, c % L
        x = np.where(k == 0, (x + 1) % L, x)
        y = np.where(k == 1, (y + 1) % L, y)
        z = np.where(k == 2, (z + 1) % L, z)
        return c, (x * L + y) * L + z
    return (np.asarray(net.bead_a[lo:hi], np.int64), np.asarray(net.bead_b[lo:hi], np.int64))


def _padded(a, n, value):
    """a (length 1 or <= n) extended to n with ``value`` (length-1 arrays stay as they are)."""
    if a.shape[0] == 1 or a.shape[0] == n:
        return a
    return np.concatenate([a, np.full(n - a.shape[0], value)])


def _per_item(a, idx):
    a = np.asarray(a, dtype=np.float64)
    return a.copy() if a.shape[0] == 1 else np.ascontiguousarray(a[idx])


@dataclass(eq=False)
class Plan:
    """One rank's share of a run (all indices int64 unless stated; "local" = this rank's arrays).

    Attributes
    ----------
    rank, nranks, n_global : the rank, the rank count, the global bridge count
    chunks : (c0, c1) the serial chunks owned; ``bounds`` their global bounds (nch + 1,)
    own_lo, own_hi : the global bridge range owned (= bounds[c0], bounds[c1])
    bridges : global index of every local bridge, sorted (owned and ghosts)
    own : slice of the owned bridges in the local arrays
    beads : global index of every local bead (the beads of owned bridges), sorted
    own_a, own_b : int32, local beads of each owned bridge
    nb : int32, global bridge count of each local bead
    sum_ptr, sum_idx : the local bridges of each local bead, in the serial gather order
    lattice : True where the serial run sums beads with the lattice kernel's grouping
    recv, send : {rank: local bridge indices}: ghost slots filled from, owned bridges sent to
    mean_coordination : the global <N_c> (the mean field's C <N_c>)
    n_pad : with ``pad_pow2``, the local arrays' length (the next power of two >= n_local; the
        slots after the ghosts are padding that no operation reads): the integrators divide
        global sums by the local array length, which is exact only for a power of two
        (``reduce.local_units``)
    """

    rank: int
    nranks: int
    n_global: int
    chunks: tuple
    bounds: np.ndarray
    own_lo: int
    own_hi: int
    bridges: np.ndarray
    own: slice
    beads: np.ndarray
    own_a: np.ndarray
    own_b: np.ndarray
    nb: np.ndarray
    sum_ptr: np.ndarray
    sum_idx: np.ndarray
    lattice: bool
    S: np.ndarray
    xi: np.ndarray
    conductance: np.ndarray
    mean_coordination: float
    recv: dict = field(default_factory=dict)
    send: dict = field(default_factory=dict)
    n_pad: int = 0
    #: lattice row plans (``make_plans(..., lattice_rows=True)``): the lattice side L (0: not one)
    lattice_L: int = 0
    #: the owned z rows (global r = x L + y; bridges 3 L r0 .. 3 L r1 - 1)
    rows: tuple = (0, 0)
    #: global rows whose bead sums the owned fluxes read (owned rows, their +x and +y rows)
    sum_rows: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    #: local x plane of every global x plane of the window (-1 outside it), (L,)
    pmap: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    #: the ghost slots the halo fills (None: every slot outside ``own``)
    need: np.ndarray | None = None

    @property
    def n_local(self) -> int:
        return int(self.bridges.shape[0])

    @property
    def n_array(self) -> int:
        """Length of the rank's per-bridge arrays: n_local, or the padded length (``pad_pow2``)."""
        return max(self.n_pad, self.n_local)

    @property
    def n_own(self) -> int:
        return self.own_hi - self.own_lo

    @property
    def n_ghost(self) -> int:
        """Ghost bridges (filled by the halo; a row plan's window holds more slots, never read)."""
        return self.n_local - self.n_own if self.need is None else int(self.need.size)

    def halo_doubles(self) -> tuple[int, int]:
        """(received, sent) float64 values per halo exchange on this rank."""
        return (sum(v.size for v in self.recv.values()), sum(v.size for v in self.send.values()))


class LocalNetwork:
    """The network a rank's :class:`TransportProblem` sees: its local bridges and beads.

    ``n_bridges`` counts owned and ghost bridges (the integrators size their work arrays by
    it); ``n_beads`` the local beads (the size of Sigma); ``S``, ``xi`` per local bridge
    (or length 1); ``mean_coordination()`` is the global value. Only the MPI backend reads
    the rest (``plan``).
    """

    lattice_L = 0

    def __init__(self, plan: Plan, global_net=None):
        self.plan = plan
        self.n_global = plan.n_global      # what the integrators should divide global sums by
        self.n_bridges = plan.n_array
        self.n_beads = max(int(plan.beads.shape[0]), 1)
        self.S = _padded(plan.S, plan.n_array, 0.0)
        self.xi = _padded(plan.xi, plan.n_array, 1.0)
        self.conductance = plan.conductance
        self.bridges_per_bead = plan.nb
        self.box = np.asarray(getattr(global_net, "box", np.zeros(3)), np.float64)
        self.periodic = tuple(getattr(global_net, "periodic", (False, False, False)))

    def mean_coordination(self) -> float:
        return self.plan.mean_coordination

    def __repr__(self) -> str:
        p = self.plan
        return (f"LocalNetwork(rank={p.rank}/{p.nranks}, own={p.n_own}, ghosts={p.n_ghost}, "
                f"beads={p.beads.shape[0]})")


def _plan_core(net, cuts, bounds, r, ghosts):
    n = int(net.n_bridges)
    c0, c1 = int(cuts[r]), int(cuts[r + 1])
    lo, hi = int(bounds[c0]), int(bounds[c1])
    a, b = _bridge_beads(net, lo, hi)
    L = int(getattr(net, "lattice_L", 0) or 0)
    if ghosts:
        beads = np.unique(np.concatenate([a, b]))
        ptr, glists = (_lattice_bead_lists(L, beads) if L else _general_bead_lists(net, beads))
        bridges = np.union1d(np.arange(lo, hi, dtype=np.int64), glists)
    else:
        beads = np.zeros(0, np.int64)
        ptr, glists = np.zeros(1, np.int64), np.zeros(0, np.int64)
        bridges = np.arange(lo, hi, dtype=np.int64)
    o0 = int(np.searchsorted(bridges, lo))
    own = slice(o0, o0 + (hi - lo))
    if ghosts:
        own_a = np.searchsorted(beads, a).astype(np.int32)
        own_b = np.searchsorted(beads, b).astype(np.int32)
        nb = (np.full(beads.size, 6, np.int32) if L
              else np.asarray(net.bridges_per_bead, np.int32)[beads])
    else:
        own_a = own_b = np.zeros(hi - lo, np.int32)
        nb = np.zeros(0, np.int32)
    C = np.asarray(net.conductance, np.float64)
    Cl = C.copy() if C.shape[0] == 1 else (np.ascontiguousarray(C[beads]) if beads.size else np.ones(1))
    return Plan(rank=r, nranks=len(cuts) - 1, n_global=n, chunks=(c0, c1), bounds=bounds,
                own_lo=lo, own_hi=hi, bridges=bridges, own=own, beads=beads, own_a=own_a,
                own_b=own_b, nb=nb, sum_ptr=ptr, sum_idx=np.searchsorted(bridges, glists),
                lattice=bool(L), S=_per_item(net.S, bridges), xi=_per_item(net.xi, bridges),
                conductance=Cl, mean_coordination=float(net.mean_coordination()))


def _link(plans, owner_lo):
    """Fill recv/send: ghosts of each rank grouped by owner, in global order on both sides.

    owner_lo (nranks,): the first global bridge each rank owns."""
    for p in plans:
        if p.need is None:
            ghost = np.ones(p.n_local, bool)
            ghost[p.own] = False
            gl = np.flatnonzero(ghost)
        else:
            gl = p.need
        owners = np.searchsorted(owner_lo, p.bridges[gl], side="right") - 1
        for q in np.unique(owners):
            sel = gl[owners == q]
            p.recv[int(q)] = sel
            qq = plans[int(q)]
            plans[int(q)].send[p.rank] = (p.bridges[sel] - qq.own_lo + qq.own.start).astype(np.int64)
    return plans


def _lattice_rows_plan(net, L: int, cuts, r: int, bounds) -> Plan:
    """Rank r's plan on the implicit lattice: z rows cuts[r]..cuts[r+1]-1 in a window of whole
    x planes (the owned planes and one plane on each side, periodic), sorted by global index.

    Local bead j is window bead j (``pmap`` maps a global x plane to its window plane), local
    bridge 3 j + k its +x/+y/+z bridge, so a row's 3 L bridges are contiguous locally as in
    the serial arrays. The window is the whole lattice when it would span L planes or more.
    """
    L2 = L * L
    n = 3 * L2 * L
    r0, r1 = int(cuts[r]), int(cuts[r + 1])
    lo, hi = 3 * L * r0, 3 * L * r1
    x0, x1 = r0 // L, (r1 - 1) // L
    planes = (np.arange(L, dtype=np.int64) if x1 - x0 + 3 >= L
              else np.unique(np.arange(x0 - 1, x1 + 2, dtype=np.int64) % L))
    pmap = np.full(L, -1, np.int64)
    pmap[planes] = np.arange(planes.size)
    beads = (planes[:, None] * L2 + np.arange(L2, dtype=np.int64)).ravel()
    bridges = (3 * beads[:, None] + np.arange(3, dtype=np.int64)).ravel()
    o0 = int(np.searchsorted(bridges, lo))
    own = slice(o0, o0 + (hi - lo))
    if not np.array_equal(bridges[own], np.arange(lo, hi)):       # the owned planes are adjacent
        raise AssertionError(f"rank {r}: owned rows {r0}..{r1} are not contiguous in the window")
    a, b = _bridge_beads(net, lo, hi)
    sums = np.unique(np.concatenate([a, b]))          # whole rows: own, +x and +y rows (+z: own)
    _, glists = _lattice_bead_lists(L, sums)
    ghost = np.setdiff1d(glists, np.arange(lo, hi))
    C = np.asarray(net.conductance, np.float64)
    return Plan(rank=r, nranks=len(cuts) - 1, n_global=n, chunks=_chunk_span(bounds, lo, hi),
                bounds=bounds, own_lo=lo, own_hi=hi, bridges=bridges, own=own, beads=beads,
                own_a=np.searchsorted(beads, a).astype(np.int32),
                own_b=np.searchsorted(beads, b).astype(np.int32),
                nb=np.full(beads.size, 6, np.int32), sum_ptr=np.zeros(1, np.int64),
                sum_idx=np.zeros(0, np.int64), lattice=True, S=_per_item(net.S, bridges),
                xi=_per_item(net.xi, bridges), conductance=C.copy(),
                mean_coordination=float(net.mean_coordination()), lattice_L=L, rows=(r0, r1),
                sum_rows=np.unique(sums // L), pmap=pmap, need=np.searchsorted(bridges, ghost))


def _chunk_span(bounds, lo: int, hi: int) -> tuple:
    """(first, last + 1) of the reduction chunks that bridges lo..hi-1 meet (the last rank's
    span runs to the last chunk, so that empty trailing chunks are added as in the serial sum)."""
    nch = bounds.shape[0] - 1
    last = nch if hi >= bounds[-1] else int(np.searchsorted(bounds, hi, side="left"))
    return int(np.searchsorted(bounds, lo, side="right") - 1), last


def lattice_rows_eligible(net) -> bool:
    """True for an implicit cubic lattice with a uniform conductance (the lattice kernels' networks)."""
    L = int(getattr(net, "lattice_L", 0) or 0)
    return bool(L) and np.asarray(net.conductance).shape[0] == 1


def make_plans(net, nranks: int, *, ghosts: bool = True, weights=None,
               pad_pow2: bool = False, root_share: float | None = None,
               lattice_rows: bool = False) -> list[Plan]:
    """Plans of every rank (the set-up is replicated: each rank can build all of them).

    ghosts=False for the mean field (no bead sums: no ghosts, no halo). pad_pow2: local
    arrays of a power-of-two length (``Plan.n_pad``), for results bit for bit equal to the
    serial run with today's integrators. root_share: rank 0's fraction of the bridges
    (:func:`split_chunks`); any split gives the same results (ranks own whole chunks).

    lattice_rows: on an implicit lattice with uniform conductance (and ghosts), ranks own
    whole z rows in a window of x planes (:func:`_lattice_rows_plan`), so that the MPI
    backend runs the lattice kernels (``parallel.kernels``) on them; a reduction chunk cut
    by a rank boundary is summed on in order across the ranks (``MPIBackend``, docs/mpi.md).
    ``weights`` then weigh rows (per bridge, summed over each row).
    """
    n = int(net.n_bridges)
    if n < 1:
        raise DomainError("n_bridges = 0 is outside the allowed range [1, inf) for a parallel run")
    bounds = chunk_bounds(n)
    if lattice_rows and ghosts and lattice_rows_eligible(net):
        L = int(net.lattice_L)
        rb = np.arange(L * L + 1, dtype=np.int64) * (3 * L)
        cuts = split_chunks(rb, nranks, weights, root_share)
        plans = [_lattice_rows_plan(net, L, cuts, r, bounds) for r in range(int(nranks))]
        owner_lo = rb[cuts[:-1]]
    else:
        cuts = split_chunks(bounds, nranks, weights, root_share)
        plans = [_plan_core(net, cuts, bounds, r, ghosts) for r in range(int(nranks))]
        owner_lo = bounds[cuts[:-1]]
    if pad_pow2:
        for p in plans:
            p.n_pad = 1 << max(p.n_local - 1, 0).bit_length()
    return _link(plans, owner_lo) if ghosts else plans


def make_plan(net, nranks: int, rank: int, *, ghosts: bool = True, pad_pow2: bool = False,
              root_share: float | None = None, lattice_rows: bool = False) -> Plan:
    """This rank's plan (its send lists need the other ranks' ghost sets: all are built)."""
    check_range("rank", rank, 0, nranks - 1)
    return make_plans(net, nranks, ghosts=ghosts, pad_pow2=pad_pow2, root_share=root_share,
                      lattice_rows=lattice_rows)[int(rank)]


# --- recursive coordinate bisection of bead packings ------------------------------------------


def _weight_cut(cw, frac):
    """Number of leading items whose cumulative weight cw is closest to frac of the total."""
    target = cw[-1] * frac
    m = int(np.searchsorted(cw, target)) + 1         # the first m items reach the target
    if m > 1 and target - cw[m - 2] < cw[m - 1] - target:
        m -= 1                                        # ... unless stopping short is closer
    return m


def rcb_partition(centres, weights, nparts: int) -> np.ndarray:
    """Part (0..nparts-1) of each bead by recursive coordinate bisection with bead weights.

    Each cut is normal to the longest extent of the beads being split and divides their
    total weight in proportion to the parts on either side (nparts need not be a power of
    two); ties are broken by bead index, so the result is deterministic.
    """
    X = np.asarray(centres, np.float64)
    w = np.asarray(weights, np.float64)
    if X.ndim != 2 or X.shape[1] != 3 or w.shape != (X.shape[0],):
        raise DomainError(f"centres {X.shape} and weights {w.shape} must be (n, 3) and (n,)")
    nparts = int(check_range("nparts", nparts, 1, max(X.shape[0], 1)))
    if w.size and (not np.all(np.isfinite(w)) or w.min() < 0):
        k = int(np.argmin(np.where(np.isfinite(w), w, -np.inf)))
        check_range(f"weights[{k}]", float(w[k]), 0.0, np.inf)
    part = np.zeros(X.shape[0], np.int64)
    stack = [(np.arange(X.shape[0]), 0, nparts)]
    while stack:
        idx, first, k = stack.pop()
        if k == 1 or idx.size == 0:
            part[idx] = first
            continue
        kl = k // 2
        ext = X[idx].max(axis=0) - X[idx].min(axis=0)
        ax = int(np.argmax(ext))
        order = idx[np.lexsort((idx, X[idx, ax]))]
        m = _weight_cut(np.cumsum(w[order]), kl / k)
        m = min(max(m, kl), order.size - (k - kl))
        stack.append((order[:m], first, kl))
        stack.append((order[m:], first + kl, k - kl))
    return part


def rcb_order(centres, weights=None, leaf: int = 64) -> np.ndarray:
    """A bead numbering (permutation) in which every RCB subtree is a contiguous range.

    Recursive halving by weight down to ``leaf`` beads; independent of any rank count, so
    a network built in this order (``network_from_packing`` on the permuted packing) gives
    the same serial run for every rank count, and contiguous bridge ranges (the ownership
    of :func:`make_plans`) become compact bricks.
    """
    X = np.asarray(centres, np.float64)
    w = np.ones(X.shape[0]) if weights is None else np.asarray(weights, np.float64)
    out = []
    stack = [np.arange(X.shape[0])]
    while stack:
        idx = stack.pop()
        if idx.size <= max(int(leaf), 1):
            out.append(idx)
            continue
        ext = X[idx].max(axis=0) - X[idx].min(axis=0)
        ax = int(np.argmax(ext))
        order = idx[np.lexsort((idx, X[idx, ax]))]
        m = min(max(_weight_cut(np.cumsum(w[order]), 0.5), 1), order.size - 1)
        stack.append(order[m:])
        stack.append(order[:m])
    return np.concatenate(out) if out else np.zeros(0, np.int64)
