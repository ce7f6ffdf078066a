"""Reduced-size runs of the experiments/setup_a_* scripts: files, figures, and the physics they show."""

import json

import numpy as np
import pytest

from pendular.io.results import open_results

SMALL = ["--n-beads", "120", "--cycles", "2", "--no-progress"]


def test_setup_a_relaxation(script, tmp_path):
    out = tmp_path / "relax"
    res = script("setup_a_relaxation", "run").main(SMALL + ["--t-end", "0.2", "--out-dir", str(out)])
    assert len(res["runs"]) == 4
    for r in res["runs"]:
        assert abs(r["liquid_drift"]) < 1e-9
        assert r["bin_spread_end"] < 0.5 * r["bin_spread_0"]        # bins converge toward each other
    for d in res["mf_deviation_early"].values():
        assert d["max_dev_over_meanV"] < 0.05                      # MF tracks NW early
    ds = open_results(out / "network_dtheta25.nc")
    assert ds["time_s"].attrs["units"] == "s"
    # the figure script redraws from the files alone
    fig = script("setup_a_relaxation", "plot").main(["--out-dir", str(out)])
    assert fig.stat().st_size > 20000
    assert json.loads((out / "summary.json").read_text())["runs"][0]["file"].endswith(".nc")


def test_setup_a_pdfs(script, tmp_path):
    out = tmp_path / "pdfs"
    res = script("setup_a_pdfs", "run").main(SMALL + ["--t-end", "0.2", "--out-dir", str(out)])
    r = res["runs"][0]
    assert r["max_fraction_sum_error"] < 1e-12
    assert r["fractions_end"][1] > 0.5                             # dtheta = 25 deg: mostly pinned at the end
    assert len(r["pdf_times_s"]) >= 4 and r["pdf_times_s"][0] == 0.0
    figs = script("setup_a_pdfs", "plot").main(["--out-dir", str(out)])
    assert figs and all(f.stat().st_size > 20000 for f in figs)


def test_setup_a_rpol(script, tmp_path):
    out = tmp_path / "rpol"
    res = script("setup_a_rpol", "run").main(SMALL + ["--t-end", "0.2", "--r-pol", "0.5,1.0",
                                                       "--out-dir", str(out)])
    v = {r["r_pol"]: r["sigma_v2_end"] for r in res["runs"]}
    for r in res["runs"]:
        assert r["sigma_p2_end"] < 1e-8 * r["sigma_p2_0"]
    # equal pressures leave volumes spread by the bead sizes (Derjaguin xi^3): wider beds, wider spread
    assert v[0.5] > v[1.0]
    assert script("setup_a_rpol", "plot").main(["--out-dir", str(out)]).stat().st_size > 20000


def test_setup_a_initial(script, tmp_path):
    out = tmp_path / "initial"
    res = script("setup_a_initial", "run").main(["--n-beads", "120", "--cycles", "3", "--only", "0,1",
                                                  "--no-progress", "--out-dir", str(out)])
    weak, strong = res["runs"]
    assert weak["gamma"] == pytest.approx(1.5) and strong["gamma"] == pytest.approx(3.0)
    # Gamma = 3 renews the bridges many times more than Gamma = 1.5 (which barely lifts the bed)
    assert strong["ruptures_per_bridge"] > 3 * weak["ruptures_per_bridge"]
    for r in res["runs"]:
        f = r["fit"]
        assert f["mean"] == pytest.approx(f["mean"]) and np.isfinite(f["ks_D"])
        assert (out / f"initial_distribution_{r['index']}.png").stat().st_size > 10000
