"""Reduced-size run of experiments/sweep_dtheta (paper Fig. 7): plateaus checked, then fitted."""

import json

import numpy as np

FOLDER = "sweep_dtheta"


def test_sweep_dtheta(script, tmp_path):
    out = tmp_path / "results"
    result = script(FOLDER, "run").main(["--L", "5", "--t-end", "2", "--dtheta", "0,4,8,25",
                                         "--out-dir", str(out), "--no-progress"])
    late = result["sigma_v2_late"]["network"]
    assert len(late) == 4 and np.all(np.diff(late) > 0), late   # more hysteresis, more spread
    table = result["plateau_check"]
    runs = {r["dtheta_deg"]: r for r in table["runs"]}
    assert runs[0.0]["below_floor"]                               # no hysteresis: no plateau to fit
    assert all(runs[d]["plateau"] for d in (4.0, 8.0, 25.0)), runs
    fit = table["fit"]
    assert fit["n_points"] == 3 and fit["exponent_se"] > 0 and 1.5 < fit["exponent"] < 4.5, fit
    summary = json.loads((out / "summary.json").read_text())
    assert summary["plateau_check"]["fit"]["exponent"] == fit["exponent"]
    redrawn = script(FOLDER, "plot").main(["--out-dir", str(out)])
    # the figure script refits from the files alone and gets the same exponent
    assert redrawn["fit"]["exponent"] == fit["exponent"]
    assert (out / "fig7_sigma_v2_vs_dtheta.png").stat().st_size > 20000
