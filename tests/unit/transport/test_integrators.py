"""Integrators: conservation, positivity, theta bounds, convergence order against an
independent solver, Euler vs RKC agreement, mean field vs network, restart, NaN detection."""

import math

import numpy as np
import pytest

from pendular.backends.testing import synthetic_P, synthetic_table
from pendular.errors import ConfigError
from pendular.network import cubic_lattice, make_network
from pendular.transport import (INTEGRATORS, IntegrationError, TransportParams, initial_state,
                                simulate)
from pendular.transport.integrators import rkc_coefficients

TR, TA = math.radians(7.0), math.radians(32.0)


@pytest.fixture(scope="module")
def tab():
    return synthetic_table()


def _run(tab, net, integrator, t_end=0.05, seed=1, mean=0.02, n_output=8, **kw):
    p = TransportParams(theta_r=kw.pop("theta_r", TR), theta_a=kw.pop("theta_a", TA), **kw)
    st = initial_state(net, tab, p, mean_volume=mean, seed=seed)
    return simulate(net, st, p, table=tab, integrator=integrator, t_end=t_end, n_output=n_output,
                    progress=False)


def test_registry_and_bad_name():
    assert {"euler", "rkc"} <= set(INTEGRATORS)
    with pytest.raises(ConfigError, match="integrator"):
        simulate(cubic_lattice(3), None, TransportParams(theta_r=TR, theta_a=TA), table=0,
                 integrator="leapfrog", t_end=1.0)


@pytest.mark.parametrize("name", sorted(INTEGRATORS))
def test_conservation_positivity_and_angle_bounds(tab, name):
    net = cubic_lattice(4)
    r = _run(tab, net, name, t_end=0.05)
    st = r.state
    drift = r.series["volume_drift"]
    assert np.all(np.abs(drift) < 1e-13), drift
    assert np.all(r.series["V_min"] > 0)
    assert np.all((st.theta >= TR) & (st.theta <= TA))
    assert np.all(st.theta[st.mode == 1] == TA) and np.all(st.theta[st.mode == -1] == TR)
    # all three modes occur during the relaxation and the pressure variance decays
    for f in ("fraction_advancing", "fraction_pinned", "fraction_receding"):
        assert r.series[f].max() > 0, f
    assert r.series["sigma_p2"][-1] < 1e-2 * r.series["sigma_p2"][0]
    assert r.stats["rhs_evaluations"] > 0 and r.stats["bridge_steps_per_s"] > 0


def test_rkc_coefficients_stability_interval():
    for s in (2, 5, 20, 200):
        *_, beta = rkc_coefficients(s)
        assert 0.65 * (s * s - 1) < beta < 0.67 * s * s


def _smooth_problem(tab):
    """dtheta = 0 (single-valued P), moderate volumes: a smooth ODE."""
    net = cubic_lattice(3)
    V0 = np.random.default_rng(4).uniform(0.01, 0.03, net.n_bridges)
    return net, V0


def _reference_solution(net, V0, t_end, theta):
    """Independent: scipy Radau on dV/dt = sum_j (P_j - P_i), P = -cos(theta) sqrt(2 pi/V), bond list."""
    from scipy.integrate import solve_ivp

    i, j, _ = net.bond_list()

    def f(t, V):
        P = synthetic_P(V, theta)
        F = np.zeros_like(V)
        np.add.at(F, i, P[j] - P[i])
        np.add.at(F, j, P[i] - P[j])
        return F

    sol = solve_ivp(f, (0, t_end), V0, method="Radau", rtol=1e-11, atol=1e-14)
    return sol.y[:, -1]


@pytest.mark.parametrize("name,order", [("euler", 1), ("rkc", 2)])
def test_convergence_order_against_independent_solver(tab, name, order):
    net, V0 = _smooth_problem(tab)
    t_end = 4e-4   # t_end / 8 is below forward Euler's stability limit
    ref = _reference_solution(net, V0, t_end, TA)
    errs = []
    for n in (8, 16, 32, 64):
        # rtol = 1 with atol huge: the error control never rejects, steps are h_max
        p = TransportParams(theta_r=TA, theta_a=TA, h_max=t_end / n, rtol=1.0, atol=1e3, cfl=1.0)
        st = initial_state(net, tab, p, volumes=V0)
        r = simulate(net, st, p, table=tab, integrator=name, t_end=t_end, output_times=[t_end],
                     progress=False)
        assert r.state.n_steps == n
        errs.append(np.max(np.abs(r.state.V - ref)))
    rates = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(rates > order - 0.2) and abs(rates[-1] - order) < 0.15, (errs, rates)


def test_adaptive_rkc_meets_tolerance_against_independent_solver(tab):
    net, V0 = _smooth_problem(tab)
    ref = _reference_solution(net, V0, 0.05, TA)
    p = TransportParams(theta_r=TA, theta_a=TA, rtol=1e-7)
    st = initial_state(net, tab, p, volumes=V0)
    r = simulate(net, st, p, table=tab, integrator="rkc", t_end=0.05, progress=False)
    # the table reproduces P to ~1e-7 (cos interpolation), so the target is 1e-6 relative
    np.testing.assert_allclose(r.state.V, ref, rtol=1e-6)


def test_rkc_reproduces_converged_euler_with_hysteresis(tab):
    """sigma_v^2(t), sigma_p^2(t) within 1% wherever they exceed 1e-6 of their initial value.

    Forward Euler at its stable step is itself off by O(h) (about 2% in sigma_p^2
    at cfl = 0.1 here), so the reference is its Richardson extrapolation
    2 E(h) - E(2h) from cfl = 0.2 and 0.1; RKC must also lie closer to the finer Euler.
    """
    net = cubic_lattice(3)
    grid = np.geomspace(1e-6, 0.1, 11)
    res = {}
    for name, kw in (("euler", dict(cfl=0.2)), ("euler2", dict(cfl=0.1)), ("rkc", dict(rtol=1e-6))):
        p = TransportParams(theta_r=TR, theta_a=TA, **kw)
        st = initial_state(net, tab, p, mean_volume=0.02, seed=3)
        res[name] = simulate(net, st, p, table=tab, integrator=name.rstrip("2"), t_end=0.1,
                             output_times=grid, progress=False)
    for key in ("sigma_v2", "sigma_p2"):
        e1, e2, k = (res[n].series[key] for n in ("euler", "euler2", "rkc"))
        ref = 2 * e2 - e1
        m = ref > 1e-6 * ref[0]
        assert m.sum() >= 8
        rel = np.abs(k[m] - ref[m]) / ref[m]
        assert rel.max() < 0.01, (key, rel)
        late = m & (np.arange(m.size) > m.size // 2)
        assert np.all(np.abs(k - e2)[late] <= np.abs(k - e1)[late]), key
    # RKC at rtol 1e-6 still needs < 1/3 of the flux evaluations of Euler at cfl 0.1 (the ratio
    # was 5 with the Gershgorin bound; the spectral bound gives Euler 5/3 larger steps)
    assert res["rkc"].stats["rhs_evaluations"] < res["euler2"].stats["rhs_evaluations"] / 3


def test_meanfield_equals_network_on_a_star(tab):
    """All bridges on one bead: the network flux is exactly C n (<P> - P_i) = mean field with C = n/(n-1)."""
    n = 24
    net = make_network(np.zeros(n, int), np.arange(1, n + 1), n + 1)
    assert net.mean_coordination() == n - 1
    out = {}
    for model, C in (("network", 1.0), ("meanfield", n / (n - 1))):
        p = TransportParams(theta_r=TR, theta_a=TA, C_meanfield=C, rtol=1e-8)
        st = initial_state(net, tab, p, mean_volume=0.02, seed=8)
        out[model] = simulate(net, st, p, table=tab, model=model, t_end=0.05, progress=False)
    np.testing.assert_allclose(out["network"].state.V, out["meanfield"].state.V, rtol=1e-6)
    np.testing.assert_allclose(out["network"].series["sigma_v2"], out["meanfield"].series["sigma_v2"],
                               rtol=1e-5)


@pytest.mark.parametrize("name", sorted(INTEGRATORS))
def test_restart_is_bit_for_bit(tab, name):
    net = cubic_lattice(4)
    p = TransportParams(theta_r=TR, theta_a=TA)
    grid = np.geomspace(1e-5, 0.02, 6)
    full = simulate(net, initial_state(net, tab, p, mean_volume=0.02, seed=5), p, table=tab,
                    integrator=name, t_end=0.02, output_times=grid, progress=False)
    ck = []
    simulate(net, initial_state(net, tab, p, mean_volume=0.02, seed=5), p, table=tab, integrator=name,
             t_end=grid[3], output_times=grid[:4], progress=False, checkpoint_cb=ck.append)
    assert ck and ck[-1]["state"]["t"] == grid[3]
    rest = simulate(net, None, p, table=tab, integrator=name, t_end=0.02, output_times=grid,
                    resume=ck[-1], progress=False)
    for k in ("V", "beta", "theta", "mode", "P"):
        assert np.array_equal(getattr(full.state, k), getattr(rest.state, k)), k
    assert full.state.n_steps == rest.state.n_steps
    assert np.array_equal(full.t, rest.t)
    for k in full.series:
        assert np.array_equal(full.series[k], rest.series[k]), k


def test_nan_is_detected_with_place_and_time_and_last_good_state(tab):
    net = cubic_lattice(3, conductance=1e306)   # fluxes overflow to inf
    p = TransportParams(theta_r=TR, theta_a=TA)
    st = initial_state(net, tab, p, mean_volume=0.02, seed=2)
    V0 = st.V.copy()
    saved = []
    with pytest.raises(IntegrationError, match=r"NaN/inf.*bridge \d+.*t = 0") as ei:
        simulate(net, st, p, table=tab, t_end=1.0, progress=False, checkpoint_cb=saved.append)
    e = ei.value
    assert e.t == 0.0 and 0 <= e.index < net.n_bridges
    assert np.array_equal(e.state.V, V0) and np.all(np.isfinite(e.state.P))
    assert saved and np.array_equal(saved[-1]["state"]["V"], V0)


def test_tiny_bridge_fills_as_the_small_volume_law(tab):
    """A bridge far below the table's V_min (asymptotics) fills as dV/dt = 10 cos(theta_a) sqrt(2 pi/V) + sum_j P_j."""
    from scipy.integrate import solve_ivp

    net = cubic_lattice(3)
    V = np.full(net.n_bridges, 0.02)
    V[0] = 1e-14
    # atol far below the tiny volume, so its relative error is controlled too (the
    # default atol = 1e-3 rtol <V> lets a 1e-7 bridge carry a ~1e-3 relative error)
    p = TransportParams(theta_r=TR, theta_a=TA, rtol=1e-6, atol=1e-20)
    st = initial_state(net, tab, p, volumes=V)
    t_end = 1e-7
    grid = np.geomspace(1e-12, t_end, 6)
    rho = []
    r = simulate(net, st, p, table=tab, t_end=t_end, output_times=grid, progress=False,
                 n_initial_bins=2, observers=[lambda t, s: rho.append((t, s.extra.get("rho", 0.0)))])
    sumPj = 10 * float(synthetic_P(0.02, TA))
    sol = solve_ivp(lambda t, v: 10 * np.cos(TA) * np.sqrt(2 * np.pi / v) + sumPj, (0, t_end), [1e-14],
                    t_eval=grid, rtol=1e-10, atol=1e-20)
    tiny = r.binned_V[1:, 0]   # bin 0 holds only the tiny bridge
    assert r.init_count[0] == 1
    np.testing.assert_allclose(tiny, sol.y[0], rtol=2e-3)
    # the stiffness bound decays like 1/t once the bridge fills (V ~ t^2/3, dP/dV ~ V^-3/2;
    # the steeper pinned slope below V adds a factor ~V^-1/4 ~ t^-1/6 for this table)
    t, rh = np.array(rho[2:]).T
    slope = np.polyfit(np.log(t), np.log(rh), 1)[0]
    assert -1.25 < slope < -0.95, slope


def test_volumes_outside_the_table_are_refused_before_work(tab):
    from pendular.errors import DomainError

    net = cubic_lattice(3)
    p = TransportParams(theta_r=TR, theta_a=TA)
    V = np.full(net.n_bridges, 0.02)
    V[7] = 5.0   # above the synthetic table's V_max = 1
    with pytest.raises(DomainError, match="bridge 7"):
        initial_state(net, tab, p, volumes=V)
    V[7] = -1.0
    with pytest.raises(DomainError, match=r"volumes\[7\]"):
        initial_state(net, tab, p, volumes=V)
    with pytest.raises(DomainError, match="mean_volume"):
        initial_state(net, tab, p, mean_volume=-0.02, seed=1)


def test_a_bridge_at_the_table_edge_runs(tab):
    """V = V_max exactly: the upward difference of the stiffness bound leaves the table, the
    downward one is used; volumes relax towards the mean, never beyond the largest (dtheta = 0)."""
    net = cubic_lattice(3)
    p = TransportParams(theta_r=TA, theta_a=TA)
    V = np.full(net.n_bridges, 0.3)
    V[0] = 1.0
    st = initial_state(net, tab, p, volumes=V)
    r = simulate(net, st, p, table=tab, t_end=0.01, progress=False)
    assert r.state.V.max() < 1.0
    assert np.all(np.diff(r.series["V_max"]) <= 0)
