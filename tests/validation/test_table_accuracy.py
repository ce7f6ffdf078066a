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


def test_stored_error_meets_target_everywhere(tab):
    # the build's own check points over the whole domain (theta <= 80 deg, S up to S*); those in
    # the exact band around the branch crossing are solver values, the rest interpolated
    assert tab.n_check >= 1000
    assert 0.0 < tab.band_frac < 0.05
    assert tab.err_P_max < P_TARGET, T.table_info(tab)["errors"]


def test_S0_error_within_target(tab):
    # the plane the lattice runs use: measured at build time on a quarter of the points
    assert tab.err_P0_max < P_TARGET


def test_fresh_points_within_target(tab, solver, fresh):
    V, S, th = fresh["V"], fresh["S"], fresh["theta"]
    P, beta = T.sliding(tab, V, S, th)
    sstar = fresh["Sstar"]
    assert (th > math.radians(60)).any() and (S > 0.99 * sstar).any()
    assert p_err(P, fresh["P"], V, S).max() < P_TARGET
    # and up to the fold itself, where P ~ P* - A sqrt(S* - S): an S* error d costs ~sqrt(d) in P,
    # which is what the finer S* grid (TableSpec.s_refine) is for
    for q in (0.999, 0.99999):
        Sq = T.gap_from_q(q, V, np.minimum(sstar, T.rupture_gap(tab, V, th)))
        exact = np.array([solver.sliding(a, b, c, -1.0, 0.0) for a, b, c in zip(V, Sq, th)])
        assert np.all(exact[:, 0] == 0)
        assert p_err(T.sliding(tab, V, Sq, th)[0], exact[:, 1], V, Sq).max() < P_TARGET, q
    # the build measured beta on other points; fresh points must not be far worse
    assert np.max(np.abs(beta / fresh["beta"] - 1)) < 2 * tab.err_beta_max
    s = T.rupture_gap(tab, V, th)
    assert np.max(np.abs(s / fresh["Sstar"] - 1)) < 2 * tab.err_Sstar_max


def test_band_covers_the_branch_crossing(tab, solver):
    """The exact band is where the table cannot reach the target, and only there.

    Independently of the band's construction (the peak of the tabulated S*), theta_c(V)
    is located from the exact solver (the jump of S*(theta)), and (a) lies inside the band;
    (b) just outside the band's edges the interpolated P meets the target at every q;
    (c) without the band, the table misses it near theta_c (so the band is needed)."""
    from pendular.bridge import profile

    theta_cs = {}
    for V in (0.03, 0.2, 0.7):
        # bisect on the jump: S* rises towards theta_c from below and falls beyond it
        lo, hi = math.radians(60.0), math.radians(85.0)
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            h = 1e-7
            if profile.rupture_nb(V, mid + h)[7] > profile.rupture_nb(V, mid - h)[7]:
                lo = mid
            else:
                hi = mid
        theta_c = theta_cs[V] = 0.5 * (lo + hi)
        x = math.log(V)
        assert T._in_band_np(tab, np.array([x]), np.array([theta_c]))[0], V
        c = int((x - tab.x0) / tab.hx)
        edges = [T.theta_of_phi(tab.band_lo[c] - 1e-6, tab.t0, tab.t_max, tab.tk, tab.tm)]
        if tab.band_hi[c] < tab.t_max:
            edges.append(T.theta_of_phi(tab.band_hi[c] + 1e-6, tab.t0, tab.t_max, tab.tk, tab.tm))
        q = np.linspace(0.05, 0.999, 12)
        for t in edges:
            sstar = profile.rupture_nb(V, t)[7]
            Sq = T.gap_from_q(q, V, min(sstar, T.rupture_gap(tab, V, t)))
            exact = np.array([solver.sliding(V, s, t, -1.0, 0.0) for s in Sq])
            P, _ = T.sliding(tab, V, Sq, np.full(q.shape, t))
            assert p_err(P, exact[:, 1], V, Sq).max() < P_TARGET, (V, math.degrees(t))
            # dP/dV: interpolated just outside, central difference of exact solves just inside
            inside = t + (2e-6 if t < theta_c else -2e-6)
            assert T._in_band_np(tab, np.array([x]), np.array([inside]))[0]
            for s_ in Sq[[2, 6, 10]]:
                _, d_out, st_out = T.sliding_dPdV(tab, V, s_, t)
                _, d_in, st_in = T.sliding_dPdV(tab, V, s_, inside)
                assert st_out == st_in == 0
                assert d_in == pytest.approx(d_out, rel=1e-3), (V, math.degrees(t), s_)
    # (c) the table alone, 1 deg below theta_c at V = 0.2, q = 0.9
    bare = tab._replace(band_lo=np.zeros(0), band_hi=np.zeros(0))
    V = 0.2
    t = theta_cs[V] - math.radians(1.0)
    S = T.gap_from_q(0.9, V, profile.rupture_nb(V, t)[7])
    exact = solver.sliding(V, S, t, -1.0, 0.0)
    P_bare = T.sliding_lookup(bare, V, S, t)[0]
    P_band = T.sliding_lookup(tab, V, S, t)[0]
    assert p_err(P_bare, exact[1], V, S) > P_TARGET
    assert P_band == pytest.approx(exact[1], rel=1e-12)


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
    dth = np.abs(thp[ok][good] - exact[good, 3])
    assert dth.max() < 2 * tab.err_theta_max
    # P~ = P(V, S, theta(V, S, beta)): the sliding P error plus the theta error carried by
    # dP/dtheta. The second term dominates for small bridges, where beta depends on theta
    # only at relative order V^(1/4) (measured: p_err of P~ up to 1.4e-4 at V ~ 1e-10)
    v, s, t = V[ok][good], S[ok][good], exact[good, 3]
    h = 1e-6
    dPdth = (T.sliding(tab, v, s, np.minimum(t + h, tab.t_max))[0]
             - T.sliding(tab, v, s, np.maximum(t - h, tab.t0))[0]) / (2 * h)
    scale = np.maximum(np.abs(exact[good, 1]), 1.0 / T.pscale(v, s))
    assert np.all(p_err(Pp[ok][good], exact[good, 1], v, s) <= P_TARGET + 1.1 * np.abs(dPdth) * dth / scale)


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


def test_sstar_nodes_are_full_fold_solves(tab, solver):
    """The build fills the S* grid by continuing the fold along theta, with full solves
    (rupture_nb, the family followed from S = 0) only around the branch crossing. Every
    node must be the fold a full solve finds: all nodes near the crossing of five rows
    that have one, and random nodes elsewhere."""
    spec = T.PRESETS["default"]
    xs, ts = T._sstar_axes(spec)
    assert tab.s.shape == (xs.size, ts.size)
    sstar = tab.s * np.cbrt(np.exp(xs))[:, None]
    peak = np.argmax(sstar, axis=1)
    rows = np.flatnonzero((peak > 0) & (peak < ts.size - 1))
    assert rows.size > 10
    rng = np.random.default_rng(99)
    nodes = [(i, j) for i in rng.choice(rows, 5, replace=False)
             for j in range(max(peak[i] - 20, 0), min(peak[i] + 21, ts.size))]
    nodes += list(zip(rng.integers(0, xs.size, 150), rng.integers(0, ts.size, 150)))
    got = np.array([sstar[i, j] for i, j in nodes])
    want = np.array([solver.rupture(math.exp(xs[i]), ts[j])[7] for i, j in nodes])
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=0)


@pytest.mark.parametrize("guess_deg", [60.0, 70.0, 78.0, 85.0])
def test_pinned_inversion_above_the_branch_crossing(tab, guess_deg):
    """Above theta_c(V) the rupture gap falls with theta, so a trial angle at which the
    bridge has ruptured can lie above the root as well as below it. At V = 0.5 (theta_c =
    73.3 deg) a bridge at theta = 78 deg and S = 0.995 S*(78 deg) exists only for theta in
    about [69.9, 78.3] deg; the inversion must find it from a guess on either side."""
    from pendular.bridge import profile as pr

    V, th = 0.5, math.radians(78.0)
    S = 0.995 * pr.rupture_nb(V, th)[7]
    assert pr.sliding_nb(V, S, math.radians(80.0))[0] == pr.BEYOND_RUPTURE
    o = pr.sliding_nb(V, S, th)
    assert o[0] == pr.OK
    thp, P, st = T.pinned_lookup(tab, V, S, o[2], math.radians(guess_deg))
    assert st == T.STATUS_OK
    assert thp == pytest.approx(th, abs=1e-9)  # in the exact band: the exact pinned solver
    assert P == pytest.approx(o[1], rel=1e-9)
    thn, Pn, stn = T.pinned_lookup_np(tab, np.array([V]), np.array([S]), np.array([o[2]]))
    assert stn[0] == T.STATUS_OK and thn[0] == pytest.approx(th, abs=1e-9)
