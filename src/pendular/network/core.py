"""Bridge networks: bridge-bead incidence as flat arrays, and their builders.

Every capillary bridge joins two beads. Two bridges exchange liquid when they
share a bead (thin-film flow across that bead), so the transport operator is
fully described by the incidence bridge -> (bead a, bead b): the neighbour sum
is a bead sum (docs/DESIGN.md "Transport") and no bond list is ever stored.

Layout (for tens of millions of bridges): bridges are sorted by ``bead_a`` so
that the bridges whose first bead is ``a`` are the contiguous range
``a_ptr[a]:a_ptr[a+1]``; bridges are also reachable from their second bead
through the permutation ``b_perm[b_ptr[b]:b_ptr[b+1]]``. With these, a bead sum
is a parallel *gather* with a fixed summation order (deterministic, independent
of the thread count, needed for bit-for-bit restarts).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pendular.errors import DomainError, check_range

__all__ = ["BridgeNetwork", "CubicLattice", "make_network", "cubic_lattice", "from_packing"]


@dataclass(frozen=True, eq=False)
class BridgeNetwork:
    """Incidence of bridges on beads, with per-bridge geometry.

    Shapes: ``n = n_bridges``, ``m = n_beads``.

    Attributes
    ----------
    bead_a, bead_b : int32 (n,)
        The two beads of each bridge; ``bead_a`` is sorted ascending, ``bead_a != bead_b``.
    S : float64 (n,) or (1,)
        Surface-to-surface gap [R0]; length 1 means the same gap for every bridge.
    xi : float64 (n,) or (1,)
        Derjaguin radius factor Rc/R0, Rc = 2 R1 R2/(R1+R2); length 1 means uniform.
    conductance : float64 (m,) or (1,)
        Film conductance C_a of each bead (dimensionless, default 1); length 1 means uniform.
    bridges_per_bead : int32 (m,)
        n_a, the number of bridges on bead a.
    a_ptr, b_ptr : int32 (m+1,)
        Range pointers of the bridges by first / second bead.
    b_perm : int32 (n,)
        Bridge indices sorted by ``bead_b`` (stable).
    n_beads : int
    box : float64 (3,)
        Box lengths [R0] (informational; periodic images are already resolved).
    periodic : tuple of 3 bool
    """

    bead_a: np.ndarray
    bead_b: np.ndarray
    S: np.ndarray
    xi: np.ndarray
    conductance: np.ndarray
    bridges_per_bead: np.ndarray
    a_ptr: np.ndarray
    b_ptr: np.ndarray
    b_perm: np.ndarray
    n_beads: int
    box: np.ndarray
    periodic: tuple

    @property
    def n_bridges(self) -> int:
        """Number of bridges."""
        return int(self.bead_a.shape[0])

    def neighbour_counts(self) -> np.ndarray:
        """N_c of each bridge: number of other bridges sharing one of its beads, int32 (n,)."""
        n = self.bridges_per_bead
        return (n[self.bead_a] + n[self.bead_b] - 2).astype(np.int32)

    def degree(self) -> np.ndarray:
        """Conductance-weighted degree sum_j C_ij of each bridge, float64 (n,)."""
        n = self.bridges_per_bead.astype(np.float64)
        C = np.broadcast_to(self.conductance, (self.n_beads,))
        return C[self.bead_a] * (n[self.bead_a] - 1) + C[self.bead_b] * (n[self.bead_b] - 1)

    def mean_coordination(self) -> float:
        """<N_c>, the mean number of neighbour bridges per bridge (mean field model)."""
        return float(np.mean(self.neighbour_counts())) if self.n_bridges else 0.0

    def spectral_weight(self) -> np.ndarray:
        """w_i = sum of C_a n_a over the beads a of bridge i with n_a >= 2, float64 (n,).

        The transport operator is L = diag(w) - B^T C B (B the bead-bridge incidence
        of the beads with n_a >= 2; a bead with one bridge carries no flux), and
        B^T C B is positive semi-definite, so the spectral radius of L diag(k) is at
        most max_i w_i k_i for any k >= 0: the stiffness bound of the integrators.
        Tighter than Gershgorin's 2 max_i deg_i k_i (12 instead of 20 on the cubic
        lattice, where 12 C is the exact largest eigenvalue of L).
        """
        n = self.bridges_per_bead.astype(np.float64)
        C = np.broadcast_to(self.conductance, (self.n_beads,))
        cn = np.where(n >= 2, C * n, 0.0)
        return cn[self.bead_a] + cn[self.bead_b]

    def bond_list(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Explicit bonds (i, j, C_ij), i < j, of the bridge graph; O(sum n_a^2): for tests only.

        A pair of bridges sharing bead a gets C_a; a pair sharing both beads would
        get C_a + C_b (builders never create such pairs).
        """
        C = np.broadcast_to(self.conductance, (self.n_beads,))
        inc = np.concatenate([self.bead_a, self.bead_b])
        br = np.concatenate([np.arange(self.n_bridges), np.arange(self.n_bridges)])
        order = np.argsort(inc, kind="stable")
        inc, br = inc[order], br[order]
        ii, jj, cc = [], [], []
        starts = np.searchsorted(inc, np.arange(self.n_beads + 1))
        for a in range(self.n_beads):
            mem = br[starts[a]:starts[a + 1]]
            if mem.size < 2:
                continue
            p, q = np.triu_indices(mem.size, 1)
            i, j = mem[p], mem[q]
            ii.append(np.minimum(i, j))
            jj.append(np.maximum(i, j))
            cc.append(np.full(i.size, C[a]))
        if not ii:
            z = np.zeros(0, np.int64)
            return z, z, np.zeros(0)
        return np.concatenate(ii), np.concatenate(jj), np.concatenate(cc)

    def nbytes(self) -> int:
        """Memory held by the network arrays, bytes."""
        return sum(getattr(self, f).nbytes for f in (
            "bead_a", "bead_b", "S", "xi", "conductance", "bridges_per_bead",
            "a_ptr", "b_ptr", "b_perm"))


def _as_param(name: str, x, size: int, lo: float, hi: float) -> np.ndarray:
    """Per-item float64 parameter of length ``size`` or 1, validated in [lo, hi]."""
    arr = np.atleast_1d(np.asarray(x, dtype=np.float64))
    if arr.ndim != 1 or arr.size not in (1, size):
        raise DomainError(f"{name} has shape {arr.shape}; expected ({size},) or (1,)")
    if arr.size and not np.all(np.isfinite(arr)):
        raise DomainError(f"{name} contains NaN/inf; allowed range [{lo:g}, {hi:g}]")
    if arr.size:
        k = int(np.argmin(arr)) if arr.min() < lo else int(np.argmax(arr))
        check_range(f"{name}[{k}]", arr[k], lo, hi)
    return np.ascontiguousarray(arr)


def make_network(bead_a, bead_b, n_beads: int, *, S=0.0, xi=1.0, conductance=1.0,
                 box=(0.0, 0.0, 0.0), periodic=(False, False, False)) -> BridgeNetwork:
    """Build a :class:`BridgeNetwork` from an incidence list.

    Bridges are reordered by a stable sort on ``bead_a`` (an incidence already
    sorted by first bead keeps its order, so per-bridge data stay aligned).

    bead_a, bead_b : int (n,) bead indices in [0, n_beads), a != b per bridge.
    S [R0], xi [-]: per bridge (n,) or scalar; conductance: per bead (n_beads,) or scalar.
    """
    a = np.asarray(bead_a, dtype=np.int64).ravel()
    b = np.asarray(bead_b, dtype=np.int64).ravel()
    if a.shape != b.shape:
        raise DomainError(f"bead_a and bead_b differ in length ({a.size} vs {b.size})")
    n_beads = int(n_beads)
    if n_beads < 1 or n_beads > np.iinfo(np.int32).max:
        raise DomainError(f"n_beads = {n_beads} is outside the allowed range [1, 2^31-1]")
    if a.size > np.iinfo(np.int32).max:
        raise DomainError(f"n_bridges = {a.size} is outside the allowed range [0, 2^31-1]")
    if a.size:
        lo = min(a.min(), b.min())
        hi = max(a.max(), b.max())
        if lo < 0 or hi >= n_beads:
            raise DomainError(f"bead index {lo if lo < 0 else hi} is outside the allowed range [0, {n_beads - 1}]")
        same = np.flatnonzero(a == b)
        if same.size:
            raise DomainError(f"bridge {same[0]} joins bead {a[same[0]]} to itself")
    n = a.size
    S_arr = _as_param("S", S, n, 0.0, np.inf)
    xi_arr = _as_param("xi", xi, n, 0.0, np.inf)
    if xi_arr.size and xi_arr.min() <= 0.0:
        raise DomainError(f"xi = {xi_arr.min()!r} is outside the allowed range (0, inf)")
    C_arr = _as_param("conductance", conductance, n_beads, 0.0, np.inf)
    # Order bridges by first bead so its bead sum is a contiguous range.
    order = np.argsort(a, kind="stable")
    a, b = a[order], b[order]
    if S_arr.size == n and n > 1:
        S_arr = np.ascontiguousarray(S_arr[order])
    if xi_arr.size == n and n > 1:
        xi_arr = np.ascontiguousarray(xi_arr[order])
    counts_a = np.bincount(a, minlength=n_beads)
    counts_b = np.bincount(b, minlength=n_beads)
    a_ptr = np.zeros(n_beads + 1, np.int32)   # n < 2^31 is checked above
    a_ptr[1:] = np.cumsum(counts_a)
    b_ptr = np.zeros(n_beads + 1, np.int32)
    b_ptr[1:] = np.cumsum(counts_b)
    b_perm = np.argsort(b, kind="stable").astype(np.int32)
    return BridgeNetwork(
        bead_a=a.astype(np.int32), bead_b=b.astype(np.int32), S=S_arr, xi=xi_arr,
        conductance=C_arr, bridges_per_bead=(counts_a + counts_b).astype(np.int32),
        a_ptr=a_ptr, b_ptr=b_ptr, b_perm=b_perm, n_beads=n_beads,
        box=np.asarray(box, dtype=np.float64).reshape(3), periodic=tuple(bool(p) for p in periodic))


class CubicLattice:
    """Periodic simple cubic lattice of touching unit beads with *implicit* incidence (set-up B).

    Same interface as :class:`BridgeNetwork` (``n_bridges``, ``n_beads``, ``S``,
    ``xi``, ``conductance``, ``box``, ``periodic``, ``neighbour_counts()``,
    ``degree()``, ``mean_coordination()``, ``bond_list()``, ``nbytes()``), but no
    per-bridge index array is stored: bead c = (x L + y) L + z sits at
    2 (x, y, z) [R0], and bridge 3 c + k joins it to its +x/+y/+z (k = 0/1/2)
    neighbour, so the kernels compute both beads from the bridge index (the
    lattice kernels in ``backends.numba_kernels`` never touch an incidence array:
    at L = 200 the arrays would cost 16 of the ~60 bytes per bridge).

    The explicit incidence (``bead_a``, ``bead_b``, ``a_ptr``, ``b_ptr``,
    ``b_perm``, ``bridges_per_bead``) is built on first access, for the general
    kernels and the NumPy backend, and then counted by :meth:`nbytes`.
    """

    #: bridges per bead (every bead has 6 bonds) and neighbour bridges per bridge
    BRIDGES_PER_BEAD = 6
    N_C = 10

    def __init__(self, L: int, conductance=1.0):
        if int(L) != L or L < 3:
            raise DomainError(f"L = {L!r} is outside the allowed range [3, inf) (integer)")
        L = int(L)
        if 3 * L ** 3 > np.iinfo(np.int32).max:
            raise DomainError(f"L = {L} gives more than 2^31 bridges")
        self.L = L
        self.n_beads = L ** 3
        self.S = np.zeros(1)
        self.xi = np.ones(1)
        self.conductance = _as_param("conductance", conductance, self.n_beads, 0.0, np.inf)
        self.box = np.full(3, 2.0 * L)
        self.periodic = (True, True, True)
        self._explicit = None

    def __repr__(self) -> str:
        return f"CubicLattice(L={self.L}, n_bridges={self.n_bridges})"

    @property
    def n_bridges(self) -> int:
        """Number of bridges, 3 L^3."""
        return 3 * self.n_beads

    @property
    def lattice_L(self) -> int:
        """L, the beads per side (the kernels' switch to the implicit lattice layout)."""
        return self.L

    def explicit(self) -> BridgeNetwork:
        """The same network as an explicit :class:`BridgeNetwork` (built once, then cached)."""
        if self._explicit is None:
            L = self.L
            c = np.arange(L ** 3, dtype=np.int64)
            x, y, z = c // (L * L), (c // L) % L, c % L
            nbr = np.stack([((x + 1) % L) * L * L + y * L + z,
                            x * L * L + ((y + 1) % L) * L + z,
                            x * L * L + y * L + (z + 1) % L], axis=1)
            self._explicit = make_network(np.repeat(c, 3), nbr.ravel(), L ** 3, S=0.0, xi=1.0,
                                          conductance=self.conductance, box=self.box,
                                          periodic=self.periodic)
        return self._explicit

    bead_a = property(lambda self: self.explicit().bead_a, doc="int32 (n,), built on first use")
    bead_b = property(lambda self: self.explicit().bead_b, doc="int32 (n,), built on first use")
    a_ptr = property(lambda self: self.explicit().a_ptr, doc="int32 (m+1,), built on first use")
    b_ptr = property(lambda self: self.explicit().b_ptr, doc="int32 (m+1,), built on first use")
    b_perm = property(lambda self: self.explicit().b_perm, doc="int32 (n,), built on first use")
    bridges_per_bead = property(lambda self: self.explicit().bridges_per_bead,
                                doc="int32 (m,), built on first use")

    def neighbour_counts(self) -> np.ndarray:
        """N_c = 10 for every bridge, int32 (n,)."""
        return np.full(self.n_bridges, self.N_C, np.int32)

    def mean_coordination(self) -> float:
        """<N_c> = 10."""
        return float(self.N_C)

    def degree(self) -> np.ndarray:
        """Conductance-weighted degree C_a (n_a - 1) + C_b (n_b - 1) of each bridge, float64 (n,)."""
        if self.conductance.size == 1:
            return np.full(self.n_bridges, 2.0 * (self.BRIDGES_PER_BEAD - 1) * self.conductance[0])
        return self.explicit().degree()

    def spectral_weight(self) -> np.ndarray:
        """w_i = C_a n_a + C_b n_b (12 C), see :meth:`BridgeNetwork.spectral_weight`."""
        if self.conductance.size == 1:
            return np.full(self.n_bridges, 2.0 * self.BRIDGES_PER_BEAD * self.conductance[0])
        return self.explicit().spectral_weight()

    def bond_list(self):
        """Explicit bonds (tests only), see :meth:`BridgeNetwork.bond_list`."""
        return self.explicit().bond_list()

    def nbytes(self) -> int:
        """Memory held by the network arrays, bytes (the explicit incidence only once built)."""
        own = self.S.nbytes + self.xi.nbytes + self.conductance.nbytes
        return own + (0 if self._explicit is None else self._explicit.nbytes())


def cubic_lattice(L: int, *, conductance=1.0) -> CubicLattice:
    """Periodic simple cubic lattice of touching unit beads, L per side (set-up B).

    L^3 beads of radius 1 [R0] at integer multiples of 2; 3 L^3 bridges (one per
    lattice bond, S = 0, xi = 1); every bead carries 6 bridges, so every bridge
    has N_c = 10 neighbour bridges. Bridge 3 c + k joins bead c to its +x/+y/+z
    (k = 0/1/2) neighbour. L >= 3 (for L = 2 the two bonds between a pair of
    beads would share both beads). The incidence is implicit (:class:`CubicLattice`).
    """
    return CubicLattice(L, conductance=conductance)


def from_packing(centres, radii, box, *, periodic=(True, True, False), cutoff=None,
                 conductance=1.0) -> BridgeNetwork:
    """Bridges at contacts and at gaps below a cutoff in a packing of spheres (set-up A).

    centres : float (m, 3) bead centres [R0], inside [0, box) along periodic axes.
    radii : float (m,) bead radii [R0], > 0.
    box : float (3,) box lengths [R0] (used along periodic axes).
    cutoff : gap below which a bridge exists [R0]; a float, or a callable
        ``cutoff(xi) -> (k,)`` of the Derjaguin factor (e.g. a rupture distance);
        default 0 (contacts only). Overlapping beads (negative gap) get S = 0.
    Each bridge gets its own S and Derjaguin xi = (2 R1 R2/(R1+R2))/R0 (Willett et
    al., Langmuir 16, 9396 (2000)). Pairs are found with a cell list (O(m)).
    """
    X = np.asarray(centres, dtype=np.float64)
    R = np.asarray(radii, dtype=np.float64).ravel()
    box = np.asarray(box, dtype=np.float64).reshape(3)
    per = np.array([bool(p) for p in periodic])
    m = X.shape[0] if X.ndim == 2 else -1
    if X.ndim != 2 or X.shape[1] != 3:
        raise DomainError(f"centres has shape {X.shape}; expected (m, 3)")
    if R.size != m:
        raise DomainError(f"radii has {R.size} entries; expected {m} (one per centre)")
    if m == 0:
        raise DomainError("centres is empty; at least 1 bead is required")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(R))):
        raise DomainError("centres/radii contain NaN or inf")
    if R.min() <= 0:
        raise DomainError(f"radius {R.min()!r} is outside the allowed range (0, inf)")
    cut_max = 0.0
    if cutoff is None:
        cut_fn = None
    elif callable(cutoff):
        cut_fn = cutoff
        cut_max = float(np.max(cutoff(np.array([1.0, 2 * R.max()]))))  # xi <= 2 R_max
    else:
        cut_max = check_range("cutoff", cutoff, 0.0, np.inf)
        cut_fn = None
    reach = 2.0 * R.max() + cut_max
    for k in range(3):
        if per[k]:
            check_range(f"box[{k}]", box[k], 3.0 * reach, np.inf, unit="R0")
            if X[:, k].min() < 0 or X[:, k].max() >= box[k]:
                raise DomainError(f"centre coordinate {k} outside [0, {box[k]:g}) along a periodic axis")
    # Cell list: cells at least `reach` wide, so neighbours lie in the 27 adjacent cells.
    lo = np.where(per, 0.0, X.min(axis=0))
    ext = np.where(per, box, X.max(axis=0) - lo + 1e-12)
    nc = np.maximum(1, np.floor(ext / reach).astype(np.int64))
    nc = np.where(per, np.maximum(nc, 3), nc)  # >= 3 so periodic shifts never double count
    width = ext / nc
    cell = np.minimum((np.floor((X - lo) / width)).astype(np.int64), nc - 1)
    cid = (cell[:, 0] * nc[1] + cell[:, 1]) * nc[2] + cell[:, 2]
    order = np.argsort(cid, kind="stable")
    starts = np.searchsorted(cid[order], np.arange(nc.prod() + 1))
    ia, ib = [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                d = np.array([dx, dy, dz])
                nb = cell + d
                ok = np.ones(m, bool)
                for k in range(3):
                    if per[k]:
                        nb[:, k] %= nc[k]
                    else:
                        ok &= (nb[:, k] >= 0) & (nb[:, k] < nc[k])
                idx = np.flatnonzero(ok)
                nid = (nb[idx, 0] * nc[1] + nb[idx, 1]) * nc[2] + nb[idx, 2]
                cnt = starts[nid + 1] - starts[nid]
                src = np.repeat(idx, cnt)
                off = np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt)
                dst = order[np.repeat(starts[nid], cnt) + off]
                keep = src < dst
                ia.append(src[keep])
                ib.append(dst[keep])
    ia = np.concatenate(ia)
    ib = np.concatenate(ib)
    pair = np.unique(ia * m + ib)  # a pair may be seen from several shifts in tiny boxes
    ia, ib = pair // m, pair % m
    dX = X[ib] - X[ia]
    for k in range(3):
        if per[k]:
            dX[:, k] -= box[k] * np.round(dX[:, k] / box[k])
    gap = np.sqrt(np.einsum("ij,ij->i", dX, dX)) - R[ia] - R[ib]
    xi = 2.0 * R[ia] * R[ib] / (R[ia] + R[ib])
    lim = cut_fn(xi) if cut_fn is not None else np.full(xi.shape, cut_max)
    keep = gap <= lim
    ia, ib, gap, xi = ia[keep], ib[keep], np.maximum(gap[keep], 0.0), xi[keep]
    return make_network(ia, ib, m, S=gap, xi=xi, conductance=conductance, box=box,
                        periodic=tuple(per))
