"""``pendular prepare --flow coupled --T0 --theta-r --flow-every``: JSON keys, bed theta, one-line errors."""

import json

import numpy as np
from click.testing import CliRunner

from pendular.cli import main
from pendular.io.packings import read_prepared

SMALL = ["--n-beads", "60", "--cycles", "1", "--steps-per-cycle", "100", "--seed", "5"]


def test_prepare_cli_coupled(tmp_path):
    out = tmp_path / "bed.nc"
    res = CliRunner().invoke(main, ["prepare", *SMALL, "--flow", "coupled", "--T0", "0.2", "--theta-r", "20",
                                    "--flow-every", "20", "--out", str(out), "--json", "--no-progress"])
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout)
    assert s["flow"] == "coupled" and s["T0_s"] == 0.2
    assert abs(s["period_over_T0"] - 0.02 / 0.2) < 1e-15
    assert s["flow_segments"] >= 5 and s["flow_time_T0"] > s["flow_time_shaking_T0"] > 0
    assert abs(s["flow_time_shaking_T0"] - 0.1) < 1e-12
    assert abs(s["liquid_drift"]) <= 1e-12
    bed = read_prepared(out)
    th = np.degrees(bed.theta)
    assert th.min() >= 20.0 - 1e-9 and th.max() <= 32.0 + 1e-9
    assert bed.config["flow"] == "coupled" and bed.config["flow_every"] == 20


def test_prepare_cli_progress_says_shaking_with_flow(tmp_path):
    res = CliRunner().invoke(main, ["prepare", *SMALL, "--cycles", "0", "--flow", "coupled", "--T0", "1",
                                    "--out", str(tmp_path / "b.nc"), "--progress"])
    assert res.exit_code == 0, res.output
    assert "shaking with flow" in res.output


def test_prepare_cli_bad_flow_options_are_one_line(tmp_path):
    for args, text in ((["--flow", "both"], "flow = 'both'"), (["--T0", "0"], "T0_s = 0.0"),
                       (["--T0", "-3"], "T0_s = -3.0"), (["--theta-r", "40"], "theta_r_deg = 40.0"),
                       (["--flow-every", "0"], "flow_every = 0")):
        res = CliRunner().invoke(main, ["prepare", *args, "--out", str(tmp_path / "x.nc")])
        assert res.exit_code == 2, (args, res.output)
        assert text in res.output and len(res.output.strip().splitlines()) == 1, res.output
    assert not (tmp_path / "x.nc").exists()
