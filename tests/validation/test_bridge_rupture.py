"""Exact rupture gap of the constant-volume sliding bridge, and Willett's approximation."""

import math

import numpy as np
import pytest

from pendular.bridge import profile as pr
from pendular.bridge import solver
from pendular.errors import NoSolutionError

DEG = math.pi / 180.0
CASES = [(1e-10, 0), (1e-6, 20), (1e-3, 7), (1e-3, 45), (0.02, 32), (0.1, 70), (0.3, 10), (0.05, 80)]


@pytest.mark.parametrize("V,theta_deg", CASES)
def test_solution_exists_just_below_and_not_above(V, theta_deg):
    theta = theta_deg * DEG
    S_star, fold = solver.rupture_gap_exact(V, theta), solver.rupture_bridge(V, theta)[1]
    below = solver.solve_sliding(V, S_star * (1 - 1e-6), theta)
    assert below.V == pytest.approx(V, rel=1e-12)
    # the stable branch meets the fold bridge continuously
    assert below.r_neck == pytest.approx(fold.r_neck, rel=1e-2)
    with pytest.raises(NoSolutionError, match="rupture"):
        solver.solve_sliding(V, S_star * (1 + 1e-6), theta)


@pytest.mark.parametrize("V,theta_deg", CASES[:6])
def test_rupture_is_a_fold_of_the_family(V, theta_deg):
    """At S* the Jacobian d(angle, volume)/d(r0, P) is singular, and S is stationary along the
    constant-(V, theta) family there: the two solutions near S* (stable, unstable) merge."""
    theta = theta_deg * DEG
    S_star, fold = solver.rupture_bridge(V, theta)
    mode = pr._sliding_mode(theta)
    ev, target = pr._event_of(mode, theta)
    res = np.empty(pr._R_N)
    Ls = pr._length_scale(fold.r_neck, fold.P)
    pr.shoot(fold.r_neck, fold.P, S_star, pr.TOL, Ls, V, res, ev, target)
    c0 = np.empty(2)
    c1 = np.empty(2)
    pr._jac_col(mode, V, Ls, res, 0, c0)
    pr._jac_col(mode, V, Ls, res, 1, c1)
    det = c0[0] * c1[1] - c1[0] * c0[1]
    scale = math.hypot(c0[0], c1[0]) * math.hypot(c0[1], c1[1])
    assert abs(det) < 1e-6 * scale
    # just below S*, a second (unstable, thinner) solution exists close to the fold bridge
    S = S_star * (1 - 1e-4)
    stable = solver.solve_sliding(V, S, theta)
    x = np.array([2 * fold.r_neck - stable.r_neck, 2 * fold.P - stable.P, S])
    assert pr._newton(mode, V, theta, x, 0, 1, pr.TOL, Ls, res, 40)
    assert x[0] < fold.r_neck < stable.r_neck
    assert pr._det_rp(mode, V, Ls, res) < 0.0  # unstable side


def test_small_volume_rupture_scales_like_cube_root():
    """As V -> 0 the bridge sees two parallel plates: S*/V^(1/3) tends to a constant."""
    for theta in (0.0, 30 * DEG):
        r = [solver.rupture_gap_exact(V, theta) / V ** (1 / 3) for V in (1e-8, 1e-10, 1e-12)]
        assert abs(r[2] - r[1]) < 0.5 * abs(r[1] - r[0]) + 1e-6
        assert abs(r[2] - r[1]) < 1e-3 * r[2]


def test_willett_versus_exact(capsys):
    """Report Willett's S0* = (1 + theta/2) V^(1/3) against the exact S* on a grid.

    Willett et al. fitted their formula for small contact angles; it is checked
    here only where they claim it (theta <= 40 deg, V <= 0.1): within 10 %.
    The printed table is part of the measured documentation (see the report).
    """
    Vs = [1e-10, 1e-6, 1e-3, 1e-2, 0.1, 0.3]
    thetas = [0, 10, 20, 30, 40, 50, 60, 70, 80]
    lines = ["V \\ theta[deg] " + " ".join(f"{t:>7d}" for t in thetas)]
    for V in Vs:
        row = []
        for t in thetas:
            th = t * DEG
            rel = solver.rupture_gap_willett(V, th) / solver.rupture_gap_exact(V, th) - 1
            row.append(rel)
            if t <= 40 and V <= 0.1:
                assert abs(rel) < 0.10
        lines.append(f"{V:<15g} " + " ".join(f"{x:+7.3f}" for x in row))
    with capsys.disabled():
        print("\nrelative difference S0*_Willett / S*_exact - 1:\n" + "\n".join(lines))
