"""The Simulation engine: inputs, output grid, the liquid rule, checkpoints and restarts.

Fast tests on the analytic synthetic table (touching beads); the rupture events on
gapped packings with the real table are in tests/validation/test_setup_a_physics.py
and test_simulation_packing.py.
"""

import math

import numpy as np
import pytest

from pendular.backends.testing import synthetic_table
from pendular.errors import ConfigError, DomainError
from pendular.network import cubic_lattice, make_network
from pendular.simulation import ExponentialVolumes, Hysteresis, Liquid, OutputGrid, Simulation

H = Hysteresis.from_degrees(7.0, 32.0)


@pytest.fixture(scope="module")
def tab():
    return synthetic_table()


# ---------------------------------------------------------------- inputs
def test_angles_are_radians_and_degrees_are_caught():
    assert H.theta_r == pytest.approx(math.radians(7.0)) and H.degrees == pytest.approx((7.0, 32.0))
    with pytest.raises(DomainError, match=r"above pi/2.*radians.*math.radians\(32\)"):
        Hysteresis(math.radians(7.0), 32.0)
    with pytest.raises(DomainError, match="theta_a"):
        Hysteresis(0.5, 0.4)
    with pytest.raises(DomainError, match="theta_r"):
        Hysteresis(-0.1, 0.4)
    with pytest.raises(DomainError, match="theta_a"):
        Hysteresis(0.1, math.radians(86.0))     # beyond the tables' 85 deg
    assert Hysteresis(0.3, 0.3).dtheta == 0.0


def test_exponential_volumes_are_the_seeded_numpy_draw():
    V, k = ExponentialVolumes(mean=0.02, seed=7).draw(1000)
    ref = np.random.Generator(np.random.PCG64(7)).exponential(0.02, 1000)
    assert k == 0 and np.array_equal(V, ref)
    V2, k2 = ExponentialVolumes(mean=0.3, seed=7).draw(5000, v_max=1.0)
    assert k2 > 0 and V2.max() <= 1.0 and V2.min() > 0
    with pytest.raises(DomainError, match="mean volume"):
        ExponentialVolumes(mean=0.0)
    with pytest.raises(ConfigError, match="seed"):
        ExponentialVolumes(seed=-1)


def test_simulation_refuses_bad_inputs_before_work(tab):
    net = cubic_lattice(3)
    with pytest.raises(ConfigError, match="Hysteresis"):
        Simulation(net, (0.1, 0.5), table=tab)
    with pytest.raises(ConfigError, match="model"):
        Simulation(net, H, table=tab, model="mf")
    with pytest.raises(ConfigError, match="integrator"):
        Simulation(net, H, table=tab, integrator="leapfrog")
    with pytest.raises(DomainError, match=r"volumes\[4\]"):
        V = np.full(net.n_bridges, 0.02)
        V[4] = 2.0   # above the table's V_max = 1
        Simulation(net, H, table=tab, volumes=V)


# ---------------------------------------------------------------- output grid
def test_output_grid_times():
    g = OutputGrid(n_times=11, t_first=1e-4)
    t = g.times(1.0)
    assert t[0] == 0.0 and t[-1] == 1.0 and t.size == 11
    np.testing.assert_allclose(np.diff(np.log(t[1:])), math.log(10) * 4 / 9, rtol=1e-12)  # 10 points over 4 decades
    p = g.pdf_grid(t)
    assert p[0] == 0.0 and p[-1] == 1.0 and p.size == 5
    # a PDF time a round-off below t_end is t_end itself, not a step of 1e-17 (the RKC underflow)
    near = float(np.logspace(-5, np.log10(0.3), 41)[-1])
    assert near != 0.3
    t2 = OutputGrid(n_times=5, pdf_times=(near,)).times(0.3)
    assert t2[-1] == 0.3 and np.all(np.diff(t2) > 1e-9)


def test_output_grid_extension_keeps_the_recorded_part():
    t = OutputGrid(n_times=6, t_first=1e-3).times(1.0)
    e = OutputGrid.extend(t, 100.0)
    assert np.array_equal(e[: t.size], t) and e[-1] == 100.0
    step = np.diff(np.log(e[t.size - 2:]))
    np.testing.assert_allclose(step[:-1], math.log(10) * 3 / 4, rtol=1e-9)   # 5 points over 3 decades
    assert 0 < step[-1] <= math.log(10) * 3 / 4 + 1e-12                       # the last lands on t_end


# ---------------------------------------------------------------- the liquid rule
def test_rupture_rule_splits_between_beads_and_spreads_over_their_bridges():
    # bead 0 carries bridges 0 (0-1), 1 (0-2), 2 (0-3); bead 1 only bridge 0; bead 3 also bridge 3 (3-4)
    a = np.array([0, 0, 0, 3])
    b = np.array([1, 2, 3, 4])
    liq = Liquid((a, b), 4, 5)
    assert liq.all_alive and liq._csr is None            # nothing is built before the first rupture
    V = np.array([0.8, 0.1, 0.2, 0.3])
    total = V.sum()
    got = liq.rupture([0], V)
    assert list(got) == [1, 2]
    np.testing.assert_allclose(V, [0.0, 0.1 + 0.2, 0.2 + 0.2, 0.3])   # half of 0.8 over bead 0's two others
    assert liq.film[1] == pytest.approx(0.4)                           # bead 1 has no bridge left: a film
    assert V.sum() + liq.film.sum() == pytest.approx(total, rel=1e-15)
    # rupturing bridge 2 next: half to bead 0 (bridge 1), half to bead 3 (bridge 3)
    liq.rupture([2], V)
    np.testing.assert_allclose(V, [0.0, 0.3 + 0.2, 0.0, 0.3 + 0.2])
    assert list(liq.ids) == [1, 3]
    assert V.sum() + liq.film.sum() == pytest.approx(total, rel=1e-15)


# ---------------------------------------------------------------- checkpoints and restarts
def _sim(tab, L=4, seed=5):
    return Simulation(cubic_lattice(L), H, volumes=ExponentialVolumes(0.02, seed), table=tab)


def _same(a, b, pdf=True):
    for k in a.dataset.data_vars:
        if not pdf and "pdf_time" in a.dataset[k].dims:
            continue
        assert np.array_equal(a.dataset[k].values, b.dataset[k].values, equal_nan=True), k
    assert np.array_equal(a.t, b.t)
    for k in ("V", "beta", "theta", "mode", "P"):
        assert np.array_equal(getattr(a.state, k), getattr(b.state, k)), k


@pytest.mark.parametrize("integrator", ["rkc", "euler"])
def test_restart_from_every_checkpoint_is_bit_for_bit(tab, integrator):
    """Checkpoints after every step, also those that end exactly on an output time before it is
    recorded (the row a restart used to drop): each restart gives the straight run's results."""
    grid = OutputGrid(n_times=8, t_first=1e-5)
    t_end = 1e-3 if integrator == "rkc" else 2e-4
    sims = []
    ref = None
    saved = []
    s = _sim(tab)
    s.integrator = integrator
    ref = s.run(t_end, output=grid, progress=False, checkpoint_every=0.0, checkpoint_cb=saved.append)
    assert len(saved) > 10
    on_grid = [p for p in saved if p["state"]["t"] in set(ref.t.tolist())]
    assert on_grid, "no checkpoint landed on an output time"
    for payload in saved[:: max(1, len(saved) // 25)] + on_grid:
        r = _sim(tab)
        r.integrator = integrator
        r.resume(payload)
        _same(ref, r.run(t_end, progress=False))
        sims.append(r)
    assert sims


def test_restart_may_extend_t_end(tab):
    grid = OutputGrid(n_times=10, t_first=1e-5)
    s = _sim(tab)
    short = s.run(0.01, output=grid, progress=False)
    payload = s.payload()
    # continuing in the same object and from the checkpoint give the same extended run
    longer = s.run(0.04, progress=False)
    r = _sim(tab)
    r.resume(payload)
    again = r.run(0.04, progress=False)
    _same(longer, again)
    assert np.array_equal(longer.t[: short.t.size], short.t) and longer.t[-1] == 0.04
    # a straight run on the same output times takes the same steps: bit for bit
    straight = _sim(tab).run(0.04, output=longer.t[1:], progress=False)
    _same(longer, straight, pdf=False)    # (its PDFs are taken at other times)
    assert longer.pdf_t[-1] == 0.04
    # and on its own default grid it agrees within the integrator's tolerance
    plain = _sim(tab).run(0.04, output=grid, progress=False)
    assert plain.series["sigma_v2"][-1] == pytest.approx(longer.series["sigma_v2"][-1], rel=1e-3)


def test_finished_run_resumes_to_the_same_results(tab):
    s = _sim(tab, L=3)
    res = s.run(0.01, output=OutputGrid(n_times=6), progress=False)
    r = _sim(tab, L=3)
    r.resume(s.payload())
    again = r.run(progress=False)
    _same(res, again)
    assert again.stats["rhs_evaluations_run"] == 0


def test_resume_refuses_another_run(tab):
    s = _sim(tab, L=3)
    s.run(0.01, output=OutputGrid(n_times=4), progress=False)
    other = Simulation(cubic_lattice(3), H, table=tab, model="meanfield")
    with pytest.raises(ConfigError, match="model"):
        other.resume(s.payload())
    with pytest.raises(ConfigError, match="format"):
        other.resume({"format": "x"})


def test_results_dataset_and_summary(tab):
    res = _sim(tab, L=3).run(0.01, output=OutputGrid(n_times=7), progress=False, save_state=True)
    ds = res.dataset
    assert ds.sizes["time"] == 7 and ds["sigma_v2"].attrs["units"] == "R0^6"
    assert ds.attrs["seed"] == 5 and ds.attrs["theta_a"] == pytest.approx(H.theta_a)
    assert np.array_equal(ds["V"].values, res.state.V)
    s = res.summary()
    for k in ("n_bridges", "sigma_v2", "sigma_p2", "volume_drift", "fraction_advancing", "fraction_pinned",
              "fraction_receding", "rhs_evaluations", "wall_s", "bridge_steps_per_s", "series"):
        assert k in s
    assert abs(s["volume_drift"]) < 1e-13
    assert s["fraction_advancing"] + s["fraction_pinned"] + s["fraction_receding"] == pytest.approx(1.0)


def test_network_without_bridges_is_refused(tab):
    net = make_network(np.zeros(0, int), np.zeros(0, int), 3)
    with pytest.raises(DomainError, match="no bridges"):
        Simulation(net, H, table=tab)


def test_contact_angle_classes(tab):
    """Classes count angles (the paper's Fig. 5c), not labels: an advancing bridge sits at theta_a, so
    it is near theta_a; a receding one near theta_r; the three classes partition the bridges."""
    res = _sim(tab, L=4).run(0.05, output=OutputGrid(n_times=12, theta_class=math.radians(2.0)), progress=False)
    s = res.series
    total = s["fraction_theta_near_a"] + s["fraction_theta_mid"] + s["fraction_theta_near_r"]
    np.testing.assert_allclose(total, 1.0, atol=1e-12)
    assert np.all(s["fraction_theta_near_a"] >= s["fraction_advancing"] - 1e-12)
    assert np.all(s["fraction_theta_near_r"] >= s["fraction_receding"] - 1e-12)
    assert s["fraction_theta_near_a"][0] == 1.0 and s["fraction_theta_mid"][-1] > 0.0
    flat = Simulation(cubic_lattice(4), Hysteresis.from_degrees(20, 20), volumes=ExponentialVolumes(0.02, 5),
                      table=tab).run(0.01, output=OutputGrid(n_times=5), progress=False)
    assert np.all(flat.series["fraction_theta_near_a"] == 1.0)     # dtheta = 0: every angle is theta_a
    assert "fraction_theta_mid" in flat.summary() and "fraction_theta_mid" in flat.summary()["series"]
