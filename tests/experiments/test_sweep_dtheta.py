"""Reduced-size run of experiments/sweep_dtheta: sigma_v^2(late) grows with dtheta, power-law fit."""

import json

import numpy as np

FOLDER = "sweep_dtheta"


def test_sweep_dtheta(script, tmp_path):
    out = tmp_path / "results"
    result = script(FOLDER, "run").main(["--L", "5", "--t-end", "1", "--dtheta", "0,8,25",
                                         "--out-dir", str(out), "--no-progress"])
    late = result["sigma_v2_late"]["network"]
    assert len(late) == 3 and np.all(np.diff(late) > 0), late   # more hysteresis, more spread
    assert result["fit_points"] == 2 and result["exponent"] > 0   # dtheta = 0 is outside log-log
    summary = json.loads((out / "summary.json").read_text())
    assert summary["exponent"] == result["exponent"]
    redrawn = script(FOLDER, "plot").main(["--out-dir", str(out)])
    # the figure script refits from the files alone and gets the same exponent
    assert redrawn["exponent"] == result["exponent"]
    assert (out / "sigma_v2_late_vs_dtheta.png").stat().st_size > 5000
