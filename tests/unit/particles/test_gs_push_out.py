"""The target of an overlapping contact (``push_out``).

For S < 0 the non-penetration target is min(-S/dt, push_out): inf (the
default) pushes the overlap out within the step, 0 is Moreau's
velocity-level condition u_n >= 0. Checked: a bead overlapping the wall
against the closed-form single-contact solution for each case, open gaps
unaffected, the numba kernel against its NumPy twin and the slab kernel,
the complementarity of the result against the capped target, push_out =
inf equal bit for bit to the default call, and that a step with push_out =
0 leaves an overlap where it was.
"""

import math

import numpy as np
import pytest

from pendular.errors import DomainError
from pendular.particles.contacts import detect_contacts
from pendular.particles.deposit import random_deposit, random_radii
from pendular.particles.dynamics import Beads, Box, CDParams, CDSystem, step
from pendular.particles.gauss_seidel import (gs_solve_nb, gs_solve_numpy, gs_solve_slabs_serial_nb, normal_target,
                                             slab_order)

DT, MU, VW = 0.05, 0.4, -0.2


def _wall_bead(S, vz, fn, push_out):
    """One unit bead at gap S above a resting wall, falling at vz: returns (u_n, P_n)."""
    r = np.ones(1)
    b = Beads.at_rest(np.zeros((1, 3)), r)
    v = np.array([[0.0, 0.0, vz]])
    w = np.zeros((1, 3))
    P = np.zeros((1, 3))
    fn(np.array([-1]), np.array([0]), np.array([[0.0, 0.0, 1.0]]), np.array([S]), v, w, 1 / b.mass, r,
       1 / b.inertia, 0.0, DT, 0.3, 1e-12, 50, P, 1.0, 0.0, push_out)
    return float(v[0, 2]), float(P[0, 2])


@pytest.mark.parametrize("fn", [gs_solve_nb, gs_solve_numpy])
@pytest.mark.parametrize("push_out, expected", [(math.inf, 2e-3 / DT), (0.0, 0.0), (0.01, 0.01)])
def test_overlap_on_the_wall_is_pushed_out_at_the_capped_velocity(fn, push_out, expected):
    m = 4.0 / 3.0 * math.pi
    un, pn = _wall_bead(-2e-3, -0.1, fn, push_out)
    assert un == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert pn == pytest.approx(m * (expected + 0.1), rel=1e-12)


@pytest.mark.parametrize("push_out", [math.inf, 0.0, 0.01])
def test_open_gap_target_does_not_depend_on_push_out(push_out):
    # gap 1e-3 closing at 0.1 per t_g: the bead may close it (u_n = -S/dt = -0.02) but not more
    un, pn = _wall_bead(1e-3, -0.1, gs_solve_nb, push_out)
    assert un == pytest.approx(-1e-3 / DT, rel=1e-12)
    assert normal_target(1e-3, DT, push_out) == -1e-3 / DT


def _squeezed(seed, n=40, lx=6.0):
    rng = np.random.default_rng(seed)
    r = random_radii(n, 0.7, rng)
    x = random_deposit(r, lx, lx, rng, solid_fraction=0.3)
    x[:, 2] *= 0.55  # many contacts closing, some overlapping
    c = detect_contacts(x, r, lx, lx, 0.5, 0.0)
    return x, r, c, rng.normal(size=(n, 3)), rng.normal(size=(n, 3))


def _solve(fn, c, r, v, w, push_out, *extra, tol=1e-12, max_iter=100000):
    b = Beads.at_rest(np.zeros((r.size, 3)), r)
    v, w, P = v.copy(), w.copy(), np.zeros((c.i.size, 3))
    it, rel = fn(c.i, c.j, c.normal, c.gap, v, w, 1 / b.mass, r, 1 / b.inertia, VW, DT, MU, tol, max_iter, P,
                 *extra, 1.0, 0.0, push_out)
    return it, rel, v, w, P


def test_squeezed_bed_has_overlaps():
    _, _, c, _, _ = _squeezed(5)
    assert (c.gap < -1e-3).sum() >= 3


@pytest.mark.parametrize("push_out", [0.0, 0.05])
def test_push_out_numba_equals_numpy(push_out):
    _, r, c, v, w = _squeezed(5)
    a = _solve(gs_solve_nb, c, r, v, w, push_out, max_iter=7)
    b = _solve(gs_solve_numpy, c, r, v, w, push_out, max_iter=7)
    assert a[0] == b[0] == 7
    for k in (2, 3, 4):
        np.testing.assert_allclose(a[k], b[k], rtol=1e-9, atol=1e-11)


@pytest.mark.parametrize("push_out", [0.0, 0.05])
def test_converged_result_is_complementary_to_the_capped_target(push_out):
    _, r, c, v, w = _squeezed(7)
    _, rel, v1, w1, P = _solve(gs_solve_nb, c, r, v, w, push_out)
    assert rel <= 1e-12
    n = c.normal
    vi = np.where(c.i[:, None] >= 0, v1[c.i] + np.cross(w1[c.i], r[c.i][:, None] * n), [0, 0, VW])
    un = ((v1[c.j] + np.cross(w1[c.j], -r[c.j][:, None] * n) - vi) * n).sum(1)
    target = np.where(c.gap < 0, np.minimum(-c.gap / DT, push_out), -c.gap / DT)
    pn = (P * n).sum(1)
    assert (un >= target - 1e-9).all()
    assert np.abs(np.where(pn > 0, un - target, 0.0)).max() < 1e-9
    # the overlaps get at most push_out: where the cap binds the pair separates more slowly than -S/dt
    capped = (c.gap < 0) & (pn > 0) & (-c.gap / DT > push_out)
    assert capped.sum() >= 2
    assert (un[capped] < -c.gap[capped] / DT).all()


def test_infinite_push_out_is_the_default_call_bit_for_bit():
    _, r, c, v, w = _squeezed(9)
    b = Beads.at_rest(np.zeros((r.size, 3)), r)
    v0, w0, P0 = v.copy(), w.copy(), np.zeros((c.i.size, 3))
    it0, rel0 = gs_solve_nb(c.i, c.j, c.normal, c.gap, v0, w0, 1 / b.mass, r, 1 / b.inertia, VW, DT, MU, 1e-6,
                            100000, P0)
    it, rel, v1, w1, P1 = _solve(gs_solve_nb, c, r, v, w, math.inf, tol=1e-6)
    assert (it, rel) == (it0, rel0)
    assert np.array_equal(v0, v1) and np.array_equal(w0, w1) and np.array_equal(P0, P1)


def test_push_out_slab_kernel_is_the_serial_sweep_in_slab_order():
    x, r, c, v, w = _squeezed(3, n=300, lx=20.0)
    first = np.where(c.i >= 0, c.i, c.j)
    perm, bounds = slab_order(x[first, 0], 20.0, 2.0 * r.max() + 0.5)
    cp = type(c)(*(f[perm] for f in c))
    a = _solve(gs_solve_slabs_serial_nb, cp, r, v, w, 0.0, bounds, tol=1e-9)
    b = _solve(gs_solve_nb, cp, r, v, w, 0.0, tol=1e-9)
    assert a[0] == b[0]
    for k in (2, 3, 4):
        np.testing.assert_allclose(a[k], b[k], rtol=1e-12, atol=1e-14)


def test_zero_push_out_step_keeps_a_resting_overlap():
    # a bead resting on the wall with overlap 1e-3: push_out = 0 holds it there, the default lifts it out
    for push_out, z_end in ((0.0, 1.0 - 1e-3), (math.inf, 1.0)):
        sys = CDSystem(Beads.at_rest(np.array([[3.0, 3.0, 1.0 - 1e-3]]), np.ones(1)), Box(6.0, 6.0))
        step(sys, CDParams(dt=DT, tol=1e-12, push_out=push_out))
        assert sys.beads.x[0, 2] == pytest.approx(z_end, abs=1e-12)


def test_bad_push_out_is_one_line():
    with pytest.raises(DomainError, match="push_out = -0.1 R0/t_g is outside"):
        CDParams(push_out=-0.1)
