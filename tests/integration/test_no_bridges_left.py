"""A phase with no bridges left is a state of the run, not a failure (DESIGN "Session 8 contracts").

Two equal spheres with one bridge: pulled apart until the only bridge ruptures at the exact
rupture gap (the Young-Laplace solver ``pendular.bridge.profile.rupture_nb``, not our table),
the run goes on with the liquid in the two beads' films; on a trajectory the spheres are then
pushed together again and the bridge forms anew from the films, holding all the liquid. The
empty-set observables are the documented convention (counts 0, moments 0, never NaN).
"""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from pendular.bridge import profile as pr
from pendular.io.trajectory import read_trajectory
from pendular.network import make_network
from pendular.simulation import Hysteresis, Simulation
from pendular.simulation.moving import GAP_RUPTURE_RTOL
from pendular.simulation.trajectory import TrajectoryRun

DATA = Path(__file__).resolve().parents[1] / "data"
V = 0.01
TH = math.radians(25.0)


def _generator():
    spec = importlib.util.spec_from_file_location("make_sheared_trajectory", DATA / "make_sheared_trajectory.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def tab():
    from pendular.bridge.tables import get_table

    return get_table(progress=False)


def _scalars_nan_free(ds, names):
    for k in names:
        assert np.all(np.isfinite(ds[k].values)), k


def test_engine_runs_on_after_the_only_bridge_ruptures(tab, tmp_path):
    # theta_r = theta_a: the bridge slides at theta and ruptures where S reaches the exact S*(V, theta)
    net = make_network([0], [1], 2, S=np.zeros(1))
    sim = Simulation(net, Hysteresis(TH, TH), volumes=[V], table=tab, integrator="rkc")
    sim.move_gaps([0.4], 1.0)
    res = sim.run(2.0, output=np.linspace(0.05, 2.0, 40), progress=False)
    (t_r, bridge, S_r, V_r), = sim.gap_ruptures
    S_star = pr.rupture_nb(V, TH)[-1]
    assert abs(S_r / S_star - 1.0) <= GAP_RUPTURE_RTOL + tab.err_Sstar_max
    assert V_r == pytest.approx(V, rel=1e-12)          # no neighbour: the volume never moved
    ds = res.dataset
    n = ds["n_alive"].values
    assert n[0] == 1 and n[-1] == 0 and float(ds["time"].values[-1]) == 2.0
    after = ds["time"].values > t_r
    assert np.all(n[after] == 0) and np.all(n[~after] == 1)
    # the liquid went to the two beads' films, half each, exactly
    np.testing.assert_array_equal(sim.liquid.film, [V_r / 2, V_r / 2])
    assert np.max(np.abs(ds["volume_drift"].values)) <= 1e-15
    # the empty-set convention: moments and fractions 0 (never NaN), films hold everything
    for k in ("mean_V", "sigma_v2", "mean_P", "sigma_p2", "V_min", "V_max", "mean_theta", "total_V",
              "fraction_advancing", "fraction_pinned", "fraction_receding", "fraction_theta_mid"):
        assert np.all(ds[k].values[after] == 0.0), k
    np.testing.assert_allclose(ds["film_V"].values[after], V, rtol=1e-15)
    from pendular.simulation.recorder import SERIES

    _scalars_nan_free(ds, SERIES)
    assert np.all(ds["volume_pdf"].values[-1] == 0.0)
    assert res.summary()["n_bridges_final"] == 0
    # a continued run with no bridges goes on too, and the file is written and read back
    res = sim.run(3.0, progress=False)
    assert float(res.dataset["time"].values[-1]) == 3.0 and res.dataset["n_alive"].values[-1] == 0
    from pendular.io.results import open_results

    res.write(tmp_path / "empty.nc")
    back = open_results(tmp_path / "empty.nc")
    assert int(back["n_alive"].values[-1]) == 0


def _two_sphere_dumps(tmp_path, gen, gaps):
    """Two unit spheres along x at the given surface gaps [R0] (negative: overlap), one frame per gap."""
    text = ""
    bounds = np.array([[-10.0, 10.0], [-10.0, 10.0], [-10.0, 10.0]])
    for k, s in enumerate(gaps):
        xyz = np.array([[-1.0 - s / 2, 0.0, 0.0], [1.0 + s / 2, 0.0, 0.0]])
        text += gen.dump_text(1000 * k, np.array([1, 2]), xyz, np.ones(2), bounds)
    p = tmp_path / "two.dump"
    p.write_text(text.replace("pp pp ff", "ff ff ff"))
    return p


@pytest.mark.parametrize("flow", [True, False])
def test_trajectory_frames_without_bridges_then_a_new_one(tab, tmp_path, flow):
    # touching (1e-3 overlap), pulled to 0.5 R0 (beyond S* of V = 0.01: ~0.2), held, pushed together again
    p = _two_sphere_dumps(tmp_path, _generator(), [-1e-3, 0.5, 0.5, -1e-3, -1e-3])
    tr = TrajectoryRun(read_trajectory(p), Hysteresis(TH, TH), volumes=np.array([V]), dt=1e-3, T0=1.0,
                       table=tab)
    res = tr.run(flow=flow)
    ds = res.dataset
    np.testing.assert_array_equal(ds["n_bridges"].values, [1, 0, 0, 1, 1])
    np.testing.assert_array_equal(ds["n_ruptured"].values, [0, 1, 0, 0, 0])
    np.testing.assert_array_equal(ds["n_formed"].values, [0, 0, 0, 1, 0])
    assert np.max(np.abs(ds["volume_drift"].values)) <= 1e-15
    # frames without bridges: the liquid in the films, moments by the empty-set convention
    np.testing.assert_allclose(ds["film_V"].values[1:3], V, rtol=1e-15)
    for k in ("mean_V", "sigma_v2", "fraction_advancing", "fraction_pinned", "fraction_receding"):
        assert np.all(ds[k].values[1:3] == 0.0), k
    _scalars_nan_free(ds, [k for k in ds.data_vars])
    # the new bridge took both films: all the liquid, at theta_a, films empty again
    a, b, st = tr.final_bridges
    assert (int(a[0]), int(b[0])) == (0, 1)
    assert st.V[0] == pytest.approx(V, rel=1e-15) and st.theta[0] == TH
    assert ds["film_V"].values[-1] == 0.0
    s = res.summary()
    assert s["n_formed"] == 1 and s["n_ruptured"] == 1 and s["n_bridges_final"] == 1
