"""Unit tests of the bridge table machinery on an analytic stand-in manifold.

The stand-in is smooth, has the exact small-volume limits of touching spheres
(P sqrt(V) -> -cos(theta) sqrt(2 pi), beta V^(-1/4) -> (2/pi)^(1/4)) with
O(V^(1/4)) corrections, a theta-dependent rupture gap and beta decreasing in
theta, so every property of the interpolation can be checked against a known
closed form. Physics accuracy against the real solver: tests/validation.
"""

import math

import numba
import numpy as np
import pytest

from pendular.bridge import tables as T
from pendular.errors import DomainError, NoSolutionError


@numba.njit(cache=True)
def fake_gap(V, theta):
    return (1.0 + 0.5 * theta) * V ** (1.0 / 3.0) * (1.0 + 0.2 * V ** (1.0 / 3.0))


@numba.njit(cache=True)
def fake_sliding(V, S, theta, r0_guess=-1.0, P_guess=np.nan):
    out = np.zeros(7)
    ss = fake_gap(V, theta)
    if S > ss * (1.0 + 1e-12) or S < 0.0:
        out[0] = 1.0
        return out
    r2 = math.sqrt(S * S + 2.0 * V / math.pi) - S
    u = S / ss
    v4 = V ** 0.25
    P = -2.0 * math.cos(theta) / (S + r2) * (1.0 + 0.3 * v4 * (1.0 + math.sin(theta))) * (1.0 + 0.1 * u)
    # near rupture (w = O(1)) beta depends on theta at O(1), like a real bridge; beta decreases with theta
    w = S / V ** (1.0 / 3.0)
    beta = math.sqrt(r2) * (1.0 + v4 * (0.5 - 0.3 * math.sin(theta))) * (1.0 - 0.05 * w * w * (1.0 + 0.5 * math.sin(theta)))
    out[1] = P
    out[2] = beta
    out[3] = theta
    out[4] = math.sqrt(r2)
    out[6] = V
    return out


@numba.njit(cache=True)
def fake_rupture(V, theta):
    out = np.zeros(8)
    out[:7] = fake_sliding(V, fake_gap(V, theta), theta)
    out[7] = fake_gap(V, theta)
    return out


FAKE = T.SolverFns(fake_sliding, fake_rupture, "fake-1")
# the default stretched theta axis; 16 theta nodes keep the
# stand-in's interpolation error well below the V^(1/4) corrections checked below
SPEC = T.TableSpec(V_min=1e-10, V_max=0.3, nx=40, nq=12, ntheta=16, n_check=400)


def exact(V, S, theta):
    out = np.array([fake_sliding(v, s, t) for v, s, t in zip(np.ravel(V), np.ravel(S), np.ravel(theta))])
    assert np.all(out[:, 0] == 0)
    return out[:, 1], out[:, 2]


@pytest.fixture(scope="module")
def tab():
    return T.build_table(SPEC, progress=False, solver=FAKE)


def random_points(tab, n, seed, s_zero_fraction=0.25):
    rng = np.random.default_rng(seed)
    V = np.exp(rng.uniform(tab.x0, tab.x_max, n))
    th = rng.uniform(tab.t0, tab.t_max, n)
    q = rng.uniform(0, 1, n)
    sstar = np.array([fake_gap(v, t) for v, t in zip(V, th)])
    # stay under the tabulated S* too (it differs from the exact one by its interpolation error)
    S = T.gap_from_q(q, V, np.minimum(sstar, T.rupture_lookup_np(tab, V, th)[0]))
    S[: int(n * s_zero_fraction)] = 0.0
    return V, S, th


def test_nodes_reproduced_exactly(tab):
    x, q, t = T._axes(SPEC)
    V = np.exp(x)
    ii, jj, kk = np.meshgrid(np.arange(SPEC.nx), np.arange(SPEC.nq), np.arange(SPEC.ntheta), indexing="ij")
    Vn, tn = V[ii.ravel()], t[kk.ravel()]
    sstar = np.array([fake_gap(v, th) for v, th in zip(Vn, tn)])
    Sn = T.gap_from_q(q[jj.ravel()], Vn, sstar)
    Sn[jj.ravel() == 0] = 0.0
    Sn[jj.ravel() == SPEC.nq - 1] = sstar[jj.ravel() == SPEC.nq - 1]
    P, beta, st = T.sliding_lookup_many(tab, Vn, Sn, tn)
    Pe, be = exact(Vn, Sn, tn)
    assert np.all(st == 0)
    # only round-off of ln/exp/sqrt in the q mapping separates these; at q = 1 the
    # sqrt turns a round-off dr ~ 1e-16 into dq ~ 1e-8 (the fold), hence the looser row
    last = jj.ravel() == SPEC.nq - 1
    for sel, rtol in ((~last, 1e-11), (last, 1e-9)):
        np.testing.assert_allclose(P[sel], Pe[sel], rtol=rtol)
        np.testing.assert_allclose(beta[sel], be[sel], rtol=rtol)


def test_numba_matches_numpy_twin(tab):
    V, S, th = random_points(tab, 3000, 1)
    # out-of-domain and edge inputs too: statuses must agree
    V = np.concatenate([V, [1e-12, 1e-12, 0.0, -1.0, np.nan, 0.5, 1e-3, 1e-3, 1e-3]])
    S = np.concatenate([S, [0.0, 1e-3, 0.0, 0.0, 0.0, 0.0, -1e-3, 1.0, 0.0]])
    th = np.concatenate([th, [0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 2.0]])
    P, beta, st = T.sliding_lookup_many(tab, V, S, th)
    Pn, bn, stn = T.sliding_lookup_np(tab, V, S, th)
    np.testing.assert_array_equal(st, stn)
    assert set(st[-9:]) == {0, T.STATUS_V_RANGE, T.STATUS_S_RANGE, T.STATUS_RUPTURED, T.STATUS_THETA_RANGE}
    np.testing.assert_allclose(P, Pn, rtol=1e-13, atol=0)
    np.testing.assert_allclose(beta, bn, rtol=1e-13, atol=0)
    assert np.all(np.isfinite(P)) and np.all(P[st != 0] == 0)
    s1, st1 = T.rupture_lookup_many(tab, V, th)
    s2, st2 = T.rupture_lookup_np(tab, V, th)
    np.testing.assert_array_equal(st1, st2)
    np.testing.assert_allclose(s1, s2, rtol=1e-13)


def monotone_region(V, S):
    # On this coarse test grid the interpolated beta(theta) is monotone (a unique
    # root) except at V < 1e-8 near rupture, where the theta dependence of beta
    # (relative order V^(1/4)) falls below the interpolation error of the
    # theta-free part; there Newton and bisection may pick different roots.
    return (S == 0) | (V >= 1e-8)


def test_pinned_newton_matches_bisection_twin(tab):
    V, S, th = random_points(tab, 1000, 2)
    keep = monotone_region(V, S)
    V, S, th = V[keep], S[keep], th[keep]
    _, beta, st = T.sliding_lookup_many(tab, V, S, th)
    assert np.all(st == 0)
    # perturb beta so that some roots leave the theta range at both ends
    beta = beta * np.random.default_rng(3).uniform(0.97, 1.03, beta.size)
    guess = np.random.default_rng(4).uniform(tab.t0, tab.t_max, beta.size)
    thk, Pk, stk = T.pinned_lookup_many(tab, V, S, beta, guess)
    thn, Pn, stn = T.pinned_lookup_np(tab, V, S, beta)
    np.testing.assert_array_equal(stk, stn)
    assert {T.STATUS_OK, T.STATUS_THETA_BELOW, T.STATUS_THETA_ABOVE} <= set(stk)
    np.testing.assert_allclose(thk, thn, atol=1e-11, rtol=0)
    np.testing.assert_allclose(Pk, Pn, rtol=1e-10)
    assert np.all(thk[stk == T.STATUS_THETA_BELOW] == tab.t0)
    assert np.all(thk[stk == T.STATUS_THETA_ABOVE] == tab.t_max)


def test_sliding_pinned_roundtrip(tab):
    V, S, th = random_points(tab, 2000, 5)
    keep = monotone_region(V, S)
    V, S, th = V[keep], S[keep], th[keep]
    P, beta, _ = T.sliding_lookup_many(tab, V, S, th)
    for guess in (th + 0.2, np.full_like(th, tab.t0), np.full_like(th, tab.t_max)):
        thp, Pp, st = T.pinned_lookup_many(tab, V, S, beta, np.clip(guess, tab.t0, tab.t_max))
        ok = st == 0
        assert ok.mean() > 0.99  # the rest sit within 1e-13 of an edge
        np.testing.assert_allclose(thp[ok], th[ok], atol=1e-10, rtol=0)
        np.testing.assert_allclose(Pp[ok], P[ok], rtol=1e-9)


def test_interpolation_error_vs_manifold(tab):
    V, S, th = random_points(tab, 3000, 6)
    P, beta = T.sliding(tab, V, S, th)
    Pe, be = exact(V, S, th)
    # the measured error stored at build time bounds fresh points of the same domain
    # (theta <= check_theta_max: beyond it P ~ cos(theta) -> 0 and the relative error grows)
    dom = th <= tab.check_theta_max
    assert dom.mean() > 0.9
    assert np.max(np.abs(P / Pe - 1)[dom]) < 3 * tab.err_P_max + 1e-14
    assert np.max(np.abs(beta / be - 1)[dom]) < 3 * tab.err_beta_max + 1e-14


def _max_err(spec, n=3000, seed=7):
    tab = T.build_table(spec, progress=False, solver=FAKE)
    V, S, th = random_points(tab, n, seed)
    P, beta = T.sliding(tab, V, S, th)
    Pe, be = exact(V, S, th)
    return np.max(np.abs(P / Pe - 1)), np.max(np.abs(beta / be - 1))


def test_error_converges_like_h4():
    e = []
    for n in (33, 65):  # halve every spacing (coarser grids are not yet asymptotic at small V)
        e.append(_max_err(T.TableSpec(V_min=1e-6, V_max=0.3, nx=n, nq=n, ntheta=n, n_check=10)))
    e = np.array(e)
    order = np.log2(e[:-1] / e[1:])
    # cubic Lagrange: 4th order; a max over random points fluctuates, allow [3.3, 4.8]
    assert np.all(order > 3.3) and np.all(order < 4.8), order


def test_dPdV_matches_finite_differences(tab):
    V, S, th = random_points(tab, 500, 8)
    V = np.minimum(V, 0.25)
    S = 0.9 * S  # off the fold, where dP/dV is infinite and finite differences need tiny steps
    P, d, st = T.sliding_dPdV_many(tab, V, S, th)
    h = 1e-6 * V
    Pp, _, s1 = T.sliding_lookup_many(tab, V + h, S, th)
    Pm, _, s2 = T.sliding_lookup_many(tab, V - h, S, th)
    ok = (st == 0) & (s1 == 0) & (s2 == 0)
    assert ok.mean() > 0.95
    fd = (Pp - Pm) / (2 * h)
    np.testing.assert_allclose(d[ok], fd[ok], rtol=1e-5)
    # pinned: dP~/dV at fixed beta
    _, beta, _ = T.sliding_lookup_many(tab, V, S, th)
    thp, Pt, dt, stp = T.pinned_dPdV_many(tab, V, S, beta, th)
    _, Ppp, a = T.pinned_lookup_many(tab, V + h, S, beta, th)
    _, Ppm, b = T.pinned_lookup_many(tab, V - h, S, beta, th)
    ok = (stp == 0) & (a == 0) & (b == 0)
    assert ok.mean() > 0.9
    fd = (Ppp - Ppm) / (2 * h)
    # the pinned branch is steep and curved: bound the finite-difference truncation
    # error by the change of the difference quotient when the step shrinks tenfold
    _, Pq, _ = T.pinned_lookup_many(tab, V + h / 10, S, beta, th)
    _, Pr, _ = T.pinned_lookup_many(tab, V - h / 10, S, beta, th)
    fd10 = (Pq - Pr) / (2 * h / 10)
    tol = 10 * np.abs(fd - fd10) + 1e-6 * np.abs(fd)
    assert np.all(np.abs(dt - fd10)[ok] <= tol[ok])


def test_small_volume_continuation(tab):
    th = np.linspace(0.0, tab.t_max, 7)
    vmin = math.exp(tab.x0)
    P_lo, b_lo = T.sliding(tab, vmin * (1 - 1e-9), 0.0, th)
    P_hi, b_hi = T.sliding(tab, vmin * (1 + 1e-9), 0.0, th)
    np.testing.assert_allclose(P_lo, P_hi, rtol=1e-8)
    np.testing.assert_allclose(b_lo, b_hi, rtol=1e-8)
    # tends to the touching-sphere asymptote, the gap shrinking like V^(1/4)
    gaps = []
    for V in (1e-12, 1e-16, 1e-20):
        P, beta = T.sliding(tab, V, 0.0, th)
        gaps.append(np.abs(P * np.sqrt(V) / (-np.cos(th) * np.sqrt(2 * np.pi)) - 1))
        # the stand-in's corrections are exactly c1 V^(1/4): the continuation is as
        # good as the table at S = 0 (its slope at V_min carries the interpolation error)
        Pe, be = exact(np.full_like(th, V), 0 * th, th)
        np.testing.assert_allclose(P, Pe, rtol=3 * tab.err_P0_max)
        np.testing.assert_allclose(beta, be, rtol=3 * tab.err_beta_max)
    gaps = np.array(gaps)
    np.testing.assert_allclose(gaps[1] / gaps[0], 1e-1, rtol=0.02)
    np.testing.assert_allclose(gaps[2] / gaps[1], 1e-1, rtol=0.02)
    # pinned inversion works below V_min too (theta -> beta -> theta)
    _, beta = T.sliding(tab, 1e-14, 0.0, th[1:-1])
    thp, _ = T.pinned(tab, 1e-14, 0.0, beta)
    np.testing.assert_allclose(thp, th[1:-1], atol=1e-9)


@pytest.mark.parametrize("V,S,theta,err", [
    (0.5, 0.0, 0.3, DomainError),          # V > V_max
    (0.0, 0.0, 0.3, DomainError),
    (-1e-3, 0.0, 0.3, DomainError),
    (np.nan, 0.0, 0.3, DomainError),
    (1e-12, 1e-6, 0.3, DomainError),       # below V_min only at S = 0
    (1e-3, -1e-4, 0.3, DomainError),
    (1e-3, 0.0, 1.6, DomainError),         # theta > theta_max
    (1e-3, 0.0, -0.1, DomainError),
    (1e-3, 0.5, 0.3, NoSolutionError),     # beyond rupture
])
def test_out_of_domain_raises(tab, V, S, theta, err):
    with pytest.raises(err) as info:
        T.sliding(tab, V, S, theta)
    assert "range" in str(info.value) or "rupture" in str(info.value)
    with pytest.raises(err):
        T.sliding_dPdV_array(tab, V, S, theta)


def test_pinned_out_of_range(tab):
    _, b_low = T.sliding(tab, 1e-3, 0.0, tab.t0)
    _, b_high = T.sliding(tab, 1e-3, 0.0, tab.t_max)
    th, P, st = T.pinned_lookup(tab, 1e-3, 0.0, b_low * 1.01, 0.5)
    assert st == T.STATUS_THETA_BELOW and th == tab.t0
    assert P == pytest.approx(T.sliding(tab, 1e-3, 0.0, tab.t0)[0], rel=1e-14)
    th, P, st = T.pinned_lookup(tab, 1e-3, 0.0, b_high * 0.99, 0.5)
    assert st == T.STATUS_THETA_ABOVE and th == tab.t_max
    with pytest.raises(DomainError):
        T.pinned(tab, 1e-3, 0.0, b_low * 1.01)
    th, _ = T.pinned(tab, 1e-3, 0.0, b_low * 1.01, allow_outside=True)
    assert th == tab.t0
    for beta in (0.0, -0.1, np.nan):
        assert T.pinned_lookup(tab, 1e-3, 0.0, beta, 0.5)[2] == T.STATUS_BETA_RANGE


def test_rupture_lookup(tab):
    V, _, th = random_points(tab, 500, 9)
    s = T.rupture_gap(tab, V, th)
    se = np.array([fake_gap(v, t) for v, t in zip(V, th)])
    np.testing.assert_allclose(s, se, rtol=max(3 * tab.err_Sstar_max, 1e-12))
    with pytest.raises(DomainError):
        T.rupture_gap(tab, 1e-12, 0.3)


def test_cache_roundtrip(tmp_path, monkeypatch):
    monkeypatch.setenv("PENDULAR_CACHE_DIR", str(tmp_path))
    spec = T.TableSpec(nx=8, nq=5, ntheta=5, n_check=50)
    path = T.cache_path(spec, FAKE.version)
    assert path.parent == tmp_path / "tables"
    t1 = T.get_table(spec, progress=False, solver=FAKE)
    assert path.exists() and [p.name for p in path.parent.iterdir()] == [path.name]  # no temp file left
    mtime = path.stat().st_mtime_ns
    t2 = T.get_table(spec, progress=False, solver=FAKE)
    assert path.stat().st_mtime_ns == mtime  # loaded, not rebuilt
    for f in T.BridgeTable._fields:
        np.testing.assert_array_equal(getattr(t1, f), getattr(t2, f))
    # the key depends on grid and solver version
    assert T.cache_path(spec, "fake-2") != path
    assert T.cache_path(T.TableSpec(nx=9, nq=5, ntheta=5, n_check=50), FAKE.version) != path
    with pytest.raises(DomainError):
        T.get_table("no-such-preset", solver=FAKE)


def test_a_build_is_announced_in_one_line_with_its_cache_path(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PENDULAR_CACHE_DIR", str(tmp_path))
    spec = T.TableSpec(nx=8, nq=5, ntheta=5, n_check=50)
    path = T.cache_path(spec, FAKE.version)
    lines = []
    T.get_table(spec, progress=False, solver=FAKE, log=lines.append)
    assert lines == [f"pendular: building the bridge table once (about 1 min); it will be cached at {path}"]
    T.get_table(spec, progress=True, solver=FAKE, log=lines.append)   # cached: loaded, nothing said
    assert len(lines) == 1
    capsys.readouterr()
    # without a log: the same line on stderr when progress is shown, nothing otherwise
    T.get_table(spec, progress=False, solver=FAKE, rebuild=True)
    assert capsys.readouterr().err == ""
    T.get_table(spec, progress=True, solver=FAKE, rebuild=True)
    assert capsys.readouterr().err.splitlines()[0] == lines[0]
    # the estimate grows with the grid: the presets' first builds (about 52 s and 200 s), rounded up
    assert [T.build_minutes(T.PRESETS[k]) for k in ("default", "fine")] == [1, 4]
    assert T.build_minutes(T.TableSpec(nx=400, nq=200, ntheta=400)) > 20


def test_table_info(tab):
    info = T.table_info(tab)
    assert info["grid"] == {"nx": SPEC.nx, "nq": SPEC.nq, "ntheta": SPEC.ntheta,
                            "hx": tab.hx, "htheta_deg": math.degrees(tab.ht), "theta_stretch": SPEC.theta_stretch,
                            "theta_quad": SPEC.theta_quad,
                            "Sstar_grid": [(SPEC.nx - 1) * SPEC.s_refine + 1, (SPEC.ntheta - 1) * SPEC.s_refine + 1]}
    assert info["domain"]["V_min"] == pytest.approx(SPEC.V_min)
    err = info["errors"]
    assert err["n_points"] == SPEC.n_check
    for k, f in (("P_rel_max", "err_P_max"), ("P_rel_rms", "err_P_rms"), ("beta_rel_max", "err_beta_max"),
                 ("theta_abs_max_rad", "err_theta_max"), ("Sstar_rel_max", "err_Sstar_max")):
        assert np.isfinite(err[k]) and err[k] > 0 and err[k] == getattr(tab, f), (k, err[k])
    assert err["P_rel_rms"] <= err["P_rel_max"]
    assert info["build_time_s"] > 0


def test_s0_fast_path_matches_general_path(tab):
    V, _, th = random_points(tab, 2000, 10)
    V[:5] = [1e-14, 1e-11, 0.5, -1.0, np.nan]  # below V_min (continued), above V_max, invalid
    P = np.empty(V.size)
    nbad = T.sliding_P_s0_many(tab, V, th, P)
    P2, _, st = T.sliding_lookup_many(tab, V, np.zeros(V.size), th)
    assert nbad == np.count_nonzero(st) == 3
    np.testing.assert_array_equal(P, P2)
    # the derivative kernel evaluates the same interpolant through its general path
    P3, _, st3 = T.sliding_dPdV_many(tab, V, np.zeros(V.size), th)
    np.testing.assert_array_equal(st3, st)
    np.testing.assert_allclose(P3, P2, rtol=1e-14)


@pytest.mark.parametrize("k, m", [(0.0, 0.0), (0.18, 0.0), (2.5, 0.0), (0.0, 0.5), (0.3, 0.5), (2.5, 0.9)])
def test_theta_mapping_inverse_and_slope(k, m):
    # phi(theta) maps the theta nodes onto a uniform grid; its inverse and slope are closed forms
    spec = T.TableSpec(nx=8, nq=5, ntheta=9, theta_stretch=k, theta_quad=m, s_refine=1)
    tab = T._assemble(spec, np.zeros((8, 5, 9)), np.zeros((8, 5, 9)), np.ones((8, 9)), build_time_s=0.0)
    assert (tab.tk, tab.tm) == (k, m)
    _, _, t = T._axes(spec)
    phi_nodes = tab.t0 + tab.ht * np.arange(9)
    np.testing.assert_allclose(T.tmap_np(tab, t), phi_nodes, rtol=0, atol=1e-14)
    assert t[0] == spec.theta_min and t[-1] == spec.theta_max
    th = np.linspace(spec.theta_min, spec.theta_max, 41)
    np.testing.assert_allclose(T.theta_of_phi(T.tmap_np(tab, th), spec.theta_min, spec.theta_max, k, m), th,
                               rtol=0, atol=1e-14)
    h = 1e-6
    for x in th[1:-1]:
        ph, slope = T._tmap(tab, x)
        assert ph == pytest.approx(float(T.tmap_np(tab, x)), abs=1e-15)
        fd = (T.tmap_np(tab, x + h) - T.tmap_np(tab, x - h)) / (2 * h)
        assert slope == pytest.approx(float(fd), rel=1e-7)
    # closed-form local densities: cubic (1 + 3a y^2)/(1 + a) times quadratic 1/((1 - m) + 2 m v)
    lo = T._tmap(tab, spec.theta_min)[1]
    hi = T._tmap(tab, spec.theta_max)[1]
    assert lo == pytest.approx((1 + 3 * k) / ((1 + k) * (1 - m)), rel=1e-12)
    assert hi == pytest.approx((1 + 3 * k) / ((1 + k) * (1 + m)), rel=1e-12)
    # the middle of the phi range: v = 1/2, t = (1 - m)/2 + m/4
    t_mid = spec.theta_min + (spec.theta_max - spec.theta_min) * (0.5 * (1 - m) + 0.25 * m)
    assert T._tmap(tab, t_mid)[0] == pytest.approx(0.5 * (spec.theta_min + spec.theta_max), abs=1e-15)
    assert T._tmap(tab, t_mid)[1] == pytest.approx(1 / (1 + k), rel=1e-12)
    d = np.diff(t)
    if k > 0 or m > 0:
        assert d[0] < d[len(d) // 2]
    if m == 0:
        # nodes are denser at both ends than in the middle (local density ratio 1 + 3a)
        assert lo / T._tmap(tab, t_mid)[1] == pytest.approx(1 + 3 * k, rel=1e-12) and hi == pytest.approx(lo)
        if k > 0:
            assert d[-1] < d[len(d) // 2]


def test_theta_stretch_out_of_range():
    with pytest.raises(DomainError):
        T.TableSpec(theta_stretch=-1.0)
    for m in (-0.1, 1.0):
        with pytest.raises(DomainError):
            T.TableSpec(theta_quad=m)


def test_rupture_gap_weights_cubic_in_cube_root_of_V():
    # the S* field is interpolated along x as a cubic in z = V^(1/3): exact for such cubics,
    # weights sum to 1, and their u-derivative matches finite differences
    hx = 0.37
    for u in np.linspace(-0.2, 3.2, 23):
        w, dw = T._swx(hx, u)
        z = math.exp(hx * u / 3.0)
        zn = np.exp(hx * np.arange(4) / 3.0)
        for f in (lambda t: 1.0 + 0 * t, lambda t: 2.0 - t, lambda t: 0.3 + t * t - 0.2 * t ** 3):
            assert np.dot(w, f(zn)) == pytest.approx(f(z), rel=1e-12, abs=1e-12)
        h = 1e-6
        fd = (np.array(T._swx(hx, u + h)[0]) - np.array(T._swx(hx, u - h)[0])) / (2 * h)
        np.testing.assert_allclose(dw, fd, rtol=1e-6, atol=1e-8)
    # the NumPy twin (plain Lagrange on the nodes' V^(1/3)) agrees
    tab = T._assemble(SPEC, np.zeros((SPEC.nx, SPEC.nq, SPEC.ntheta)), np.zeros((SPEC.nx, SPEC.nq, SPEC.ntheta)),
                      np.ones(tuple(a.size for a in T._sstar_axes(SPEC))), build_time_s=0.0)
    x = np.linspace(tab.x0, tab.x_max, 101)
    ix, ux = T.stencil_np(x, tab.x0, tab.hxs, tab.s.shape[0])
    wn = T._swx_np(tab, ix, x)
    wk = np.array([T._swx(tab.hxs, u)[0] for u in ux])
    np.testing.assert_allclose(wk, wn, rtol=1e-11, atol=1e-13)


@numba.njit(cache=True)
def _pointwise(tab, V, S, theta):
    """The scalar kernel point by point: the reference for the blocked array kernels."""
    n = V.shape[0]
    P = np.empty(n)
    beta = np.empty(n)
    st = np.empty(n, dtype=np.int64)
    for i in range(n):
        P[i], beta[i], st[i] = T.sliding_lookup(tab, V[i], S[i], theta[i])
    return P, beta, st


def mixed_points(tab, seed):
    """Valid points (a quarter at S = 0) with every kind of bad input scattered over several blocks."""
    n = 3 * T._BLOCK + 17  # a partial last block
    V, S, th = random_points(tab, n, seed)
    rng = np.random.default_rng(seed)
    bad = rng.choice(n, 12, replace=False)
    sstar, _ = T.rupture_lookup_many(tab, V[bad[:3]], th[bad[:3]])
    S[bad[:3]] = sstar * np.array([1.0, 1.0 + 1e-6, 2.0])     # at the fold (ok), just and far beyond (ruptured)
    V[bad[3:6]] = [np.nan, -1.0, 0.5]                          # invalid, above V_max
    V[bad[6:8]], S[bad[6:8]] = 1e-12, [0.0, 1e-3]              # below V_min: continued at S = 0 only
    S[bad[8:10]] = [-1e-3, np.inf]
    th[bad[10:12]] = [-0.1, np.nan]
    return V, S, th


def test_blocked_lookup_matches_scalar_kernel(tab):
    V, S, th = mixed_points(tab, 21)
    P, beta, st = T.sliding_lookup_many(tab, V, S, th)
    Pr, br, sr = _pointwise(tab, V, S, th)
    np.testing.assert_array_equal(st, sr)
    assert {T.STATUS_OK, T.STATUS_RUPTURED, T.STATUS_V_RANGE, T.STATUS_S_RANGE, T.STATUS_THETA_RANGE} <= set(st)
    assert np.all(P[st != 0] == 0) and np.all(beta[st != 0] == 0) and np.all(np.isfinite(P))
    # S = 0 and bad inputs go through the scalar kernel itself
    zero = S == 0
    np.testing.assert_array_equal(P[zero], Pr[zero])
    np.testing.assert_array_equal(beta[zero], br[zero])
    ok = (st == 0) & ~zero
    assert ok.sum() > 2 * T._BLOCK
    # general S: the 64-point sums in another order (p_hat, c_hat are O(1): ~1e-16) and a few
    # ulp in r = T/T*, which q = 1 - sqrt(1 - r) magnifies by 1/(2 sqrt(1 - r)) near the fold
    sv = np.sqrt(V[ok])
    r = np.log1p(S[ok] / sv) / np.log1p(T.rupture_lookup_np(tab, V[ok], th[ok])[0] / sv)
    tol = 1e-14 + 2e-15 / np.sqrt(np.maximum(1.0 - r, 1e-16))
    scale = np.maximum(np.abs(Pr[ok]), 1.0 / T.pscale(V[ok], S[ok]))
    assert np.all(np.abs(P[ok] - Pr[ok]) / scale <= tol)
    assert np.all(np.abs(beta[ok] / br[ok] - 1.0) <= tol)
    far = r < 0.99
    assert np.max(np.abs(P[ok] - Pr[ok])[far] / scale[far]) < 1e-14


def test_check_lookups_of_the_build_are_the_array_lookups_bit_for_bit(tab):
    # measure_errors runs serial kernels (they compile in less time than the parallel ones):
    # the same values as the array kernels, so the stored errors do not change
    from pendular.bridge.tables import build as B

    V, S, th = mixed_points(tab, 23)
    P2, beta2, st2 = T.sliding_lookup_many(tab, V, S, th)
    beta_in = np.where(st2 == 0, beta2 * 1.001, 0.3)   # pinned from beside the sliding bridge, bad inputs too
    P, beta, st, thp, stp = B._lookup_checks(tab, V, S, th, beta_in)
    th2, _, stp2 = T.pinned_lookup_many(tab, V, S, beta_in, th)
    for a, b in ((P, P2), (beta, beta2), (st, st2), (thp, th2), (stp, stp2)):
        np.testing.assert_array_equal(a, b)
    assert {T.STATUS_OK, T.STATUS_RUPTURED} <= set(st) and T.STATUS_OK in set(stp)
    s, ss = B._rupture_checks(tab, V, th)
    s2, ss2 = T.rupture_lookup_many(tab, V, th)
    np.testing.assert_array_equal(s, s2)
    np.testing.assert_array_equal(ss, ss2)


def test_sliding_P_many_is_the_lookup_pressure(tab):
    V, S, th = mixed_points(tab, 22)
    P = np.full(V.size, np.nan)
    nbad = T.sliding_P_many(tab, V, S, th, P)
    P2, _, st = T.sliding_lookup_many(tab, V, S, th)
    assert nbad == np.count_nonzero(st) > 0
    np.testing.assert_array_equal(P, P2)
    with pytest.raises(DomainError, match="same length"):
        T.sliding_P_many(tab, V, S, th, P[:-1])
    with pytest.raises(DomainError, match="same length"):
        T.sliding_lookup_many(tab, V, S[:-1], th)


def test_tensor_sum3_matches_twin_and_scalar_sums():
    from pendular.bridge._interp import tensor_sum3, tensor_sum3_np, weights, weights_np

    @numba.njit
    def both(a, ix, iq, it, u):
        n = ix.shape[0]
        out = np.empty((n, 2))
        for m in range(n):
            wx = weights(u[m, 0])
            wq = weights(u[m, 1])
            wt = weights(u[m, 2])
            out[m, 0] = tensor_sum3(a, ix[m], iq[m], it[m], wx, wq, wt)
            out[m, 1] = T._sum3v(a, ix[m], wx, iq[m], wq, it[m], wt)
        return out

    rng = np.random.default_rng(5)
    a = rng.normal(size=(7, 6, 9))
    n = 500
    ix, iq, it = rng.integers(0, 4, n), rng.integers(0, 3, n), rng.integers(0, 6, n)
    u = rng.uniform(0.0, 3.0, (n, 3))
    got = both(a, ix, iq, it, u)
    ref = tensor_sum3_np(a, ix, weights_np(u[:, 0]), iq, weights_np(u[:, 1]), it, weights_np(u[:, 2]))
    scale = tensor_sum3_np(np.abs(a), ix, np.abs(weights_np(u[:, 0])), iq, np.abs(weights_np(u[:, 1])), it,
                           np.abs(weights_np(u[:, 2])))
    assert np.max(np.abs(got[:, 0] - ref) / scale) < 1e-15
    assert np.max(np.abs(got[:, 0] - got[:, 1]) / scale) < 1e-15
    # at nodes (u integer) the sum is the node value, exactly
    k = both(a, np.array([1]), np.array([2]), np.array([3]), np.array([[1.0, 2.0, 0.0]]))
    assert k[0, 0] == a[2, 4, 3]


def test_interleaved_pair_sums_equal_separate_sums(tab):
    from pendular.bridge._interp import tensor_sum3, tensor_sum3_pair, weights

    @numba.njit
    def sums(p, b, pb, ix, iq, it, u):
        out = np.empty((ix.shape[0], 4))
        for m in range(ix.shape[0]):
            wx, wq, wt = weights(u[m, 0]), weights(u[m, 1]), weights(u[m, 2])
            out[m, 0], out[m, 1] = tensor_sum3_pair(pb, ix[m], iq[m], it[m], wx, wq, wt)
            out[m, 2] = tensor_sum3(p, ix[m], iq[m], it[m], wx, wq, wt)
            out[m, 3] = tensor_sum3(b, ix[m], iq[m], it[m], wx, wq, wt)
        return out

    rng = np.random.default_rng(6)
    nx, nq, nt = tab.p.shape
    n = 400
    got = sums(tab.p, tab.b, tab.pb, rng.integers(0, nx - 3, n), rng.integers(0, nq - 3, n),
               rng.integers(0, nt - 3, n), rng.uniform(0, 3, (n, 3)))
    np.testing.assert_array_equal(got[:, :2], got[:, 2:])  # same operations per component
    # the derived array is p and b, and the lookups give the same values without it
    np.testing.assert_array_equal(tab.pb, np.stack([tab.p, tab.b], axis=-1))
    V, S, th = mixed_points(tab, 23)
    for a, b in zip(T.sliding_lookup_many(tab, V, S, th), T.sliding_lookup_many(tab._replace(pb=None), V, S, th)):
        np.testing.assert_array_equal(a, b)
    assert T.table_info(tab)["memory_MB"] == pytest.approx(
        sum(getattr(tab, f).nbytes for f in ("p", "b", "s", "p0", "b0", "pb")) / 1e6)


# --- the S* grid by fold continuation, with a stand-in branch crossing ------------------------
# Two fold sheets: A rises with theta; B runs 1e-3 above A up to THETA_X and falls beyond. The
# full solve (rupture) returns A below THETA_X and B above, like the real stable family
# at the branch crossing theta_c(V). The stand-in continuations err in the ways the real
# one could: they stay on the sheet they started on, or jump to the other one too early.
THETA_X = 1.2


@numba.njit(cache=True)
def sheet(V, theta, which):
    base = V ** (1.0 / 3.0)
    if which == 0:
        return base * (1.0 + 0.5 * theta)
    return base * (1.0 + 0.5 * min(theta, THETA_X) + 1e-3 - 0.3 * max(theta - THETA_X, 0.0))


@numba.njit(cache=True)
def fold_out(V, theta, S):
    out = np.zeros(8)
    out[1] = -1.0 / S
    out[2] = 0.3
    out[3] = theta
    out[4] = 0.5 * S
    out[6] = V
    out[7] = S
    return out


@numba.njit(cache=True)
def crossing_rupture(V, theta):
    return fold_out(V, theta, sheet(V, theta, 0 if theta < THETA_X else 1))


@numba.njit(cache=True)
def nearest_sheet(V, theta, r0, P, S):
    # stays on the nearer sheet: follows A past THETA_X (A goes on rising there)
    a = sheet(V, theta, 0)
    b = sheet(V, theta, 1)
    return fold_out(V, theta, a if abs(a - S) < abs(b - S) else b)


@numba.njit(cache=True)
def early_jump(V, theta, r0, P, S):
    # steps onto B ten nodes before the crossing (in steps of the grid below)
    return fold_out(V, theta, sheet(V, theta, 0 if theta < THETA_X - 10 * 0.0125 else 1))


@numba.njit(cache=True)
def ends_at_crossing(V, theta, r0, P, S):
    # A has no fold beyond THETA_X: the iteration fails there
    out = fold_out(V, theta, sheet(V, theta, 0 if theta < THETA_X else 1))
    if theta >= THETA_X and S < sheet(V, theta, 1) * (1.0 - 1e-4):
        out[0] = 1.0
    return out


@pytest.mark.parametrize("fold_from, raw_wrong", [(nearest_sheet, True), (early_jump, True), (ends_at_crossing, False)])
def test_fold_grid_by_continuation_equals_full_solves(fold_from, raw_wrong):
    theta = np.arange(0.0, 1.5, 0.0125)
    V = np.array([1e-6, 0.01, 0.3])
    solver = T.SolverFns(fake_sliding, crossing_rupture, "fake-crossing", fold_from)
    kernels = T._make_build_kernels(solver)
    got = T._fold_grid(V, theta, kernels)
    want = np.array([[crossing_rupture(v, t) for t in theta] for v in V])
    np.testing.assert_array_equal(got, want)
    # where the stand-in continuation errs, the continuation alone is wrong somewhere (the
    # checks are what make it right); most nodes come from it
    raw, full = kernels[2](V, theta)
    assert (raw[:, :, 7] != want[:, :, 7]).any() == raw_wrong
    assert full.mean() < 0.5
    # and without a continuation, every node is a full solve
    plain = T._make_build_kernels(T.SolverFns(fake_sliding, crossing_rupture, "fake-crossing"))
    assert plain[2] is None
    np.testing.assert_array_equal(T._fold_grid(V, theta, plain), want)
