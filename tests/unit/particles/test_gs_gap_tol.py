"""The residual stopping test of the Gauss-Seidel solver (``gap_tol``).

With gap_tol > 0 the sweeps go on until the largest normal-velocity
residual of a sweep (complementarity |u_n + S/dt| where P_n > 0,
penetration where P_n = 0) times dt is at most gap_tol. Checked: the numba
kernel against its NumPy twin (same sweeps, same impulses), the residual of
the returned state recomputed from the velocities, and that gap_tol = 0 is
the L1 rule alone (the same sweeps and bits as a run that never looks at
the residual: a gap_tol far above any residual).
"""

import numpy as np
import pytest

from pendular.errors import DomainError
from pendular.particles.contacts import detect_contacts
from pendular.particles.deposit import random_deposit, random_radii
from pendular.particles.dynamics import Beads, CDParams
from pendular.particles.gauss_seidel import gs_solve_nb, gs_solve_numpy, gs_solve_slabs_serial_nb, slab_order

DT, MU, VW = 0.05, 0.4, -0.2


def _squeezed(seed, n=40, lx=6.0):
    rng = np.random.default_rng(seed)
    r = random_radii(n, 0.7, rng)
    x = random_deposit(r, lx, lx, rng, solid_fraction=0.3)
    x[:, 2] *= 0.6  # many contacts closing
    c = detect_contacts(x, r, lx, lx, 0.5, 0.0)
    return x, r, c, rng.normal(size=(n, 3)), rng.normal(size=(n, 3))


def _solve(fn, c, r, v, w, tol, max_iter, gap_tol, *extra):
    b = Beads.at_rest(np.zeros((r.size, 3)), r)
    v, w, P = v.copy(), w.copy(), np.zeros((c.i.size, 3))
    it, rel = fn(c.i, c.j, c.normal, c.gap, v, w, 1 / b.mass, r, 1 / b.inertia, VW, DT, MU, tol, max_iter, P,
                 *extra, 1.0, gap_tol)
    return it, rel, v, w, P


def _residual(c, r, v, w, P):
    """Largest normal-velocity residual of the end state, recomputed from v and w."""
    n = c.normal
    vi = np.where(c.i[:, None] >= 0, v[c.i] + np.cross(w[c.i], r[c.i][:, None] * n), [0, 0, VW])
    un = ((v[c.j] + np.cross(w[c.j], -r[c.j][:, None] * n) - vi) * n).sum(1) + c.gap / DT
    pn = (P * n).sum(1)
    return float(np.where(pn > 0, np.abs(un), np.maximum(0.0, -un)).max())


def test_gap_tol_numba_equals_numpy():
    _, r, c, v, w = _squeezed(5)
    a = _solve(gs_solve_nb, c, r, v, w, 1.0, 100000, 1e-6)
    b = _solve(gs_solve_numpy, c, r, v, w, 1.0, 100000, 1e-6)
    assert a[0] == b[0] > 3
    for k in (2, 3, 4):
        np.testing.assert_allclose(a[k], b[k], rtol=1e-9, atol=1e-11)


@pytest.mark.parametrize("gap_tol", [1e-5, 1e-8])
def test_gap_tol_bounds_the_residual_of_the_result(gap_tol):
    _, r, c, v, w = _squeezed(7)
    loose = _solve(gs_solve_nb, c, r, v, w, 1.0, 100000, 0.0)
    it, rel, v1, w1, P = _solve(gs_solve_nb, c, r, v, w, 1.0, 100000, gap_tol)
    assert it > loose[0]
    # the test judged each contact before its last update; the result's own residual is smaller still
    assert _residual(c, r, v1, w1, P) * DT <= gap_tol
    assert _residual(c, r, *loose[2:]) * DT > gap_tol


def test_zero_gap_tol_is_the_l1_rule_alone():
    _, r, c, v, w = _squeezed(9)
    a = _solve(gs_solve_nb, c, r, v, w, 1e-6, 100000, 0.0)
    b = _solve(gs_solve_nb, c, r, v, w, 1e-6, 100000, 1.0)  # 1 R0: never the binding test
    assert a[0] == b[0]
    for k in (2, 3, 4):
        assert np.array_equal(a[k], b[k])


def test_gap_tol_slab_kernel_is_the_serial_sweep_in_slab_order():
    x, r, c, v, w = _squeezed(3, n=300, lx=20.0)
    first = np.where(c.i >= 0, c.i, c.j)
    perm, bounds = slab_order(x[first, 0], 20.0, 2.0 * r.max() + 0.5)
    cp = type(c)(*(f[perm] for f in c))
    a = _solve(gs_solve_slabs_serial_nb, cp, r, v, w, 1.0, 100000, 1e-6, bounds)
    b = _solve(gs_solve_nb, cp, r, v, w, 1.0, 100000, 1e-6)
    assert a[0] == b[0]
    for k in (2, 3, 4):
        np.testing.assert_allclose(a[k], b[k], rtol=1e-12, atol=1e-14)


def test_bad_gap_tol_is_one_line():
    with pytest.raises(DomainError, match="gap_tol"):
        CDParams(gap_tol=-1e-3)
