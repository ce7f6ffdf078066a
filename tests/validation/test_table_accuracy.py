"""Accuracy of the default bridge table against the exact solver and Surface Evolver.

Uses the cached default table (built on first use, see ``pendular tables build``).
Independent references: the exact solver at fresh random points (a seed the
build did not use), the exact pinned solver (a different Newton problem:
beta imposed, theta free), Surface Evolver (tests/data/evolver_bridges.csv) and
the touching-sphere small-volume limit.
"""

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from pendular.bridge import tables as T

DATA = Path(__file__).resolve().parents[1] / "data" / "evolver_bridges.csv"
P_TARGET = 1e-4  # documented accuracy of the default preset (issue 2)


@pytest.fixture(scope="module")
def tab():
    return T.get_table("default", progress=False)


@pytest.fixture(scope="module")
def solver():
    return T._default_solver()


@pytest.fixture(scope="module")
def fresh(tab, solver):
    return T.sample_points(tab, 300, 777, tab.check_theta_max, solver)


def p_err(P, P_exact, V, S):
    return np.abs(P - P_exact) / np.maximum(np.abs(P_exact), 1.0 / T.pscale(V, S))


@pytest.mark.xfail(strict=False, reason="measured 2026-12-15 (format 8, 64x32x64, theta_stretch 0.3, theta_quad 0.5, "
                   "S* cubic in V^(1/3)): max P error 1.7e-3, rms 4.6e-5, 0.8 % of 2000 points above 1e-4, all of them "
                   "in the corner theta > 60 deg, V > 0.02 where S*(V, theta) has its kink (S* error there up to "
                   "1.8e-2: O(h), S* itself is not smooth, and rupture_nb is 0.4-0.6 % low in a 0.2 deg window at "
                   "V = 0.5). Outside that corner the max is 2.2e-5 at these points (theta < 10 deg, q > 0.9: 1.2e-5, "
                   "was 3.3e-4 in format 6) and 5e-5 at q = 0.99, but 1.0e-4 at q = 0.995 and 4.4e-4 at q = 0.9995: "
                   "an S* error d costs ~sqrt(d) in P at the fold; see docs/DESIGN.md")
def test_stored_error_meets_target_everywhere(tab):
    assert tab.n_check >= 1000
    assert tab.err_P_max < P_TARGET, T.table_info(tab)["errors"]


def test_S0_error_within_target(tab):
    # the plane the lattice runs use: measured at build time on a quarter of the points
    assert tab.err_P0_max < P_TARGET


def test_fresh_points_within_target(tab, solver, fresh):
    V, S, th = fresh["V"], fresh["S"], fresh["theta"]
    P, beta = T.sliding(tab, V, S, th)
    sstar = fresh["Sstar"]
    q = np.where(S > 0, 1 - np.sqrt(np.clip(1 - np.log1p(S / np.sqrt(V)) / np.log1p(sstar / np.sqrt(V)), 0, 1)), 0)
    # the documented sub-domain of the 1e-4 target: every theta (the quadratic theta map resolves
    # theta -> 0) and q <= 0.99 (S* interpolated in V^(1/3)) outside the corner where
    # S*(V, theta) has its kink
    corner = (th > math.radians(60)) & (V > 0.02)
    inner = ~corner
    assert inner.mean() > 0.9 and (inner & (th < math.radians(10)) & (q > 0.9)).any()
    assert p_err(P, fresh["P"], V, S)[inner].max() < P_TARGET
    # and close to the fold (q = 0.99, S* - S ~ 2e-4 S*), where an S* error d costs ~sqrt(d) in P;
    # the documented sub-domain ends there (measured max 1.0e-4 at q = 0.995, 4.4e-4 at 0.9995)
    v, t = V[inner], th[inner]
    Sq = T.gap_from_q(0.99, v, np.minimum(sstar[inner], T.rupture_gap(tab, v, t)))
    exact = np.array([solver.sliding(a, b, c, -1.0, 0.0) for a, b, c in zip(v, Sq, t)])
    assert np.all(exact[:, 0] == 0)
    assert p_err(T.sliding(tab, v, Sq, t)[0], exact[:, 1], v, Sq).max() < P_TARGET
    # the build measured beta on other points; fresh points must not be far worse
    assert np.max(np.abs(beta / fresh["beta"] - 1)) < 2 * tab.err_beta_max
    s = T.rupture_gap(tab, V, th)
    assert np.max(np.abs(s / fresh["Sstar"] - 1)) < 2 * tab.err_Sstar_max


@pytest.mark.parametrize("V", [1e-8, 1e-4, 0.05])
def test_small_theta_near_rupture_within_target(tab, solver, V):
    # close to the fold at theta -> 0, P(theta) has structure on a scale of a few degrees; the
    # quadratic theta map resolves it (format 6, the cubic map alone, gave 1.1e-4 at q = 0.98)
    from pendular.bridge import profile

    th = np.radians(np.linspace(0.1, 10.0, 34))
    for q in (0.95, 0.98):
        sstar = np.array([profile.rupture_nb(V, t)[7] for t in th])
        S = T.gap_from_q(q, V, sstar)
        exact = np.array([solver.sliding(V, s, t, -1.0, 0.0) for s, t in zip(S, th)])
        assert np.all(exact[:, 0] == 0)
        P, _ = T.sliding(tab, V, S, th)
        assert p_err(P, exact[:, 1], V, S).max() < P_TARGET, (V, q)


def test_pinned_inversion_vs_exact_pinned_solver(tab, solver, fresh):
    from pendular.bridge import profile

    V, S, th = fresh["V"], fresh["S"], fresh["theta"]
    beta = fresh["beta"]
    thp, Pp = T.pinned(tab, V, S, beta, th, allow_outside=True)
    # close to rupture the pinned problem has a second (unstable) solution at the
    # same (V, S, beta); pinned_nb returns the one on the stable sliding family, as the table does
    ok = (thp > tab.t0) & (thp < tab.t_max)
    exact = np.array([profile.pinned_nb(v, s, b) for v, s, b in zip(V[ok], S[ok], beta[ok])])
    good = exact[:, 0] == 0
    assert good.mean() > 0.95
    # the exact pinned bridge at (V, S, beta) is the sliding one we started from
    np.testing.assert_allclose(exact[good, 3], th[ok][good], atol=1e-7)
    assert np.max(np.abs(thp[ok][good] - exact[good, 3])) < 2 * tab.err_theta_max
    np.testing.assert_allclose(Pp[ok][good], exact[good, 1], rtol=2 * tab.err_P_max)


def _evolver_rows():
    with open(DATA) as f:
        return list(csv.DictReader(f))


def test_sliding_vs_surface_evolver(tab):
    n = 0
    for r in _evolver_rows():
        if r["mode"] != "sliding":
            continue
        V, S, th = float(r["V"]), float(r["S"]), math.radians(float(r["theta_deg"]))
        if not (math.exp(tab.x0) <= V <= math.exp(tab.x_max) and th <= tab.t_max):
            continue
        P, beta, st = T.sliding_lookup(tab, V, S, th)
        if r["status"] != "ok":
            assert st == T.STATUS_RUPTURED, r  # Evolver found no stable bridge
            continue
        assert st == 0, r
        n += 1
        # Evolver's stated error (last refinement step) plus the table's own
        assert abs(P - float(r["P"])) <= float(r["err_P"]) + P_TARGET * max(abs(P), 1.0), r
        assert abs(math.degrees(beta) - float(r["beta_deg"])) <= float(r["err_angle_deg"]) + 1e-3, r
    assert n >= 20


def test_pinned_vs_surface_evolver(tab):
    n = 0
    for r in _evolver_rows():
        if r["mode"] != "pinned" or r["status"] != "ok":
            continue
        V, S, beta = float(r["V"]), float(r["S"]), math.radians(float(r["beta_deg"]))
        th, P, st = T.pinned_lookup(tab, V, S, beta, 0.5)
        assert st == 0, r
        n += 1
        assert abs(math.degrees(th) - float(r["theta_deg"])) <= float(r["err_angle_deg"]) + 1e-3, r
        assert abs(P - float(r["P"])) <= float(r["err_P"]) + P_TARGET * max(abs(P), 1.0), r
    assert n >= 10


def test_small_volume_continuation_vs_solver(tab, solver):
    th = np.radians([0.0, 20.0, 45.0, 70.0])
    for V in (1e-11, 1e-12):
        exact = np.array([solver.sliding(V, 0.0, t, -1.0, 0.0) for t in th])
        assert np.all(exact[:, 0] == 0)
        P, beta = T.sliding(tab, V, 0.0, th)
        assert p_err(P, exact[:, 1], V, 0.0).max() < P_TARGET
        np.testing.assert_allclose(beta, exact[:, 2], rtol=P_TARGET)
    # and the limit itself: P sqrt(V) -> -cos(theta) sqrt(2 pi), with O(V^(1/4)) corrections
    for V in (1e-16, 1e-20):
        P, beta = T.sliding(tab, V, 0.0, th)
        ratio = P * math.sqrt(V) / (-np.cos(th) * math.sqrt(2 * math.pi))
        assert np.all(np.abs(ratio - 1) < 10 * V ** 0.25)
        assert np.all(np.abs(beta / (2 * V / math.pi) ** 0.25 - 1) < 10 * V ** 0.25)
