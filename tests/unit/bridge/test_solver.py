"""Unit tests of the exact bridge solver: shot kernel vs its SciPy twin, exact Jacobians,
input validation, status codes, warm starts, profile output."""

import math

import numpy as np
import pytest

from pendular.bridge import profile as pr
from pendular.bridge import solver
from pendular.errors import DomainError, NoSolutionError

DEG = math.pi / 180.0


def _shot(r0, P, S, event=0, target=0.0, tol=pr.TOL):
    res = np.empty(pr._R_N)
    pr.shoot(r0, P, S, tol, pr._length_scale(r0, P), max(r0 ** 3, 1e-300), res, event, target)
    return res


# (r0, P, S) of real bridges: tiny necked at contact, concave at a gap, bulging (P > 0)
SHOTS = [(0.05, -700.0, 0.0), (0.1443721, -2.25976, 0.2), (0.4911079, 0.2033194, 0.0),
         (0.0622047, 3.344648, 0.2), (0.33, 4.0, 0.0)]


@pytest.mark.parametrize("r0,P,S", SHOTS)
def test_shot_matches_scipy_twin(r0, P, S):
    """The numba DOP853 shot and scipy's solve_ivp (with its own event location) agree."""
    res = _shot(r0, P, S)
    assert res[pr._R_STATUS] == 0
    ref = pr.shoot_reference(r0, P, S, rtol=1e-12)
    assert res[pr._R_BETA] == pytest.approx(ref["beta"], rel=1e-9, abs=1e-12)
    assert res[pr._R_A] == pytest.approx(ref["a"], rel=1e-9, abs=1e-10)
    assert res[pr._R_V] == pytest.approx(ref["V"], rel=1e-9)
    # the first integral r cos a - P r^2/2 is conserved along the numerical profile
    assert abs(res[pr._R_DRIFT]) < 1e-10


# the tangent-angle event serves small contact angles (necked profiles) only
JAC_CASES = [(r0, P, S, 0) for (r0, P, S) in SHOTS] + [(r0, P, S, 1) for (r0, P, S) in SHOTS[:3]]


@pytest.mark.parametrize("r0,P,S,event", JAC_CASES)
def test_jacobian_matches_finite_differences(r0, P, S, event):
    """Variational equations + event sensitivity give the derivatives of (a + beta, beta, V, G)."""
    target = 0.0
    if event == 1:  # put the angle event just before the sphere contact of this profile
        base = _shot(r0, P, S)
        target = base[pr._R_A] + base[pr._R_BETA] - 1e-3
    res = _shot(r0, P, S, event, target, tol=1e-13)
    assert res[pr._R_STATUS] == 0
    x = [r0, P, S]
    for p in range(3):
        hstep = 1e-6 * (abs(x[p]) + (1.0 / r0 if p == 1 else r0))
        xp = list(x)
        xm = list(x)
        xp[p] += hstep
        xm[p] -= hstep
        rp = _shot(*xp, event=event, target=target, tol=1e-13)
        rm = _shot(*xm, event=event, target=target, tol=1e-13)
        for k_val, k_der in ((pr._R_BETA, pr._R_DBETA), (pr._R_V, pr._R_DV)):
            fd = (rp[k_val] - rm[k_val]) / (2 * hstep)
            assert res[k_der + p] == pytest.approx(fd, rel=2e-5, abs=1e-7 * (abs(fd) + abs(res[k_val]) / r0))
        fd_ang = ((rp[pr._R_A] + rp[pr._R_BETA]) - (rm[pr._R_A] + rm[pr._R_BETA])) / (2 * hstep)
        assert res[pr._R_DANG + p] == pytest.approx(fd_ang, rel=2e-5, abs=1e-7 / r0)
        if event == 1:
            fd_g = (rp[pr._R_G] - rm[pr._R_G]) / (2 * hstep)
            assert res[pr._R_DG + p] == pytest.approx(fd_g, rel=2e-5, abs=1e-9)


def test_stable_branch_determinant_positive_at_contact():
    """The branch criterion of the kernels: det d(F1, F2)/d(r0, P) > 0 at S = 0 over the domain."""
    for V in (1e-10, 1e-6, 1e-3, 0.05, 0.3):
        for theta in np.radians([0, 5, 19.9, 20.1, 45, 70, 85]):
            mode = pr._sliding_mode(theta)
            x = np.empty(3)
            res = np.empty(pr._R_N)
            assert pr._sliding_s0(V, theta, pr.TOL, x, res)
            assert pr._det_rp(mode, V, pr._length_scale(x[0], x[1]), res) > 0.0


def test_bad_input_raises_domain_error_naming_value():
    with pytest.raises(DomainError, match="V = -0.1"):
        solver.solve_sliding(-0.1, 0.0, 0.3)
    with pytest.raises(DomainError, match="V = 0"):
        solver.solve_sliding(0.0, 0.0, 0.3)
    with pytest.raises(DomainError, match=r"S = -0.01 R is outside the allowed range \[0, inf\)"):
        solver.solve_sliding(1e-3, -0.01, 0.3)
    with pytest.raises(DomainError, match="theta = -0.1 rad"):
        solver.solve_sliding(1e-3, 0.0, -0.1)
    with pytest.raises(DomainError, match="theta"):
        solver.solve_sliding(1e-3, 0.0, math.pi / 2)
    with pytest.raises(DomainError, match="theta"):
        solver.solve_sliding(1e-3, 0.0, float("nan"))
    with pytest.raises(DomainError, match="beta = 0"):
        solver.solve_pinned(1e-3, 0.0, 0.0)
    with pytest.raises(DomainError, match="beta = 1.6"):
        solver.solve_pinned(1e-3, 0.0, 1.6)
    assert not issubclass(NoSolutionError, TypeError) and issubclass(DomainError, ValueError)


def test_kernels_report_bad_input_as_status():
    assert pr.sliding_nb(-1.0, 0.0, 0.3)[0] == pr.BAD_INPUT
    assert pr.sliding_nb(1e-3, float("nan"), 0.3)[0] == pr.BAD_INPUT
    assert pr.pinned_nb(1e-3, 0.0, 2.0)[0] == pr.BAD_INPUT
    assert pr.rupture_nb(1e-3, -0.2)[0] == pr.BAD_INPUT


def test_beyond_rupture_raises_and_kernel_says_so():
    V, theta = 1e-3, 20 * DEG
    S_star = solver.rupture_gap_exact(V, theta)
    with pytest.raises(NoSolutionError, match="rupture"):
        solver.solve_sliding(V, 1.01 * S_star, theta)
    out = pr.sliding_nb(V, 1.01 * S_star, theta)
    assert out[0] == pr.BEYOND_RUPTURE
    assert np.all(np.isfinite(out))


def test_pinned_needing_negative_contact_angle_raises():
    # a contact line at 30 deg needs V ~ 0.064 for theta ~ 6 deg; a much smaller V would need theta < 0
    with pytest.raises(NoSolutionError):
        solver.solve_pinned(0.01, 0.0, 30 * DEG)


def test_warm_start_gives_the_cold_solution():
    V, S, theta = 0.02, 0.1, 32 * DEG
    cold = pr.sliding_nb(V, S, theta)
    warm = pr.sliding_nb(V, S, theta, cold[4] * 1.05, cold[1] * 0.9)
    assert cold[0] == 0 and warm[0] == 0
    assert warm[1] == pytest.approx(cold[1], rel=1e-10)
    assert warm[2] == pytest.approx(cold[2], rel=1e-10)
    # a guess on the unstable branch must not be returned: the kernel goes back to the stable one
    S_star, fold = solver.rupture_bridge(V, theta)
    S2 = 0.9 * S_star
    stable = pr.sliding_nb(V, S2, theta)
    from_bad = pr.sliding_nb(V, S2, theta, 0.7 * fold.r_neck, fold.P)
    assert from_bad[0] == 0
    assert from_bad[4] == pytest.approx(stable[4], rel=1e-9)


def test_solution_fields_are_consistent():
    sol = solver.solve_sliding(0.05, 0.1, 20 * DEG)
    assert sol.mode == "sliding" and sol.S == 0.1
    assert sol.V == pytest.approx(0.05, rel=1e-12)
    assert sol.force == pytest.approx(2 * math.pi * sol.r_neck - math.pi * sol.r_neck ** 2 * sol.P, rel=1e-14)
    with pytest.raises(Exception):
        sol.P = 1.0  # frozen


def test_profile_ends_on_the_spheres_and_is_symmetric():
    sol = solver.solve_sliding(0.02, 0.2, 45 * DEG)
    z, r = solver.profile(sol, n=200)
    assert z.shape == r.shape == (201,)
    zc = 1 + sol.S / 2
    for zi, ri in ((z[-1], r[-1]), (-z[0], r[0])):
        assert ri ** 2 + (zc - zi) ** 2 == pytest.approx(1.0, abs=1e-10)
        assert math.atan2(ri, zc - zi) == pytest.approx(sol.beta, abs=1e-10)
    np.testing.assert_allclose(z, -z[::-1], atol=1e-14)
    np.testing.assert_allclose(r, r[::-1], atol=1e-14)
    assert r[100] == pytest.approx(sol.r_neck, rel=1e-14)
    with pytest.raises(DomainError):
        solver.profile(sol, n=1)


def test_willett_formula():
    assert solver.rupture_gap_willett(1e-3, 0.0) == pytest.approx(0.1, rel=1e-14)
    assert solver.rupture_gap_willett(8e-3, 1.0) == pytest.approx(1.5 * 0.2, rel=1e-14)
    with pytest.raises(DomainError):
        solver.rupture_gap_willett(0.0, 0.1)


@pytest.mark.parametrize("V,S", [(1e-8, 0.0), (1e-3, 0.05), (0.1, 0.4)])
def test_continuous_across_the_event_switch(V, S):
    """Below THETA_SWITCH sliding shots use the tangent-angle event, above it the sphere event:
    both formulations give the same bridge and rupture gap at the switch."""
    th = pr.THETA_SWITCH
    below = pr.sliding_nb(V, S, th * (1 - 1e-13))
    at = pr.sliding_nb(V, S, th)
    assert below[0] == at[0] == 0
    assert below[1] == pytest.approx(at[1], rel=1e-11)
    assert below[2] == pytest.approx(at[2], rel=1e-11)
    assert pr.rupture_nb(V, th * (1 - 1e-13))[7] == pytest.approx(pr.rupture_nb(V, th)[7], rel=1e-11)
