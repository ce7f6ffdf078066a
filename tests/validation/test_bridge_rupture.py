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


def test_rupture_fold_where_the_corrector_stalls_at_its_noise_floor():
    # A node of the fine table's S* grid where solver version 3 lost the fold: the arclength
    # corrector stalled at a residual of 1.6e-13 (just above its 1e-13 goal) at the first
    # regula falsi trial, which was then taken as "past the fold" and cut the bracket
    # short; S* came out 3.5e-8 low and the fold P 7e-5 off. The fold condition catches it.
    V, theta = 0.00011838547726343537, 1.2040691807671955
    o = pr.rupture_nb(V, theta)
    assert o[0] == pr.OK
    mode = pr._sliding_mode(theta)
    x = np.array([o[4], o[1], o[7]])
    G, J, res = np.empty(3), np.empty((2, 3)), np.empty(pr._R_N)
    c = np.array([x[0], abs(x[1]) + 1 / x[0], x[0] + x[2]])
    assert pr._fold_system(mode, theta, V, x, c, pr.TOL, pr._length_scale(x[0], x[1]), res, G, J)
    assert abs(G[2]) < 1e-6  # the normalised determinant; it was 1.1e-3
    assert pr.sliding_nb(V, o[7] * (1 - 1e-9), theta)[0] == pr.OK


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


def _max_gap_by_small_steps(V, theta, h):
    """Largest S along the constant-(V, theta) sliding family, followed from S = 0 by
    pseudo-arclength steps of fixed (scaled) length h until S has fallen 5 % below its
    maximum: a brute-force second route to S* that cannot skip a branch for small enough h.
    The maximum is refined by the parabola through the three points around it."""
    mode = pr._sliding_mode(theta)
    res = np.empty(pr._R_N)
    x = np.empty(3)
    assert pr._sliding_s0(V, theta, pr.TOL, x, res)
    Ls = pr._length_scale(x[0], x[1])
    c = np.array([x[0], abs(x[1]) + 1.0 / x[0], x[0]])
    J = np.empty((2, 3))
    t = np.empty(3)
    pr._jac_scaled(mode, V, Ls, res, c, J)
    assert pr._tangent(J, t)
    if t[2] < 0:
        t = -t
    xt, tt = np.empty(3), np.empty(3)
    S = [0.0]
    for _ in range(100000):
        assert pr._arc_point(mode, V, theta, x, t, h, c, pr.TOL, Ls, res, xt, tt)
        S.append(xt[2])
        if xt[2] < 0.95 * max(S):
            k = int(np.argmax(S))
            y0, y1, y2 = S[k - 1], S[k], S[k + 1]
            return y1 + (y0 - y2) ** 2 / (8.0 * (2.0 * y1 - y0 - y2))
        x = xt.copy()
        t = tt * c  # carry the tangent over to the scales of the new point
        c = np.array([x[0], abs(x[1]) + 1.0 / x[0], x[0] + x[2]])
        t /= c
        t /= np.linalg.norm(t)
    raise AssertionError("family not followed to its end")


@pytest.mark.parametrize("theta_deg", [73.0, 73.3, 73.35, 73.4, 73.5, 74.0])
def test_rupture_gap_near_a_branch_crossing(theta_deg):
    """V = 0.5, theta ~ 73.3 deg: two branches of the constant-volume family pass close to
    each other just below S*, and S*(theta) jumps where they exchange (docs/DESIGN.md).
    Solver version 2 stepped onto the neighbouring branch there and reported an S* up to
    0.6 % too low, while solve_sliding still found bridges above it. Now S* must agree with
    fixed-step traces of the family (to their discretisation error), and bound the solutions from above."""
    V, theta = 0.5, theta_deg * DEG
    S_star = solver.rupture_gap_exact(V, theta)
    # the parabolic estimate converges like h^3 (measured: 3e-7, 3e-8, 2e-9 at h = 4, 2, 1e-3)
    for h, rel in ((0.002, 1e-7), (0.001, 1e-8)):
        assert _max_gap_by_small_steps(V, theta, h) == pytest.approx(S_star, rel=rel)
    solver.solve_sliding(V, S_star * (1 - 1e-6), theta)
    with pytest.raises(NoSolutionError, match="rupture"):
        solver.solve_sliding(V, S_star * (1 + 1e-6), theta)


@pytest.mark.parametrize("V,theta_deg", CASES)
def test_fold_newton_from_a_neighbour_finds_the_same_fold(V, theta_deg):
    """profile.fold_from_nb (Newton on the extended fold system, used to fill the table's S*
    grid along theta) from the fold at a neighbouring angle lands on the fold that the
    continuation from S = 0 (rupture_nb) finds, and a bridge exists just below it only."""
    theta = theta_deg * DEG
    ref = pr.rupture_nb(V, theta)
    nb = pr.rupture_nb(V, max(theta - 0.5 * DEG, 0.0) if theta_deg else 0.5 * DEG)
    o = pr.fold_from_nb(V, theta, nb[4], nb[1], nb[7])
    assert o[0] == pr.OK
    assert o[7] == pytest.approx(ref[7], rel=1e-11)
    assert o[3] == theta and o[6] == pytest.approx(V, rel=1e-12)
    # its own residuals: on the family, and the normalised determinant vanishes
    mode = pr._sliding_mode(theta)
    x = np.array([o[4], o[1], o[7]])
    G, J, res = np.empty(3), np.empty((2, 3)), np.empty(pr._R_N)
    c = np.array([x[0], abs(x[1]) + 1 / x[0], x[0] + x[2]])
    assert pr._fold_system(mode, theta, V, x, c, pr.TOL, pr._length_scale(x[0], x[1]), res, G, J)
    assert np.abs(G).max() < 1e-10
    # P at the fold agrees to first order in the position along the family (S only to second)
    assert o[1] == pytest.approx(ref[1], rel=1e-5)
    assert pr.sliding_nb(V, o[7] * (1 - 1e-7), theta)[0] == pr.OK
    assert pr.sliding_nb(V, o[7] * (1 + 1e-7), theta)[0] == pr.BEYOND_RUPTURE


def test_fold_newton_rejects_bad_input():
    assert pr.fold_from_nb(-1.0, 0.5, 0.1, -1.0, 0.1)[0] == pr.BAD_INPUT
    assert pr.fold_from_nb(0.01, 2.0, 0.1, -1.0, 0.1)[0] == pr.BAD_INPUT
    assert pr.fold_from_nb(0.01, 0.5, -0.1, -1.0, 0.1)[0] == pr.BAD_INPUT
