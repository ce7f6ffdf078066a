"""Bridge networks: bridge-bead incidence as flat arrays (BridgeNetwork, make_network).

The builders live beside this module: :mod:`pendular.network.lattice` (set-up B)
and :mod:`pendular.network.packing` (bead packings, set-up A and imports).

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

__all__ = ["BridgeNetwork", "make_network"]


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


def __getattr__(name: str):
    # old import paths (pendular.network.core.cubic_lattice, ...) keep working; the builders
    # moved to network/lattice.py and network/packing.py, which import this module
    if name in ("CubicLattice", "cubic_lattice"):
        from pendular.network import lattice

        return getattr(lattice, name)
    if name in ("from_packing", "network_from_packing"):
        from pendular.network import packing

        return getattr(packing, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
