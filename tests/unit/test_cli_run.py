"""CLI ``run``/``sweep``/``plot``/``bench`` through click's CliRunner and the real engine (tiny lattices)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from pendular.analysis.plots import fit_power_law
from pendular.cli import main
from pendular.config import config_from_toml
from pendular.io.results import open_results

TINY = ["--L", "4", "--t-end", "0.02", "--n-times", "9", "--no-progress"]
SUMMARY_KEYS = {"n_bridges", "t_end", "sigma_v2", "sigma_p2", "volume_drift", "fraction_advancing",
                "fraction_pinned", "fraction_receding", "rhs_evaluations", "wall_s", "bridge_steps_per_s",
                "D_e", "tau_e", "series"}


def _runner():
    return CliRunner()  # click >= 8.2 keeps stdout and stderr apart


def _run(args):
    res = _runner().invoke(main, args, catch_exceptions=False)
    return res


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    out = d / "r.nc"
    res = _run(["run", "setup-b", *TINY, "--theta-r", "7", "--theta-a", "32", "--mean-volume", "0.02",
                "--out", str(out), "--json", "--seed", "3"])
    return res, out


def test_run_json_is_one_object_with_the_schema(tiny_run):
    res, out = tiny_run
    assert res.exit_code == 0, res.stderr
    obj = json.loads(res.stdout)  # exactly one JSON document on stdout, nothing else
    assert SUMMARY_KEYS <= set(obj)
    assert obj["n_bridges"] == 3 * 4 ** 3
    assert obj["t_end"] == pytest.approx(0.02, rel=1e-12)
    s = obj["series"]
    assert len(s["t"]) == len(s["sigma_v2"]) == len(s["sigma_p2"]) == 9
    assert s["t"][0] == 0.0 and np.all(np.diff(s["t"]) > 0)
    assert s["sigma_v2"][-1] == obj["sigma_v2"] and s["sigma_p2"][-1] == obj["sigma_p2"]
    fr = obj["fraction_advancing"] + obj["fraction_pinned"] + obj["fraction_receding"]
    assert fr == pytest.approx(1.0, abs=1e-12)
    assert abs(obj["volume_drift"]) < 1e-12  # conservation to round-off
    assert obj["rhs_evaluations"] > 0 and obj["wall_s"] > 0 and obj["bridge_steps_per_s"] > 0
    assert 0.0 <= obj["compile_s"] < obj["wall_s"]   # the first step, less its share at the later rate
    assert obj["D_e"] > 0 and obj["tau_e"] > 0
    # liquid flows from high to low pressure: the pressure spread must shrink
    assert s["sigma_p2"][-1] < s["sigma_p2"][0]
    assert "D_e" in res.stderr and "tau_e" in res.stderr


def test_results_file_has_units_and_config(tiny_run):
    res, out = tiny_run
    ds = open_results(out)
    cfg = config_from_toml(ds.attrs["config_toml"])
    assert cfg.network.L == 4 and cfg.runtime.seed == 3 and cfg.hysteresis.theta_a_deg == 32.0
    assert ds.attrs["seed"] == 3 and ds.attrs["pendular_version"]
    assert ds["sigma_v2"].attrs["units"] == "R0^6" and ds["time"].attrs["units"] == "T0"
    assert ds.attrs["theta_r"] == pytest.approx(math.radians(7))
    obj = json.loads(res.stdout)
    np.testing.assert_array_equal(ds["sigma_p2"].values, obj["series"]["sigma_p2"])
    # every bridge is in exactly one mode, and the PDFs are normalised densities
    widths = np.diff(ds["volume_edge"].values)
    for k in range(ds.sizes["pdf_time"]):
        assert float((ds["volume_pdf"].values[k] * widths).sum()) == pytest.approx(1.0, abs=1e-9)


def test_run_from_config_file_with_figures_and_plot(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(f"""
[network]
L = 4
[hysteresis]
theta_r_deg = 7
theta_a_deg = 15
[transport]
model = "meanfield"
[integrator]
t_end = 0.02
[output]
path = "{tmp_path / 'mf.nc'}"
n_times = 6
[runtime]
progress = false
""")
    res = _run(["run", str(cfg), "--figures", str(tmp_path / "fig")])
    assert res.exit_code == 0, res.stderr
    assert "sigma_v2" in res.stdout
    pngs = sorted(p.name for p in (tmp_path / "fig").glob("*.png"))
    assert pngs == ["binned_relaxation.png", "fractions.png", "theta_vs_volume.png", "variances.png",
                    "volume_pdfs.png"]
    assert all((tmp_path / "fig" / p).stat().st_size > 5000 for p in pngs)
    ds = open_results(tmp_path / "mf.nc")
    assert ds.attrs["model"] == "meanfield"
    res = _run(["plot", str(tmp_path / "mf.nc"), "--out", str(tmp_path / "pl")])
    assert res.exit_code == 0 and len(res.stdout.split()) == 5


@pytest.mark.parametrize("args, words", [
    (["--L", "0"], ["network.L", "0", "[3, 894]"]),
    (["--mean-volume", "-1"], ["liquid.mean_volume", "-1"]),
    (["--theta-r", "30", "--theta-a", "10"], ["theta_a_deg", "theta_r_deg"]),
    (["--integrator", "nope"], ["integrator.name", "'nope'", "registered"]),
    (["--out", "/nonexistent-dir/x.nc"], ["output.path", "does not exist"]),
])
def test_bad_input_is_one_line_error_before_work(args, words, tmp_path):
    argv = ["run", "setup-b", *TINY, "--out", str(tmp_path / "x.nc"), *args]
    res = _runner().invoke(main, argv)
    assert res.exit_code == 2
    assert "Traceback" not in res.stderr and res.stdout == ""
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error:"), res.stderr
    for w in words:
        assert w in lines[0]
    assert not (tmp_path / "x.nc").exists()


def test_unknown_config_key_is_named(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[network]\nL = 4\nspacing = 2.0\n")
    res = _runner().invoke(main, ["run", str(cfg)])
    assert res.exit_code == 2 and "network.spacing" in res.stderr and "Traceback" not in res.stderr


@pytest.mark.parametrize("cmd", ["run", "sweep", "plot", "bench"])
def test_help(cmd):
    res = _runner().invoke(main, [cmd, "--help"])
    assert res.exit_code == 0 and "Usage:" in res.stdout


def test_power_law_fit_recovers_exponent():
    x = np.array([4.0, 8.0, 15.0, 25.0])
    fit = fit_power_law(x, 3e-5 * x ** 1.7)
    assert fit.exponent == pytest.approx(1.7, rel=1e-12) and fit.prefactor == pytest.approx(3e-5, rel=1e-10)
    assert fit.exponent_stderr < 1e-10
    # the dtheta = 0 point (sigma_v2 -> 0) is excluded from the log-log fit, not an error
    fit0 = fit_power_law(np.r_[0.0, x], np.r_[0.0, 2 * x ** -0.5])
    assert fit0.n_points == 4 and fit0.exponent == pytest.approx(-0.5, rel=1e-12)
    rng = np.random.default_rng(0)
    noisy = fit_power_law(x, x ** 2 * np.exp(0.05 * rng.standard_normal(4)))
    assert abs(noisy.exponent - 2) < 4 * noisy.exponent_stderr + 1e-12 and noisy.exponent_stderr > 0


def test_restart_continues_an_interrupted_run_bit_for_bit(tmp_path, monkeypatch):
    import pendular.io.checkpoint as ckmod

    base = ["run", "setup-b", *TINY, "--theta-a", "20", "--seed", "5"]
    full = _run([*base, "--out", str(tmp_path / "full.nc")])
    assert full.exit_code == 0, full.stderr
    ck = tmp_path / "ck.npz"
    calls = {"n": 0}
    real_save = ckmod.save_checkpoint

    def save_then_die(*args, **kwargs):  # a crash right after the 3rd checkpoint
        real_save(*args, **kwargs)
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(ckmod, "save_checkpoint", save_then_die)
    cut = _runner().invoke(main, [*base, "--out", str(tmp_path / "cut.nc"), "--checkpoint", str(ck),
                                  "--checkpoint-every", "1e-9"])
    assert cut.exit_code != 0 and calls["n"] == 3  # click turns the interrupt into "Aborted!"
    monkeypatch.setattr(ckmod, "save_checkpoint", real_save)
    assert ck.exists() and not (tmp_path / "cut.nc").exists()
    t_ck = ckmod.load_checkpoint(ck).data["state"]["t"]
    assert 0 < t_ck < 0.02
    res = _run(["run", "--restart", str(ck), "--out", str(tmp_path / "restarted.nc")])
    assert res.exit_code == 0, res.stderr
    a, b = open_results(tmp_path / "full.nc"), open_results(tmp_path / "restarted.nc")
    for name in ("time", "sigma_v2", "sigma_p2", "mean_P", "fraction_pinned", "binned_mean_V"):
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    # physics may not change on restart
    bad = _runner().invoke(main, ["run", "--restart", str(ck), "--theta-a", "25", "--out", str(tmp_path / "x.nc")])
    assert bad.exit_code == 2 and "hysteresis.theta_a_deg" in bad.stderr


def test_bench_json():
    res = _run(["bench", "--L", "4", "--repeats", "1", "--json"])
    assert res.exit_code == 0, res.stderr
    obj = json.loads(res.stdout)
    assert obj["n_bridges"] == 192 and obj["bridge_steps_per_s"] > 0
    # V, beta, theta, P (float64) + mode (int8) at least; the target is <= 64
    assert 33 <= obj["state_bytes_per_bridge"] <= obj["bytes_per_bridge"]


def test_sweep_json_and_files(tmp_path):
    res = _run(["sweep", "--L", "3", "--t-end", "0.01", "--n-times", "6", "--no-progress",
                "--dtheta", "0,10,20", "--out-dir", str(tmp_path), "--json"])
    assert res.exit_code == 0, res.stderr
    obj = json.loads(res.stdout)
    assert obj["dtheta_deg"] == [0.0, 10.0, 20.0] and obj["theta_r_deg"] == 7.0
    assert len(obj["sigma_v2_late"]["network"]) == 3 and obj["fit_points"] == 2
    assert math.isfinite(obj["exponent"])
    for f in obj["files"] + obj["figures"]:
        assert Path(f).is_file() and Path(f).parent == tmp_path
    ds = open_results(obj["files"][2])
    assert ds.attrs["theta_a"] == pytest.approx(math.radians(27.0))
    bad = _runner().invoke(main, ["sweep", "--dtheta", "0,x", "--out-dir", str(tmp_path)])
    assert bad.exit_code == 2 and "--dtheta" in bad.stderr
    bad = _runner().invoke(main, ["sweep", "--dtheta", "0,90", "--out-dir", str(tmp_path)])
    assert bad.exit_code == 2 and "hysteresis.theta_a_deg = 97.0" in bad.stderr


def test_run_that_meets_nan_stops_with_where_and_when_and_keeps_checkpoint(tmp_path, monkeypatch):
    import pendular.transport as tr
    from pendular.io.checkpoint import load_checkpoint

    from pendular.simulation import Simulation

    real = Simulation.run
    seen = {"n": 0}

    def poisoned(self, *args, **kwargs):
        # an observer that "finds" a NaN at the 4th output time, raised inside the engine's loop
        def observer(t, st):
            seen["n"] += 1
            if seen["n"] == 4:
                raise tr.IntegrationError("NaN volume", t=t, index=17, reason="V is NaN")
        return real(self, *args, observers=(observer,), **kwargs)

    monkeypatch.setattr(Simulation, "run", poisoned)
    ck = tmp_path / "ck.npz"
    res = _runner().invoke(main, ["run", "setup-b", *TINY, "--out", str(tmp_path / "r.nc"),
                                  "--checkpoint", str(ck)])
    assert res.exit_code != 0 and "Traceback" not in res.stderr
    msg = res.stderr.strip().splitlines()[-1]
    assert "bridge 17" in msg and "V is NaN" in msg and "t = " in msg and str(ck) in msg
    assert not (tmp_path / "r.nc").exists()
    state = load_checkpoint(ck).data["state"]
    assert 0 < state["t"] < 0.02 and np.all(np.isfinite(state["V"]))
