"""Liquid along DEM trajectories: conservation through ruptures and formations, identical frames = a static
run, bridges keep their state by pair key, the CLI (--json keys, exit 2)."""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pendular import ExponentialVolumes, Hysteresis, Simulation
from pendular.errors import ConfigError, DomainError
from pendular.io.trajectory import read_trajectory
from pendular.network import network_from_packing
from pendular.simulation.trajectory import TrajectoryRun, _Bridges

DATA = Path(__file__).resolve().parents[1] / "data"
HYST = Hysteresis.from_degrees(7.0, 32.0)


def _generator():
    spec = importlib.util.spec_from_file_location("make_sheared_trajectory", DATA / "make_sheared_trajectory.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


GEN = _generator()


@pytest.fixture(scope="module")
def table():
    from pendular import load_table

    return load_table(progress=False)


@pytest.fixture(scope="module")
def sheared(tmp_path_factory):
    p = tmp_path_factory.mktemp("traj") / "shear.dump"
    return GEN.write_sheared_trajectory(p, 6, 6, 4, n_frames=21, gamma=2.0)[0]


def _run(path, table, **kw):
    kw.setdefault("dt", 1e-3)
    kw.setdefault("T0", 1.0)
    return TrajectoryRun(read_trajectory(path), HYST, table=table, **kw)


def test_sheared_trajectory_conserves_liquid_through_ruptures_and_formations(sheared, table):
    tr = _run(sheared, table)
    res = tr.run()
    ds = res.dataset
    assert int(ds["n_formed"].sum()) >= 100 and int(ds["n_ruptured"].sum()) >= 100
    assert ds.sizes["frame"] == 21
    tot = ds["liquid_total"].values
    assert np.max(np.abs(tot - tot[0])) / tot[0] <= 1e-12
    np.testing.assert_allclose(ds["volume_drift"].values, (tot - tot[0]) / tot[0], rtol=0, atol=1e-15)
    # the bridges left at the end: sorted pairs at gaps within their rupture gap, volumes > 0
    a, b, st = tr.final_bridges
    keys = a * (tr.trajectory.n_beads + 1) + b
    assert np.all(np.diff(keys) > 0) and np.all(st.V > 0)
    assert np.all((st.theta >= HYST.theta_r - 1e-12) & (st.theta <= HYST.theta_a + 1e-12))
    s = res.summary()
    for k in ("n_formed", "n_ruptured", "n_frames", "time_neighbours_s", "time_events_s", "time_flow_s",
              "volume_drift", "n_bridges", "n_bridges_final", "sigma_v2", "fraction_pinned"):
        assert k in s
    assert s["n_frames"] == 21 and s["n_formed"] == int(ds["n_formed"].sum())


def test_identical_frames_equal_a_static_run(tmp_path, table):
    # gamma = 0: the same positions in every frame (rows shuffled differently each time); with bridges at gaps
    # up to 0.3 R0 some of them drain to their rupture gap during the run, as in the static engine
    p = GEN.write_sheared_trajectory(tmp_path / "still.dump", 5, 5, 3, n_frames=6, gamma=0.0)[0]
    tr = _run(p, table, bridge_gap=0.3, dt=1e-4, T0=1.0, volumes=ExponentialVolumes(mean=0.02, seed=4))
    res = tr.run()
    times = tr.times()
    pk = read_trajectory(p).frame(0).packing
    sim = Simulation(network_from_packing(pk, bridge_gap=0.3), HYST, volumes=ExponentialVolumes(mean=0.02, seed=4),
                     table=table)
    sim.run(times[-1], output=times[1:], pdf_times=(), progress=False)
    a, b, st = tr.final_bridges
    ids = sim.liquid.ids
    ea, eb = sim.liquid.ends()
    np.testing.assert_array_equal(a, ea[ids])
    np.testing.assert_array_equal(b, eb[ids])
    np.testing.assert_array_equal(st.V, sim.state.V)
    np.testing.assert_array_equal(st.theta, sim.state.theta)
    np.testing.assert_array_equal(st.mode, sim.state.mode)
    assert int(res.dataset["n_formed"].sum()) == 0
    assert int(res.dataset["n_ruptured"].sum()) == sim.n_ruptured_run + sim.n_ruptured_beyond


def test_surviving_bridges_keep_their_state_by_pair_key(table):
    from pendular.io.packings import Packing
    from pendular.transport import TransportState, TransportParams

    # beads 0-1-2 in a row touching, bead 3 touching 2 only at this frame; bridges 0-1 and 1-2 exist
    c = np.array([[1.0, 1, 1], [3.0, 1, 1], [5.0, 1, 1], [7.0, 1, 1]])
    pk = Packing(c, np.ones(4), np.array([20.0, 20, 20]), (False, False, False))
    st = TransportState(np.array([0.02, 0.03]), np.array([0.5, 0.6]), np.array([0.3, 0.4]),
                        np.array([0, 0], np.int8), np.array([-1.0, -2.0]), t=1.0)
    br = _Bridges(np.array([0, 1]), np.array([1, 2]), np.zeros(2), np.ones(2), st)
    tr = TrajectoryRun.__new__(TrajectoryRun)
    tr.hysteresis, tr.v_new, tr.table, tr.rupture = HYST, 1e-3, table, "exact"
    params = TransportParams(theta_r=HYST.theta_r, theta_a=HYST.theta_a)
    film = np.zeros(4)
    from pendular.simulation.trajectory import _touching

    ta, tb = _touching(pk)
    out, film2, n_form, n_rupt = tr._frame_events(br, film, pk, ta, tb, params, 4)
    assert n_form == 1 and n_rupt == 0
    np.testing.assert_array_equal(out.a, [0, 1, 2])
    np.testing.assert_array_equal(out.b, [1, 2, 3])
    # 0-1 is no donor (bead 0, 1 are not on the new pair 2-3): its state is carried unchanged
    assert out.state.V[0] == 0.02 and out.state.beta[0] == 0.5 and out.state.theta[0] == 0.3
    assert out.state.mode[0] == 0 and out.state.P[0] == -1.0
    # 1-2 gave the new bridge its 1e-3 (films are empty); the new one advances at theta_a
    assert out.state.V[1] == pytest.approx(0.03 - 1e-3, abs=1e-15)
    assert out.state.V[2] == pytest.approx(1e-3, abs=1e-15)
    assert out.state.mode[2] == 1 and out.state.theta[2] == HYST.theta_a
    assert np.sum(out.state.V) + np.sum(film2) == pytest.approx(0.05, abs=1e-16)


def test_bad_inputs_are_one_line_errors(sheared, table, tmp_path):
    trj = read_trajectory(sheared)
    with pytest.raises(DomainError, match=r"dt = 0.0 s is outside the allowed range"):
        TrajectoryRun(trj, HYST, dt=0.0, table=table)
    with pytest.raises(DomainError, match=r"T0 = -1.0 s is outside"):
        TrajectoryRun(trj, HYST, T0=-1.0, table=table)
    with pytest.raises(ConfigError, match="rupture = 'x'"):
        TrajectoryRun(trj, HYST, rupture="x", table=table)
    one = tmp_path / "one.dump"
    one.write_text(sheared.read_text().split("ITEM: TIMESTEP\n1000")[0])
    with pytest.raises(DomainError, match=r"1 frame\(s\); a run needs at least 2"):
        TrajectoryRun(read_trajectory(one), HYST, table=table)


def _cli(*args, cwd):
    env = dict(__import__("os").environ)
    return subprocess.run([sys.executable, "-m", "pendular.cli", "run", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=900)


def test_cli_trajectory_json_and_exit_2(tmp_path):
    files = GEN.write_sheared_trajectory(tmp_path / "d", 4, 4, 3, n_frames=4, gamma=0.6, per_frame_files=True)
    p = _cli("--trajectory", str(files[0]), *map(str, files[1:]), "--dt", "1e-3", "--T0", "1", "--out",
             "t.nc", "--json", "--no-progress", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    s = json.loads(p.stdout)
    for k in ("n_formed", "n_ruptured", "n_frames", "time_neighbours_s", "time_events_s", "time_flow_s",
              "n_bridges", "n_bridges_final", "t_end", "volume_drift", "sigma_v2", "model", "integrator", "out"):
        assert k in s, k
    assert s["n_frames"] == 4 and s["t_end"] == pytest.approx(3.0)
    from pendular.io.results import open_results

    ds = open_results(tmp_path / "t.nc")
    assert ds.sizes["frame"] == 4 and "n_formed" in ds and ds.attrs["sources"]
    dup = tmp_path / "dup.dump"
    dup.write_text(files[1].read_text() + files[1].read_text())
    for args, msg in ((["--trajectory", str(dup)], "TIMESTEP 1000 repeats"),
                      (["--trajectory", str(files[0]), str(files[1]), "--dt", "-1"],
                       "trajectory.dt_s = -1.0 is outside the allowed range (0, 1e+12]"),
                      (["--trajectory", str(files[0]), "--T0", "1", "--R0-m", "1e-3"],
                       "trajectory.R0_m = 0.001 applies only with trajectory.h0_m > 0"),
                      (["--trajectory", str(files[0]), "--L", "5"], "--L do(es) not apply"),
                      (["--dt", "1"], "--dt apply only with --trajectory"),
                      (["--trajectory", str(tmp_path / "none.dump")], "cannot read dump file")):
        p = _cli(*args, cwd=tmp_path)
        assert p.returncode == 2, (args, p.stderr)
        assert msg in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr


def test_toml_trajectory_section_runs_as_the_cli_options_do(tmp_path):
    files = GEN.write_sheared_trajectory(tmp_path / "d", 4, 4, 3, n_frames=3, gamma=0.4, per_frame_files=True)
    common = ["--out", "t.nc", "--json", "--no-progress", "--theta-r", "10", "--theta-a", "30"]
    p = _cli("--trajectory", *map(str, files), "--dt", "1e-3", "--T0", "2", "--v-new", "2e-3", *common,
             cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    by_cli = json.loads(p.stdout)
    cfg = tmp_path / "traj.toml"
    cfg.write_text("[trajectory]\nfiles = [" + ", ".join(f'"{f}"' for f in files) + "]\n"
                   "dt_s = 1e-3\nT0_s = 2.0\nv_new = 2e-3\n")
    p = _cli(str(cfg), *common, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    by_toml = json.loads(p.stdout)
    for k in ("n_frames", "n_formed", "n_ruptured", "n_bridges", "n_bridges_final", "t_end", "T0_s", "sigma_v2",
              "mean_V", "volume_drift"):
        assert by_toml[k] == by_cli[k], k
    assert by_toml["T0_s"] == 2.0 and by_toml["t_end"] == pytest.approx(2 * 1e-3 * 1000 / 2.0)
    # the command line overrides the file: --T0 replaces T0_s (and would replace an h0_m)
    p = _cli(str(cfg), "--T0", "4", *common, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["T0_s"] == 4.0
    # h0_m gives T0 as `pendular timescales` does
    from pendular import units

    cfg.write_text(cfg.read_text().replace("T0_s = 2.0", "h0_m = 1e-7\nR0_m = 1e-4"))
    p = _cli(str(cfg), *common, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["T0_s"] == pytest.approx(units.timescales(1e-4, h0=1e-7).T0, rel=1e-12)
    # bad keys and values: one line, exit 2
    for text, msg in (("[trajectory]\nfiles = [\"a\"]\ndt = 1.0\n", "unknown key trajectory.dt"),
                      ("[trajectory]\nfiles = [\"a\"]\nv_new = 2.0\n", "trajectory.v_new = 2.0 is outside"),
                      ("[trajectory]\nfiles = [\"a\"]\nT0_s = 1.0\nh0_m = 1e-7\n", "not both"),
                      ("[trajectory]\nfiles = [\"a\"]\n[network]\nsource = \"packing\"\npath = \"p\"\n",
                       "leave network.source at 'lattice'")):
        cfg.write_text(text)
        p = _cli(str(cfg), "--no-progress", cwd=tmp_path)
        assert p.returncode == 2, (text, p.stderr)
        assert msg in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
    cfg.write_text("[trajectory]\n")        # no files: not a trajectory run, the trajectory options refused
    p = _cli(str(cfg), "--dt", "1", "--no-progress", cwd=tmp_path)
    assert p.returncode == 2 and "--dt apply only with --trajectory or [trajectory] files" in p.stderr


@pytest.mark.slow
def test_done_means_thousands_of_events_conserve_to_1e_12(tmp_path, table):
    """Issue 15's acceptance run: a sheared lattice (384 beads, gamma = 8, 81 frames), thousands of
    ruptures and formations, total liquid conserved to 1e-12 relative."""
    p = GEN.write_sheared_trajectory(tmp_path / "long.dump", 8, 8, 6, n_frames=81, gamma=8.0)[0]
    res = _run(p, table).run()
    ds = res.dataset
    drift = np.max(np.abs(ds["volume_drift"].values))
    print(f"done-means run: {int(ds['n_formed'].sum())} formed, {int(ds['n_ruptured'].sum())} ruptured, "
          f"{ds.sizes['frame']} frames, max |drift| {drift:.2e}")
    assert int(ds["n_formed"].sum()) >= 1000 and int(ds["n_ruptured"].sum()) >= 1000
    assert drift <= 1e-12
