"""Bridge networks of bead packings (set-up A beds, imported DEM packings).

A bridge sits at every pair of beads whose surface gap is at most a cutoff;
overlapping beads (soft DEM contacts, tiny Contact Dynamics penetrations) get
S = 0. Each bridge carries its own gap S [R0] and Derjaguin factor
xi = 2 r_i r_j / ((r_i + r_j) R0) (paper, appendix; Willett et al., Langmuir
16, 9396 (2000)). Pairs are found with ``scipy.spatial.cKDTree`` (periodic
axes: ``boxsize`` = box length; open axes: a box so large that no periodic
image comes near). Bridges are ordered by (bead_a, bead_b), bead_a < bead_b.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from pendular.errors import DomainError, check_range
from pendular.network.core import BridgeNetwork, make_network

if TYPE_CHECKING:  # pragma: no cover
    from pendular.io.packings import Packing

__all__ = ["from_packing", "network_from_packing", "candidate_pairs"]


def candidate_pairs(X: np.ndarray, box: np.ndarray, periodic, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """All pairs i < j (int64, sorted by (i, j)) whose minimum-image centre distance may be <= reach.

    X (m, 3) lies in [0, box) along periodic axes (checked by the callers);
    ``box[k] > 2 reach`` along periodic axes, so at most one image of a bead is
    within reach. The radius is widened by a relative 1e-9 so that rounding in
    the tree never drops a pair the caller's exact test would keep (the caller
    filters with its own distances).
    """
    from scipy.spatial import cKDTree

    per = np.array([bool(p) for p in periodic])
    lo = X.min(axis=0)
    span = X.max(axis=0) - lo
    boxsize = np.where(per, box, 2.0 * (span + reach) + 1.0)
    pos = np.where(per, X, X - lo + reach)
    # np.mod can round a tiny negative to the box length itself, which cKDTree refuses
    pos = np.where(pos >= boxsize, pos - boxsize, pos)
    tree = cKDTree(pos, boxsize=boxsize)
    pairs = tree.query_pairs(reach * (1.0 + 1e-9) + 1e-300, output_type="ndarray")
    if pairs.size == 0:
        z = np.zeros(0, np.int64)
        return z, z.copy()
    ia = np.minimum(pairs[:, 0], pairs[:, 1]).astype(np.int64)
    ib = np.maximum(pairs[:, 0], pairs[:, 1]).astype(np.int64)
    order = np.lexsort((ib, ia))
    return ia[order], ib[order]


def from_packing(centres, radii, box, *, periodic=(True, True, False), cutoff=None,
                 conductance=1.0) -> BridgeNetwork:
    """Bridges at contacts and at gaps below a cutoff in a packing of spheres (set-up A).

    centres : float (m, 3) bead centres [R0], inside [0, box) along periodic axes.
    radii : float (m,) bead radii [R0], > 0.
    box : float (3,) box lengths [R0] (used along periodic axes; each must exceed
        2 (2 r_max + cutoff) so that a pair is bridged through one image only).
    cutoff : gap below which a bridge exists [R0]; a float, or a callable
        ``cutoff(xi) -> (k,)`` of the Derjaguin factor (e.g. a rupture distance);
        default 0 (contacts only). Overlapping beads (negative gap) get S = 0.
    Each bridge gets its own S and Derjaguin xi = (2 R1 R2/(R1+R2))/R0. Bridges
    are sorted by (bead_a, bead_b) with bead_a < bead_b.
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
        # xi = 2 r1 r2/(r1 + r2) lies in [r_min, r_max]; 1 and 2 r_max as before (monotone cutoffs)
        probe = np.array([float(R.min()), float(R.max()), 1.0, 2.0 * float(R.max())])
        cut_max = float(np.max(cutoff(probe)))
        if not np.isfinite(cut_max):
            raise DomainError(f"cutoff(xi) returned {cut_max!r}; expected finite gaps [R0]")
        cut_max = max(cut_max, 0.0)
    else:
        cut_max = check_range("cutoff", cutoff, 0.0, np.inf)
        cut_fn = None
    reach = 2.0 * float(R.max()) + cut_max
    for k in range(3):
        if per[k]:
            check_range(f"box[{k}]", box[k], 2.0 * reach, np.inf, lo_open=True, unit="R0")
            if X[:, k].min() < 0 or X[:, k].max() >= box[k]:
                raise DomainError(f"centre coordinate {k} outside [0, {box[k]:g}) along a periodic axis")
    ia, ib = candidate_pairs(X, box, per, reach)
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
                        periodic=tuple(bool(p) for p in per))


def network_from_packing(packing: "Packing", *, bridge_gap: float = 0.0, conductance=1.0) -> BridgeNetwork:
    """The bridge network of a :class:`pendular.io.packings.Packing` (lengths in R0).

    A bridge at every pair of beads with surface gap <= ``bridge_gap`` [R0]
    (default 0: contacts only; overlaps accepted by the reader are contacts,
    S = 0), each with its own S and xi = 2 r_i r_j/(r_i + r_j) [R0]. Bridges are
    sorted by (bead_a, bead_b); bead indices are positions in the packing
    (``packing.ids`` maps them back to the file's ids). conductance: per bead
    (n_beads,) or scalar.
    """
    gap = check_range("bridge_gap", bridge_gap, 0.0, np.inf, unit="R0")
    return from_packing(packing.centres, packing.radii, packing.box, periodic=packing.periodic,
                        cutoff=gap, conductance=conductance)
