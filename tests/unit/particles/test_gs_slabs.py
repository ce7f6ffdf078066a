"""The slab-parallel Gauss-Seidel sweep: a reordering of the serial sweep, not an approximation.

Checks that slabs of the same parity never share a bead (so sweeping them at
once is the serial sweep in slab order), that the parallel kernel gives the
serial kernel's bits in that order, that its solution satisfies the contact
laws, and that a bed settled with it carries its weight on the wall.
"""

import math

import numpy as np
import pytest

from pendular.particles.contacts import detect_contacts
from pendular.particles.deposit import random_deposit, random_radii
from pendular.particles.dynamics import Beads, Box, CDParams, CDSystem
from pendular.particles.gauss_seidel import gs_solve_nb, gs_solve_slabs_nb, gs_solve_slabs_serial_nb, slab_order
from pendular.particles.prepare import settle

L = 20.0
ALERT = 0.5


def _squeezed(seed, n=300):
    rng = np.random.default_rng(seed)
    r = random_radii(n, 0.7, rng)
    x = random_deposit(r, L, L, rng, solid_fraction=0.3)
    x[:, 2] *= 0.6  # many contacts closing
    c = detect_contacts(x, r, L, L, ALERT, 0.0)
    v = rng.normal(size=(n, 3))
    w = rng.normal(size=(n, 3))
    return x, r, c, v, w


def _order(x, r, c):
    first = np.where(c.i >= 0, c.i, c.j)
    return slab_order(x[first, 0], L, 2.0 * r.max() + ALERT)


@pytest.mark.parametrize("seed", [0, 1])
def test_same_parity_slabs_share_no_bead(seed):
    x, r, c, _, _ = _squeezed(seed)
    perm, bounds = _order(x, r, c)
    nslab = bounds.size - 1
    assert nslab >= 4 and nslab % 2 == 0
    assert bounds[0] == 0 and bounds[-1] == c.i.size and (np.diff(bounds) > 0).all()
    np.testing.assert_array_equal(np.sort(perm), np.arange(c.i.size))
    beads = []
    for s in range(nslab):
        k = perm[bounds[s]:bounds[s + 1]]
        beads.append(set(c.j[k]) | set(c.i[k][c.i[k] >= 0]))
    neven = nslab // 2
    # ranks 0..neven-1 are the even slabs, the rest the odd ones
    for group in (range(neven), range(neven, nslab)):
        for a in group:
            for b in group:
                if a < b:
                    assert not beads[a] & beads[b], (a, b)
    # the pairs across the periodic face x = 0 = L are among them
    pair = c.i >= 0
    assert (np.abs(x[c.j[pair], 0] - x[c.i[pair], 0]) > L / 2).any()


def test_narrow_box_keeps_the_key_order():
    assert slab_order(np.array([0.5, 3.0]), 15.0, 2.1) is None
    assert slab_order(np.array([0.5, 3.0]), 17.0, 2.1) is not None


def _solve(fn, c, perm, r, v, w, tol, max_iter, *extra):
    b = Beads.at_rest(np.zeros((r.size, 3)), r)
    v, w = v.copy(), w.copy()
    P = np.zeros((c.i.size, 3))
    it, rel = fn(c.i[perm], c.j[perm], c.normal[perm], c.gap[perm], v, w, 1 / b.mass, r, 1 / b.inertia, -0.2,
                 0.05, 0.4, tol, max_iter, P, *extra)
    return it, rel, v, w, P


def test_parallel_sweep_is_the_serial_sweep_in_slab_order():
    x, r, c, v, w = _squeezed(3)
    perm, bounds = _order(x, r, c)
    a = _solve(gs_solve_slabs_nb, c, perm, r, v, w, 1e-14, 7, bounds)
    b = _solve(gs_solve_nb, c, perm, r, v, w, 1e-14, 7)
    assert a[0] == b[0] == 7
    assert np.abs(a[4]).sum() > 0
    for k in (2, 3, 4):
        np.testing.assert_array_equal(a[k], b[k])


def test_parallel_solution_satisfies_contact_laws():
    x, r, c, v, w = _squeezed(4)
    perm, bounds = _order(x, r, c)
    dt, mu, vw = 0.05, 0.4, -0.2
    it, rel, v, w, P = _solve(gs_solve_slabs_nb, c, perm, r, v, w, 1e-12, 20000, bounds)
    assert rel <= 1e-12
    ci, cj, n, gap = c.i[perm], c.j[perm], c.normal[perm], c.gap[perm]
    vi = np.where(ci[:, None] >= 0, v[ci] + np.cross(w[ci], r[ci][:, None] * n), [0, 0, vw])
    u = v[cj] + np.cross(w[cj], -r[cj][:, None] * n) - vi
    un = (u * n).sum(1)
    pn = (P * n).sum(1)
    pt = P - pn[:, None] * n
    target = -gap / dt
    assert (pn >= 0).all() and (pn > 0).sum() > 50
    uscale = np.abs(u).max() + np.abs(target).max()
    assert (un >= target - 1e-9 * uscale).all()
    assert np.abs(pn * (un - target)).max() <= 1e-9 * pn.max() * uscale
    assert (np.linalg.norm(pt, axis=1) <= mu * pn * (1 + 1e-9) + 1e-14).all()


def test_bed_settled_with_slabs_rests_its_weight_on_the_wall():
    rng = np.random.default_rng(6)
    r = random_radii(300, 0.8, rng)
    x = random_deposit(r, 18.0, 18.0, rng, solid_fraction=0.2)
    s = CDSystem(Beads.at_rest(x, r), Box(18.0, 18.0), wall_on=False)
    p = CDParams(dt=0.02, mu=0.3, tol=1e-4, max_iter=2000, ordering="slabs")
    first = np.arange(r.size)
    assert slab_order(x[first, 0], 18.0, 2.0 * r.max() + p.alert) is not None  # the slab path is taken
    info, ok = settle(s, p, 1e-7, 60.0)
    assert ok
    c = info.contacts
    pn_wall = (info.P * c.normal).sum(1)[c.i < 0].sum()
    weight = float((4.0 / 3.0 * math.pi * r ** 3).sum())
    # at rest the wall carries the whole weight over a step: sum Pn = M g dt (to the GS tolerance)
    assert pn_wall == pytest.approx(weight * p.dt, rel=1e-3)
    assert -c.gap.min() < 1e-3


def test_threaded_and_unthreaded_slab_kernels_agree_bitwise():
    x, r, c, v, w = _squeezed(5)
    perm, bounds = _order(x, r, c)
    a = _solve(gs_solve_slabs_nb, c, perm, r, v, w, 1e-6, 500, bounds)
    b = _solve(gs_solve_slabs_serial_nb, c, perm, r, v, w, 1e-6, 500, bounds)
    assert a[0] == b[0] and a[1] == b[1] and 1 < a[0] < 500
    for k in (2, 3, 4):
        np.testing.assert_array_equal(a[k], b[k])
