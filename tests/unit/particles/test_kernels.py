"""Numba kernels of the particle code against their NumPy twins, on small cases."""

import numpy as np
import pytest

from pendular.errors import DomainError
from pendular.particles.contacts import detect_contacts
from pendular.particles.deposit import random_deposit, random_radii
from pendular.particles.dynamics import Beads
from pendular.particles.gauss_seidel import gs_solve_nb, gs_solve_numpy
from pendular.particles.liquid import Liquid, liquid_events_nb, liquid_events_numpy, willett_gap


def _dense_cloud(n, lx, seed):
    rng = np.random.default_rng(seed)
    r = random_radii(n, 0.7, rng)
    x = random_deposit(r, lx, lx, rng, solid_fraction=0.3)
    return x, r


@pytest.mark.parametrize("lx", [6.0, 9.0, 13.0])
def test_cell_list_matches_brute_force(lx):
    x, r = _dense_cloud(120, lx, 3)
    a = detect_contacts(x, r, lx, lx, 0.3, -0.1, method="cells")
    b = detect_contacts(x, r, lx, lx, 0.3, -0.1, method="numpy")
    assert a.key.size > 50  # the case has contacts to compare
    np.testing.assert_array_equal(a.key, b.key)
    np.testing.assert_allclose(a.gap, b.gap, atol=1e-13)
    np.testing.assert_allclose(a.normal, b.normal, atol=1e-13)
    assert (a.i < a.j).all()
    assert np.unique(a.key).size == a.key.size


def test_box_too_small_for_minimum_image():
    x = np.array([[0.5, 0.5, 2.0]])
    with pytest.raises(DomainError, match="box lx"):
        detect_contacts(x, np.array([1.0]), 3.0, 10.0, 0.1, 0.0)


def test_gauss_seidel_numba_equals_numpy():
    x, r = _dense_cloud(40, 6.0, 5)
    # squeeze the cloud so many contacts are closing
    x[:, 2] *= 0.6
    c = detect_contacts(x, r, 6.0, 6.0, 0.5, 0.0)
    b = Beads.at_rest(x, r)
    rng = np.random.default_rng(1)
    v0 = rng.normal(size=(r.size, 3))
    w0 = rng.normal(size=(r.size, 3))
    res = []
    for fn in (gs_solve_nb, gs_solve_numpy):
        v, w, P = v0.copy(), w0.copy(), np.zeros((c.i.size, 3))
        it, rel = fn(c.i, c.j, c.normal, c.gap, v, w, 1 / b.mass, r, 1 / b.inertia, 0.3, 0.05, 0.4,
                     1e-12, 5, P)
        res.append((it, rel, v, w, P))
    assert res[0][0] == res[1][0] == 5
    assert np.abs(res[0][4]).sum() > 0
    for k in (1, 2, 3, 4):
        np.testing.assert_allclose(res[0][k], res[1][k], rtol=1e-10, atol=1e-12)


def test_gauss_seidel_solution_satisfies_contact_laws():
    x, r = _dense_cloud(40, 6.0, 7)
    x[:, 2] *= 0.6
    c = detect_contacts(x, r, 6.0, 6.0, 0.5, 0.0)
    b = Beads.at_rest(x, r)
    rng = np.random.default_rng(2)
    v, w = rng.normal(size=(r.size, 3)), rng.normal(size=(r.size, 3))
    P = np.zeros((c.i.size, 3))
    dt, mu, vw = 0.05, 0.4, -0.2
    it, rel = gs_solve_nb(c.i, c.j, c.normal, c.gap, v, w, 1 / b.mass, r, 1 / b.inertia, vw, dt, mu,
                          1e-12, 20000, P)
    assert rel <= 1e-12
    n = c.normal
    vi = np.where(c.i[:, None] >= 0, v[c.i] + np.cross(w[c.i], r[c.i][:, None] * n), [0, 0, vw])
    u = v[c.j] + np.cross(w[c.j], -r[c.j][:, None] * n) - vi
    un = (u * n).sum(1)
    pn = (P * n).sum(1)
    pt = P - pn[:, None] * n
    ut = u - un[:, None] * n
    target = -c.gap / dt
    assert (pn >= 0).all() and (pn > 0).sum() > 10
    uscale = np.abs(u).max() + np.abs(target).max()
    assert (un >= target - 1e-9 * uscale).all()
    # complementarity, relative to the scales of impulse and velocity
    assert np.abs(pn * (un - target)).max() <= 1e-9 * pn.max() * uscale
    ptn, utn = np.linalg.norm(pt, axis=1), np.linalg.norm(ut, axis=1)
    assert (ptn <= mu * pn * (1 + 1e-9) + 1e-14).all()
    slide = utn > 1e-7
    # sliding contacts: friction at the Coulomb limit, opposite to the slip
    np.testing.assert_allclose(ptn[slide], mu * pn[slide], rtol=1e-6)
    cosang = (pt[slide] * ut[slide]).sum(1) / (ptn[slide] * utn[slide] + 1e-300)
    assert (cosang[pn[slide] > 0] < -0.999999).all()


def _bridge_case(seed, nb=30, n=25):
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.8, 1.0, n)
    x = rng.uniform(0, 5, size=(n, 3))
    pairs = set()
    while len(pairs) < nb:
        a, b = sorted(rng.choice(n, 2, replace=False))
        pairs.add((int(a), int(b)))
    pairs = sorted(pairs)
    cap = 200
    bi, bj, bV = np.zeros(cap, np.int64), np.zeros(cap, np.int64), np.zeros(cap)
    bi[:nb] = [p[0] for p in pairs]
    bj[:nb] = [p[1] for p in pairs]
    bV[:nb] = rng.exponential(0.05, nb)
    film = np.zeros(n)
    film[rng.choice(n, 4, replace=False)] = 0.01
    new = [(a, b) for a in range(n) for b in range(a + 1, n) if (a, b) not in set(pairs)][:12]
    return x, r, bi, bj, bV, nb, film, np.array([p[0] for p in new]), np.array([p[1] for p in new])


def test_liquid_events_numba_equals_numpy_and_conserve():
    x, r, bi, bj, bV, nb, film, ni, nj = _bridge_case(4)
    total0 = bV[:nb].sum() + film.sum()
    out = []
    for fn in (liquid_events_nb, liquid_events_numpy):
        a = [bi.copy(), bj.copy(), bV.copy(), film.copy()]
        m, nf, nr = fn(x, r, 5.0, 5.0, a[0], a[1], a[2], nb, a[3], ni, nj, 0.5, 1e-3)
        out.append((m, nf, nr, a))
    assert out[0][:3] == out[1][:3]
    m, nf, nr, a = out[0]
    assert nr > 0 and nf == ni.size  # the case has ruptures (random positions) and formations
    np.testing.assert_array_equal(out[0][3][0][:m], out[1][3][0][:m])
    np.testing.assert_allclose(out[0][3][2][:m], out[1][3][2][:m], rtol=1e-14)
    np.testing.assert_allclose(out[0][3][3], out[1][3][3], rtol=1e-14)
    total1 = a[2][:m].sum() + a[3].sum()
    assert abs(total1 - total0) <= 1e-15 * 50 * total0
    assert (a[2][:m] > 0).all()


def test_rupture_splits_equally_and_film_goes_to_next_bridge():
    # beads 0-1 bridged far apart (ruptures); bead 1 has another bridge 1-2, bead 0 none
    x = np.array([[0, 0, 0], [3.0, 0, 0], [5.0, 0, 0], [0, 2.0, 0]], float)
    r = np.ones(4)
    bi, bj, bV = np.zeros(8, np.int64), np.zeros(8, np.int64), np.zeros(8)
    bi[:2], bj[:2], bV[:2] = [0, 1], [1, 2], [0.02, 0.01]
    film = np.zeros(4)
    assert 1.0 > willett_gap(0.02, 0.5)  # the gap 1.0 exceeds S* for V = 0.02
    m, nf, nr = liquid_events_nb(x, r, 100.0, 100.0, bi, bj, bV, 2, film, np.zeros(0, np.int64),
                                 np.zeros(0, np.int64), 0.5, 1e-4)
    assert (m, nf, nr) == (1, 0, 1)
    assert film[0] == 0.01 and bV[0] == 0.01 + 0.01  # half to the film, half to bridge 1-2
    # bead 0 touches bead 3: the new bridge takes the whole film (> v_new)
    m, nf, nr = liquid_events_nb(x, r, 100.0, 100.0, bi, bj, bV, m, film, np.array([0]), np.array([3]),
                                 0.5, 1e-4)
    assert (m, nf, nr) == (2, 1, 0)
    assert bV[1] == 0.01 and film[0] == 0.0


def test_new_bridge_takes_minimum_volume_from_neighbours():
    x = np.array([[0, 0, 0], [2.0, 0, 0], [4.0, 0, 0], [0, 2.0, 0]], float)
    r = np.ones(4)
    bi, bj, bV = np.zeros(8, np.int64), np.zeros(8, np.int64), np.zeros(8)
    bi[:2], bj[:2], bV[:2] = [0, 1], [1, 2], [0.03, 0.01]
    film = np.zeros(4)
    m, nf, nr = liquid_events_nb(x, r, 100.0, 100.0, bi, bj, bV, 2, film, np.array([0]), np.array([3]),
                                 0.5, 1e-3)
    # donors: only bridge 0-1 touches bead 0 or 3; it gives 1e-3 (xi = 1)
    assert (m, nf, nr) == (3, 1, 0)
    assert bV[2] == pytest.approx(1e-3, rel=1e-14)
    assert bV[0] == pytest.approx(0.029, rel=1e-14) and bV[1] == 0.01


def test_dry_contact_forms_no_bridge():
    x = np.array([[0, 0, 0], [2.0, 0, 0]], float)
    liq = Liquid.evenly(2, np.zeros(0, np.int64), np.zeros(0, np.int64), 1.0, 0.5)
    liq.film[:] = 0.0
    liq.total = 0.0
    liq.update(x, np.ones(2), 10.0, 10.0, np.array([0]), np.array([1]))
    assert liq.nb == 0


def test_liquid_rejects_bad_inputs():
    with pytest.raises(DomainError, match="theta_a"):
        Liquid.evenly(2, np.array([0]), np.array([1]), 1.0, 2.0)
    with pytest.raises(DomainError, match="liquid volume"):
        Liquid.evenly(2, np.array([0]), np.array([1]), 0.0, 0.5)


def test_willett_rupture_gap_derjaguin_form():
    # S* = xi (1 + theta/2) (V/xi^3)^(1/3): for Willett's form xi cancels
    V, th = 0.013, 0.4
    assert willett_gap(V, th, 0.7) == pytest.approx((1 + th / 2) * V ** (1 / 3), rel=1e-14)
    try:
        from pendular.bridge.scaling import derjaguin_xi, rupture_gap_willett_scaled
        from pendular.bridge.solver import rupture_gap_willett
    except ImportError:
        pytest.skip("pendular.bridge not available yet")
    assert willett_gap(V, th) == pytest.approx(float(rupture_gap_willett(V, th)), rel=1e-12)
    xi = derjaguin_xi(0.8, 1.0)
    assert willett_gap(V, th, xi) == pytest.approx(rupture_gap_willett_scaled(V, th, xi), rel=1e-12)


def test_random_deposit_has_no_overlaps_and_radii_in_range():
    from pendular.io.packings import check_packing

    rng = np.random.default_rng(11)
    r = random_radii(500, 0.8, rng)
    assert r.min() >= 0.8 and r.max() <= 1.0 and r.std() > 0.03
    x = random_deposit(r, 9.0, 9.0, rng, solid_fraction=0.25)
    assert (x[:, 2] - r >= 0).all() and (x[:, :2] >= 0).all() and (x[:, :2] < 9.0).all()
    check_packing(x, r, np.array([9.0, 9.0, 1e3]), (True, True, False), max_overlap=0.0)
    with pytest.raises(DomainError, match="r_pol"):
        random_radii(5, 0.0, rng)
