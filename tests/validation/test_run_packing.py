"""`pendular run --packing` on a LIGGGHTS pour (2200 polydisperse beads, SI metres, soft overlaps):
volume conservation, the R0 it reports, and restarts that extend t_end (CLI and Python)."""

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from pendular.cli import main

DUMP = Path(__file__).resolve().parents[1] / "data" / "liggghts_pour.dump"
ARGS = ["--theta-r", "7", "--theta-a", "32", "--mean-volume", "0.02", "--no-progress", "--n-times", "12"]


def _run(*args):
    r = CliRunner().invoke(main, ["run", "--packing", str(DUMP), *ARGS, *args, "--json"])
    assert r.exit_code == 0, r.output
    return json.loads(r.stdout)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("packing")
    ck = d / "ck.npz"
    short = _run("--t-end", "0.01", "--out", str(d / "short.nc"), "--checkpoint", str(ck))
    r = CliRunner().invoke(main, ["run", "--restart", str(ck), "--t-end", "0.03", "--out", str(d / "long.nc"),
                                  "--json"])
    assert r.exit_code == 0, r.output
    extended = json.loads(r.stdout)
    straight = _run("--t-end", "0.03", "--out", str(d / "straight.nc"))
    return short, extended, straight, d


def test_packing_run_conserves_volume_and_reports_R0(runs):
    short, extended, straight, _ = runs
    for s in (short, extended, straight):
        assert abs(s["volume_drift"]) <= 1e-12
        assert s["n_bridges"] == 6335 and s["R0"] == pytest.approx(1e-3)   # the largest radius, in metres
    assert extended["t_end"] == 0.03 and extended["series"]["t"][: len(short["series"]["t"])] == short["series"]["t"]


def test_restart_with_a_later_t_end_agrees_with_the_straight_run(runs):
    _, extended, straight, _ = runs
    # different output grids, so different step sequences: agreement within the integrator's tolerance
    assert extended["sigma_v2"] == pytest.approx(straight["sigma_v2"], rel=2e-3)
    assert extended["sigma_p2"] == pytest.approx(straight["sigma_p2"], rel=5e-2)


def test_restart_on_the_same_step_sequence_is_bit_for_bit(runs):
    """The straight run on the extended run's output times takes the same steps."""
    import pendular as pdl

    _, _, _, d = runs
    long = pdl.open_results(d / "long.nc")
    pk = pdl.read_packing(DUMP)
    sim = pdl.Simulation(pdl.network_from_packing(pk), pdl.Hysteresis.from_degrees(7, 32),
                         volumes=pdl.ExponentialVolumes(0.02, seed=1))
    res = sim.run(0.03, output=long["time"].values[1:], progress=False)
    for k in ("sigma_v2", "sigma_p2", "mean_P", "V_max", "fraction_pinned"):
        assert np.array_equal(res.dataset[k].values, long[k].values), k
