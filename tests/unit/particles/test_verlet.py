"""The Verlet pair list against fresh cell-list searches and brute force.

The list must give exactly the contacts of :func:`detect_contacts` (same set,
order and values) for any configuration reached by moving beads less than
the rebuild bound, including pairs across the periodic faces, and a time
stepping that uses it must reproduce the one that searches afresh each step.
"""

import numpy as np
import pytest

from pendular.errors import DomainError
from pendular.particles.contacts import VerletList, detect_contacts
from pendular.particles.deposit import random_deposit, random_radii
from pendular.particles.dynamics import Beads, Box, CDParams, CDSystem, WallMotion, step


def _same(a, b):
    for name in ("i", "j", "key"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_array_equal(a.normal, b.normal)
    np.testing.assert_array_equal(a.gap, b.gap)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_list_matches_brute_force_under_random_moves(seed):
    rng = np.random.default_rng(seed)
    L = 7.0
    n = 120
    r = rng.uniform(0.6, 1.0, n)
    x = np.column_stack([rng.uniform(0, L, n), rng.uniform(0, L, n), rng.uniform(0, 9.0, n)])
    vl = VerletList(0.4)
    crossed = 0
    for k in range(40):
        # random walks, wrapped into the box, some of them across the faces
        x += rng.normal(0.0, 0.04, x.shape)
        crossed += int(((x[:, 0] < 0) | (x[:, 0] >= L) | (x[:, 1] < 0) | (x[:, 1] >= L)).sum())
        x[:, 0] %= L
        x[:, 1] %= L
        cut = float(rng.uniform(0.0, 0.3))
        zw = float(rng.uniform(-0.2, 0.5))
        got, P = vl.contacts(x, r, L, L, cut, zw)
        ref = detect_contacts(x, r, L, L, cut, zw, method="numpy")
        ref_c = detect_contacts(x, r, L, L, cut, zw, method="cells")
        _same(got, ref_c)
        np.testing.assert_array_equal(got.key, ref.key)
        np.testing.assert_allclose(got.gap, ref.gap, rtol=0, atol=1e-12)
        assert P.shape == (got.i.size, 3)
        vl.store(np.full((got.i.size, 3), float(k)))
    assert vl.builds > 1 and vl.builds < 40  # it is reused, and rebuilt when the moves demand it
    assert crossed > 0
    # pairs across the periodic faces are among the contacts
    d = x[got.j[got.i >= 0]] - x[got.i[got.i >= 0]]
    assert (np.abs(d[:, :2]) > L / 2).any()


def test_warm_starts_follow_the_contacts_through_rebuilds():
    rng = np.random.default_rng(5)
    L = 7.0
    n = 100
    r = np.full(n, 0.9)
    x = np.column_stack([rng.uniform(0, L, n), rng.uniform(0, L, n), rng.uniform(0, 8.0, n)])
    vl = VerletList(0.1)
    prev = {}
    for k in range(30):
        x += rng.normal(0.0, 0.03, x.shape)
        x[:, :2] %= L
        c, P = vl.contacts(x, r, L, L, 0.2, 0.0)
        # each contact starts from what it got at the previous call, zero if it was not a contact then
        want = np.array([prev.get(int(kk), (0.0, 0.0, 0.0)) for kk in c.key]).reshape(-1, 3)
        np.testing.assert_array_equal(P, want)
        new = rng.normal(size=(c.i.size, 3))
        vl.store(new)
        prev = {int(kk): tuple(p) for kk, p in zip(c.key, new)}
    assert vl.builds > 2


def _shaken(neighbours, n_steps, seed=4):
    rng = np.random.default_rng(seed)
    r = random_radii(200, 0.8, rng)
    x = random_deposit(r, 8.0, 8.0, rng, solid_fraction=0.25)
    s = CDSystem(Beads.at_rest(x, r), Box(8.0, 8.0), WallMotion(0.3, 3.0))
    p = CDParams(dt=0.01, mu=0.3, tol=1e-4, max_iter=500, neighbours=neighbours)
    infos = [step(s, p) for _ in range(n_steps)]
    return s, infos


def test_stepping_with_the_list_reproduces_fresh_searches():
    sa, ia = _shaken("verlet", 300)
    sb, ib = _shaken("cells", 300)
    assert sa._verlet.builds < 150
    np.testing.assert_array_equal(sa.beads.x, sb.beads.x)
    np.testing.assert_array_equal(sa.beads.v, sb.beads.v)
    np.testing.assert_array_equal(sa.beads.w, sb.beads.w)
    assert [i.sweeps for i in ia] == [i.sweeps for i in ib]
    _same(ia[-1].contacts, ib[-1].contacts)
    np.testing.assert_array_equal(ia[-1].P, ib[-1].P)


def test_bad_skin_and_neighbours_are_rejected():
    with pytest.raises(DomainError, match="skin"):
        VerletList(-0.1)
    with pytest.raises(DomainError, match="neighbours"):
        CDParams(neighbours="octree")
    with pytest.raises(DomainError, match="skin"):
        CDParams(skin=11.0)


def test_common_translation_needs_no_rebuild():
    rng = np.random.default_rng(8)
    L = 7.0
    n = 120
    r = rng.uniform(0.6, 1.0, n)
    x = np.column_stack([rng.uniform(0, L, n), rng.uniform(0, L, n), rng.uniform(0, 9.0, n)])
    vl = VerletList(0.2)
    vl.contacts(x, r, L, L, 0.1, -1.0)
    for k in range(10):
        # the whole bed rides up and sideways, across the periodic faces, by far more than the skin
        x += np.array([0.3, -0.2, 1.3])  # in all less than half a box sideways
        x[:, :2] %= L
        got, _ = vl.contacts(x, r, L, L, 0.1, 1.3 * (k + 1) - 0.2)
        _same(got, detect_contacts(x, r, L, L, 0.1, 1.3 * (k + 1) - 0.2, method="cells"))
        vl.store(np.zeros((got.i.size, 3)))
    assert vl.builds == 1
    assert (got.i < 0).any()  # wall contacts are found afresh each call
