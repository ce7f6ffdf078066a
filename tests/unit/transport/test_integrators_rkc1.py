"""RKC2's first-order landing steps (RKC1) and its stage-aware step lengths.

Checked against things the integrator does not compute itself: the damped Chebyshev
polynomial evaluated by numpy's Chebyshev class, an independent stiff solver (scipy
Radau) for the local error and its estimate, and runs with the first-order steps turned off.
"""

import math

import numpy as np
import pytest
from numpy.polynomial import Chebyshev

from pendular.backends.testing import synthetic_P, synthetic_table
from pendular.network import cubic_lattice
from pendular.transport import TransportParams, initial_state, simulate
from pendular.transport.integrators import (RKC2, TransportProblem, _fill_stages, _reach, _stages,
                                            rkc1_coefficients, rkc_coefficients)

TR, TA = math.radians(7.0), math.radians(32.0)


@pytest.fixture(scope="module")
def tab():
    return synthetic_table()


def _recursion(coef, z):
    """R_s(z): the stage recursion applied to y' = z y (h = 1), y0 = 1."""
    mut1, mu, nu, mut, gt, _ = coef
    s = mu.size - 1
    y0 = np.ones_like(z)
    prev2, prev = y0, y0 + mut1 * z * y0
    for j in range(2, s + 1):
        cur = (1 - mu[j] - nu[j]) * y0 + mu[j] * prev + nu[j] * prev2 + mut[j] * z * prev + gt[j] * z * y0
        prev2, prev = prev, cur
    return prev


@pytest.mark.parametrize("s", [2, 3, 7, 30, 120])
def test_rkc1_is_the_damped_chebyshev_polynomial_with_its_stability_interval(s):
    coef = rkc1_coefficients(s)
    beta = coef[5]
    T = Chebyshev.basis(s)
    w0 = 1.0 + 0.05 / s ** 2
    w1 = T(w0) / T.deriv()(w0)
    z = np.linspace(-beta, 0.0, 2001)
    # round-off: the slope of T_s is up to s^2 (at -beta) times the argument's round-off
    np.testing.assert_allclose(_recursion(coef, z), T(w0 + w1 * z) / T(w0), rtol=0, atol=5e-13 * s * s)
    assert beta == pytest.approx((1.0 + w0) / w1, rel=1e-12)
    assert 1.9 * s * s < beta < 2.0 * s * s
    R = _recursion(coef, z)
    assert np.all(np.abs(R) <= 1.0 + 1e-12)
    # consistent to first order (R'(0) = 1) and not second (R''(0) != 1)
    d = 1e-4
    Rp = (_recursion(coef, np.array([d])) - _recursion(coef, np.array([-d]))) / (2 * d)
    assert Rp[0] == pytest.approx(1.0, abs=1e-6)
    Rpp = (_recursion(coef, np.array([d])) - 2 + _recursion(coef, np.array([-d]))) / d ** 2
    assert abs(Rpp[0] - 1.0) > 0.1
    # three times the interval of RKC2 with the same stages
    assert beta > 2.8 * rkc_coefficients(s)[5]


def _reference(net, V0, t_end, theta):
    """Independent: scipy Radau on dV/dt = sum_j (P_j - P_i) on the bond list."""
    from scipy.integrate import solve_ivp

    i, j, _ = net.bond_list()

    def f(t, V):
        P = synthetic_P(V, theta)
        F = np.zeros_like(V)
        np.add.at(F, i, P[j] - P[i])
        np.add.at(F, j, P[i] - P[j])
        return F

    return solve_ivp(f, (0, t_end), V0, method="Radau", rtol=1e-12, atol=1e-15).y[:, -1]


def test_rkc1_step_is_first_order_and_its_estimate_is_its_local_error(tab):
    """One RKC1 step: local error O(h^2) against Radau, and the embedded estimate within 25 %
    of that error (the estimate is the step's trapezoidal defect, its leading error term)."""
    net = cubic_lattice(3)
    V0 = np.random.default_rng(4).uniform(0.01, 0.03, net.n_bridges)
    p = TransportParams(theta_r=TA, theta_a=TA, rtol=1e-4)
    pb = TransportProblem(net, tab, p, backend="numba", atol=1e-7)
    st = initial_state(net, tab, p, volumes=V0)
    pb.adopt(st)
    scheme = RKC2(pb)
    pb.flux(st, st.P, scheme.F0)
    rho = pb.spectral_bound(st)
    true_err, est = [], []
    for h in (1e-5, 5e-6, 2.5e-6, 1.25e-6):
        s = scheme._stages1(h, rho)
        err, bad, _ = scheme._attempt(st, h, s, st.t + h, order=1)
        assert bad < 0
        D = scheme._Ds.copy()
        ref = _reference(net, V0, h, TA)
        w = 1e-7 + 1e-4 * np.maximum(np.abs(V0), np.abs(V0 + D))
        true_err.append(math.sqrt(np.mean(((V0 + D - ref) / w) ** 2)))
        est.append(err)
    rates = np.log2(np.array(true_err[:-1]) / np.array(true_err[1:]))
    assert np.all(np.abs(rates - 2.0) < 0.15) and abs(rates[-1] - 2.0) < 0.05, (true_err, rates)
    ratio = np.array(est) / np.array(true_err)
    assert np.all(np.abs(ratio - 1.0) < 0.25), ratio
    assert abs(sum(D)) < 1e-15 * net.n_bridges     # a zero-sum increment: volume conserved


def test_fill_stages_takes_the_cheaper_step_per_unit_time():
    rho = 1.0
    for s in range(3, 60):
        lo, hi = _reach(s - 1), _reach(s)
        assert _stages(lo, rho) == s - 1 and _stages(hi, rho) == s and _stages(hi * 1.001, rho) == s + 1
        assert _reach(s) < rkc_coefficients(s)[5]        # within the exact stability interval
        for x in np.linspace(lo * 1.0001, hi, 7):
            h = _fill_stages(x, rho, 0.0)
            assert h <= x
            # never more work per unit time than the proposal
            assert _stages(h, rho) / h <= _stages(x, rho) / x * (1 + 1e-12)
    assert _fill_stages(1.5, 1.0, 0.0) == 1.5     # two stages: nothing lower to take


def _setup_b(tab, L=5, order1=True, rtol=1e-4, t_end=1.0, monkeypatch=None, **kw):
    net = cubic_lattice(L)
    p = TransportParams(theta_r=TR, theta_a=TA, rtol=rtol)
    st = initial_state(net, tab, p, mean_volume=0.02, seed=7)
    grid = np.concatenate([[0.0], np.geomspace(1e-5, t_end, 40)])
    if not order1:
        monkeypatch.setattr(RKC2, "ORDER1_STAGES", 0)
    return simulate(net, st, p, table=tab, integrator="rkc", t_end=t_end, output_times=grid,
                    progress=False, **kw), grid


def test_landing_steps_with_rkc1_keep_the_accuracy_of_rkc2(tab, monkeypatch):
    """Fewer flux evaluations; sigma_v^2, sigma_p^2 within 1 % of a tight RKC2-only run wherever
    they exceed 1e-6 of their start, and as close as the RKC2-only run at the same tolerance
    (rtol = 1e-5: on this small lattice RKC2 alone is 2 % off at rtol = 1e-4 where sigma_p^2 is
    near 1e-6 of its start, before any first-order step, with or without them)."""
    orders = []
    orig = RKC2._attempt

    def counted(self, st, h, s, t_new, order=2):
        r = orig(self, st, h, s, t_new, order)
        orders.append((order, r[0] is not None and r[0] <= 1.0))
        return r

    monkeypatch.setattr(RKC2, "_attempt", counted)
    mixed, _ = _setup_b(tab, rtol=1e-5)
    n1 = sum(1 for o, ok in orders if o == 1 and ok)
    assert n1 >= 5, orders
    with monkeypatch.context() as m:
        only2, _ = _setup_b(tab, order1=False, rtol=1e-5, monkeypatch=m)
        ref, _ = _setup_b(tab, order1=False, rtol=1e-8, monkeypatch=m)
    assert mixed.stats["rhs_evaluations"] < 0.9 * only2.stats["rhs_evaluations"]
    for key in ("sigma_v2", "sigma_p2"):
        r = ref.series[key]
        mask = r > 1e-6 * r[0]
        assert mask.sum() >= 20
        rel = np.abs(mixed.series[key] - r)[mask] / r[mask]
        rel2 = np.abs(only2.series[key] - r)[mask] / r[mask]
        assert rel.max() < 0.01 and rel.max() < 1.5 * rel2.max() + 1e-3, (key, rel.max(), rel2.max())
    st = mixed.state
    assert np.all(np.abs(mixed.series["volume_drift"]) < 1e-13)
    assert np.all((st.theta >= TR) & (st.theta <= TA))


def test_restart_through_rkc1_steps_is_bit_for_bit(tab, monkeypatch):
    net = cubic_lattice(4)
    p = TransportParams(theta_r=TR, theta_a=TA)
    grid = np.geomspace(1e-4, 1.0, 25)
    used = []
    orig = RKC2._attempt

    def counted(self, st, h, s, t_new, order=2):
        r = orig(self, st, h, s, t_new, order)
        if order == 1 and r[0] is not None and r[0] <= 1.0:
            used.append(st.t)
        return r

    monkeypatch.setattr(RKC2, "_attempt", counted)
    full = simulate(net, initial_state(net, tab, p, mean_volume=0.02, seed=5), p, table=tab,
                    t_end=1.0, output_times=grid, progress=False)
    ck = []
    simulate(net, initial_state(net, tab, p, mean_volume=0.02, seed=5), p, table=tab, t_end=grid[15],
             output_times=grid[:16], progress=False, checkpoint_cb=ck.append)
    rest = simulate(net, None, p, table=tab, t_end=1.0, output_times=grid, resume=ck[-1], progress=False)
    for k in ("V", "beta", "theta", "mode", "P"):
        assert np.array_equal(getattr(full.state, k), getattr(rest.state, k)), k
    assert full.state.n_steps == rest.state.n_steps
    # first-order steps were taken both before and after the checkpoint
    assert min(used) < grid[15] < max(used), used
    for k in full.series:
        assert np.array_equal(full.series[k], rest.series[k]), k
