"""experiments/shaking_period at reduced size (100 beads, 2 wall periods): the trend in its two limits.

period / T0 -> 0 gives the paper's volumes (flow = none); a long flow per period (no hysteresis)
narrows the volume PDF far below the paper's. Uses the experiment's own run.py (config, run_one).
"""

import json

import numpy as np
import pytest

SMALL = dict(n_beads=100, cycles=2)


@pytest.mark.slow
def test_shaking_period_limits(tmp_path, script):
    run = script("shaking_period", "run")
    paper = run.run_one(run.config(None, 0.0, **SMALL), "none", tmp_path)
    fast = run.run_one(run.config(1e-10, 0.0, **SMALL), run.label(1e-10, 0.0), tmp_path)
    slow = run.run_one(run.config(1e-3, 0.0, **SMALL), run.label(1e-3, 0.0), tmp_path)
    # the files the figure reads
    for name in ("none", run.label(1e-3, 0.0)):
        assert json.loads((tmp_path / f"{name}.json").read_text())["n_bridges"] > 0
        with np.load(tmp_path / f"{name}.npz") as z:
            assert z["V"].size == json.loads((tmp_path / f"{name}.json").read_text())["n_bridges"]
    # the paper's limit: the same bridges, volumes within 1e-6 (the flow of ~1e-9 T0 into new bridges)
    Vp, Vf = np.load(tmp_path / "none.npz")["V"], np.load(tmp_path / f"{run.label(1e-10, 0.0)}.npz")["V"]
    assert Vp.size == Vf.size and np.abs(Vf - Vp).max() <= 1e-6
    assert fast["sigma_v2_rel"] == pytest.approx(paper["sigma_v2_rel"], rel=1e-3)
    # the slow limit: far narrower, and nothing left at the formation volume
    assert slow["sigma_v2_rel"] < 0.5 * paper["sigma_v2_rel"]
    assert slow["fraction_at_formation_volume"] == 0.0
    for row in (paper, fast, slow):
        assert abs(row["stats"]["liquid_drift"]) <= 1e-12
