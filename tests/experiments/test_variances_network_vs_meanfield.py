"""Reduced-size run of experiments/variances_network_vs_meanfield: the physics the figure shows."""

import json

import numpy as np

from pendular.io.results import open_results

FOLDER = "variances_network_vs_meanfield"


def test_network_vs_meanfield_variances(script, tmp_path):
    out = tmp_path / "results"
    script(FOLDER, "run").main(["--L", "6", "--t-end", "1", "--dtheta", "0,25",
                                "--out-dir", str(out), "--no-progress"])
    assert json.loads((out / "summary.json").read_text())["dtheta_deg"] == [0.0, 25.0]
    runs = {(m, d): open_results(out / f"{m}_dtheta{d}.nc")
            for m in ("network", "meanfield") for d in (0, 25)}
    for (model, dth), ds in runs.items():
        sp = ds["sigma_p2"].values
        drift = np.abs(ds["volume_drift"].values).max()
        # conserved to round-off: the fluxes cancel pressures up to |P| ~ 1e4 gamma/R0 (the tiniest
        # exponential draws), so round-off reaches ~1e-12 of the total; a real leak (one lost
        # bridge update) would be >= 1e-6
        assert drift < 1e-10, (model, dth, drift)
        assert sp[-1] < 1e-2 * sp[0], (model, dth, sp[0], sp[-1])  # pressures equilibrate
    # pinning freezes a finite spread of volumes: larger with hysteresis than without
    late = {k: ds["sigma_v2"].values[-1] for k, ds in runs.items()}
    for model in ("network", "meanfield"):
        assert late[(model, 25)] > 2 * late[(model, 0)], late
        sv = runs[(model, 25)]["sigma_v2"].values
        t = runs[(model, 25)]["time"].values
        # saturation: over the last decade of time sigma_v^2 changes by < 5 %
        last = t >= t[-1] / 10
        assert np.ptp(sv[last]) < 0.05 * sv[-1], (model, sv[last])
    # early times (t < tau_e / 10, well before the diffusive cross-over) the mean field tracks
    # the network: each bridge relaxes against the mean pressure of its neighbourhood
    nw, mf = runs[("network", 25)], runs[("meanfield", 25)]
    t = nw["time"].values
    early = (t > 0) & (t <= 0.1 * nw.attrs["tau_e"])
    assert early.sum() >= 3, t[:10]
    rel = np.abs(mf["sigma_v2"].values[early] / nw["sigma_v2"].values[early] - 1)
    assert rel.max() < 0.05, rel
    figs = script(FOLDER, "plot").main(["--out-dir", str(out)])
    assert all(p.stat().st_size > 5000 for p in figs)
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["noise_floor"]) == {f"{m}_dtheta{d:g}" for m in ("network", "meanfield") for d in (0, 25)}
    assert (out / "fig6_variances_nw_vs_mf.png").stat().st_size > 20000
