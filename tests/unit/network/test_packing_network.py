"""network/packing.py: the cKDTree neighbour search against the old cell list, network_from_packing."""

import time

import numpy as np
import pytest

from pendular.errors import DomainError, check_range
from pendular.network import BridgeNetwork, from_packing, make_network, network_from_packing


# The cell-list builder as it was before the cKDTree (network/core.py at c3cdc0d), kept verbatim
# as the reference: the new search must give the same bridges, order, S and xi bit for bit.
def _old_from_packing(centres, radii, box, *, periodic=(True, True, False), cutoff=None,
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


def _same(new, ref):
    assert np.array_equal(new.bead_a, ref.bead_a)
    assert np.array_equal(new.bead_b, ref.bead_b)
    assert np.array_equal(new.S, ref.S)
    assert np.array_equal(new.xi, ref.xi)
    assert np.array_equal(new.a_ptr, ref.a_ptr) and np.array_equal(new.b_perm, ref.b_perm)


def _dense(rng, n, box, rmin=0.85):
    # a jittered simple cubic arrangement (many contacts and near contacts, some overlaps)
    g = [np.arange(0.0, box[k] - 1.0, 1.9) + 1.0 for k in range(3)]
    X = np.stack(np.meshgrid(*g, indexing="ij"), -1).reshape(-1, 3)[:n]
    X = X + rng.normal(0, 0.05, X.shape)
    return X, rng.uniform(rmin, 1.0, len(X))


@pytest.mark.parametrize("case", range(6))
def test_ckdtree_search_equals_the_old_cell_list(case):
    rng = np.random.default_rng(100 + case)
    per = [(True, True, False), (True, True, True), (False, False, False), (True, False, True),
           (True, True, False), (False, True, False)][case]
    box = np.array([14.0, 12.0, 16.0])
    X, R = _dense(rng, 600, box)
    for k in range(3):
        if per[k]:
            X[:, k] = np.mod(X[:, k], box[k])
    for cut in (0.0, 0.05, 0.3, lambda xi: 0.2 * xi):
        new = from_packing(X, R, box, periodic=per, cutoff=cut)
        ref = _old_from_packing(X, R, box, periodic=per, cutoff=cut)
        assert new.n_bridges > 100
        _same(new, ref)
        # order: sorted by (bead_a, bead_b), bead_a < bead_b
        key = new.bead_a.astype(np.int64) * new.n_beads + new.bead_b
        assert np.all(np.diff(key) > 0) and np.all(new.bead_a < new.bead_b)


def test_ckdtree_random_loose_packing_equals_the_old_cell_list():
    rng = np.random.default_rng(7)
    box = np.array([12.0, 12.0, 9.0])
    X = rng.random((300, 3)) * box
    R = rng.uniform(0.8, 1.0, 300)
    _same(from_packing(X, R, box, cutoff=0.15), _old_from_packing(X, R, box, cutoff=0.15))


def test_pairs_across_the_periodic_boundary_and_overlaps():
    # bead 0 at x = 0.2 and bead 1 at x = 9.0 touch through the x boundary (box 10): gap -0.2 -> S = 0
    X = np.array([[0.2, 5.0, 1.0], [9.0, 5.0, 1.0], [5.0, 5.0, 1.0]])
    R = np.ones(3)
    net = from_packing(X, R, (10.0, 10.0, 10.0), periodic=(True, True, False))
    assert list(zip(net.bead_a.tolist(), net.bead_b.tolist())) == [(0, 1)]
    assert net.S[0] == 0.0 and net.xi[0] == 1.0
    # not periodic in x: no bridge
    net = from_packing(X, R, (10.0, 10.0, 10.0), periodic=(False, True, False))
    assert net.n_bridges == 0


def test_network_from_packing_gap_and_xi_in_R0():
    from pendular.io.packings import Packing

    X = np.array([[1.0, 1.0, 1.0], [2.75, 1.0, 1.0], [5.0, 1.0, 1.0]])
    R = np.array([1.0, 0.8, 1.0])
    p = Packing(X, R, np.array([20.0, 20.0, 20.0]), (False, False, False))
    net = network_from_packing(p)
    assert net.n_bridges == 1 and net.S[0] == 0.0  # overlap 0.05: a contact, S = 0
    X[1, 0] = 2.79                                 # overlap 0.01
    p = Packing(X, R, np.array([20.0, 20.0, 20.0]), (False, False, False))
    net = network_from_packing(p)
    assert [(int(a), int(b)) for a, b in zip(net.bead_a, net.bead_b)] == [(0, 1)]
    assert net.S[0] == 0.0
    assert net.xi[0] == pytest.approx(2 * 0.8 / 1.8, rel=1e-15)
    net = network_from_packing(p, bridge_gap=0.5)   # gap 1->2: 5 - 2.79 - 1.8 = 0.41
    assert net.n_bridges == 2 and net.S[1] == pytest.approx(0.41)
    net = network_from_packing(p, bridge_gap=0.4)
    assert net.n_bridges == 1
    with pytest.raises(DomainError, match="bridge_gap"):
        network_from_packing(p, bridge_gap=-0.1)


def test_periodic_box_too_small_for_the_search_is_refused():
    X = np.array([[1.0, 1.0, 1.0], [3.0, 1.0, 1.0]])
    with pytest.raises(DomainError, match="box"):
        from_packing(X, np.ones(2), (3.9, 10.0, 10.0), periodic=(True, True, False))


def test_ckdtree_is_not_slower_than_the_cell_list():
    rng = np.random.default_rng(1)
    box = np.array([30.0, 30.0, 30.0])
    X, R = _dense(rng, 3375, box)
    X[:, :2] = np.mod(X[:, :2], 30.0)
    t0 = time.perf_counter()
    new = from_packing(X, R, box, cutoff=0.1)
    t1 = time.perf_counter()
    ref = _old_from_packing(X, R, box, cutoff=0.1)
    t2 = time.perf_counter()
    _same(new, ref)
    assert t1 - t0 < 5 * (t2 - t1) + 0.5      # lenient: a loaded test machine
