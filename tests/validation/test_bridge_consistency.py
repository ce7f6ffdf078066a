"""Self-consistency of the exact solver: an independent second method (first integral +
quadrature), pinned/sliding agreement, and convergence under tolerance refinement."""

import math

import numpy as np
import pytest

from pendular.bridge import profile as pr
from pendular.bridge import quadrature, scaling, solver

DEG = math.pi / 180.0

# (V, S, theta_deg): tiny and large, at contact and at a gap, necked (P < 0) and bulging (P > 0)
GRID = [(1e-10, 0.0, 7), (1e-10, 2e-4, 30), (1e-6, 0.0, 0), (1e-5, 0.0, 3), (1e-3, 0.05, 20),
        (1e-3, 0.1, 60), (0.005, 0.2, 45), (0.02, 0.2, 45), (0.1, 0.0, 60), (0.1, 0.3, 80),
        (0.3, 0.0, 85), (0.3, 0.5, 0), (0.3, 1.0, 45), (1.0, 0.0, 20)]


@pytest.mark.parametrize("V,S,theta_deg", GRID)
def test_second_method_quadrature(V, S, theta_deg):
    """Volume, filling angle, contact angle and force of the ODE shooting agree with the
    first-integral quadrature applied to the same (r0, P) to ~1e-9."""
    sol = solver.solve_sliding(V, S, theta_deg * DEG)
    q = quadrature.quadrature_bridge(sol.r_neck, sol.P, S)
    assert q.V == pytest.approx(V, rel=1e-9)
    assert q.beta == pytest.approx(sol.beta, abs=1e-9 * sol.beta + 1e-13)
    assert q.theta == pytest.approx(sol.theta, abs=1e-9)
    assert q.force_contact == pytest.approx(sol.force, rel=1e-9)


@pytest.mark.parametrize("V,S,theta_deg", GRID)
def test_pinned_and_sliding_agree(V, S, theta_deg):
    """solve_pinned(V, S, beta(V, S, theta)) returns theta and the same P (the two families meet)."""
    theta = theta_deg * DEG
    sl = solver.solve_sliding(V, S, theta)
    pn = solver.solve_pinned(V, S, sl.beta)
    assert pn.theta == pytest.approx(theta, abs=1e-9)
    assert pn.P == pytest.approx(sl.P, rel=1e-9)
    assert pn.r_neck == pytest.approx(sl.r_neck, rel=1e-9)


@pytest.mark.parametrize("V,S,theta_deg", [(1e-10, 0.0, 7), (1e-3, 0.05, 20), (0.02, 0.2, 45),
                                           (0.1, 0.3, 80), (0.3, 0.0, 85)])
def test_convergence_under_tolerance_refinement(V, S, theta_deg):
    """P converges as the ODE tolerance is tightened; at the default tolerance it is within
    1e-9 (relative) of the tightest solution, i.e. well inside the 1e-8 target."""
    theta = theta_deg * DEG
    tols = [1e-6, 1e-8, 1e-10, 1e-12, 1e-14]
    P = np.array([pr.sliding_nb(V, S, theta, -1.0, 0.0, t)[1] for t in tols])
    err = np.abs(P[:-1] - P[-1]) / abs(P[-1])
    assert err[-1] < 1e-11
    assert np.all(err[1:] <= err[:-1] * 1.5 + 1e-15)  # (noise floor aside) never worse when tighter
    P_default = solver.solve_sliding(V, S, theta).P
    assert abs(P_default - P[-1]) <= 1e-9 * abs(P[-1])


def test_derjaguin_scaling_is_exact_for_equal_beads():
    """For two beads of radius xi the scaled bridge is the unit bridge stretched by xi: check it
    against the ODE kernel shot directly at the stretched geometry (the ODE is scale-invariant
    only through R, so shoot the unit problem and compare the dimensionless groups)."""
    xi = 0.7
    V, S, theta = 0.004, 0.05, 30 * DEG
    sc = scaling.solve_sliding_scaled(V, S, theta, xi)
    unit = solver.solve_sliding(V / xi ** 3, S / xi, theta)
    assert sc.P * xi == pytest.approx(unit.P, rel=1e-14)
    assert sc.beta == unit.beta and sc.theta == unit.theta
    assert sc.r_neck == pytest.approx(xi * unit.r_neck, rel=1e-14)
    assert scaling.derjaguin_xi(0.7, 0.7) == pytest.approx(0.7)
    assert scaling.derjaguin_xi(1.0, 0.6) == pytest.approx(0.75)
    assert scaling.rupture_gap_exact_scaled(V, theta, xi) == pytest.approx(
        xi * solver.rupture_gap_exact(V / xi ** 3, theta), rel=1e-14)
    assert scaling.rupture_gap_willett_scaled(V, theta, xi) == pytest.approx(
        (1 + theta / 2) * V ** (1 / 3), rel=1e-14)  # Willett's S* is independent of xi
