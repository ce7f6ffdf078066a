"""Redraw gaps_vs_zero_gaps.png from the result files of run.py alone.

Left: final volume PDFs (V / <V>, from the saved final state) of every case; middle: the
histogram of the real gaps S of the bed (bridges at S = 0 counted in the first bin) and of S/S*
(Willett); right: sigma_v^2(t) of every case.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from pendular.analysis.setup_a import _pyplot
from pendular.analysis.plots import save_figure
from pendular.io.results import open_results

HERE = Path(__file__).resolve().parent
LABELS = {"real_exact": "real gaps, rupture at exact S*", "real_willett": "real gaps, rupture at Willett S*",
          "zero_gaps": "all gaps S = 0 (xi kept)"}


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", default=str(HERE / "results"))
    args = ap.parse_args(argv)
    out = Path(args.out_dir)
    summary = json.loads((out / "summary.json").read_text())
    plt = _pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(14, 4.2))
    theta_a = None
    for name, run in summary["runs"].items():
        ds = open_results(run["file"])
        label = LABELS.get(name, name)
        V = ds["V"].values[ds["alive"].values == 1]
        x = V / V.mean()
        cnt, e = np.histogram(x, bins=30, range=(0.0, max(4.0, float(x.max()))))
        ax[0].semilogy(0.5 * (e[1:] + e[:-1]), np.where(cnt > 0, cnt / (x.size * np.diff(e)), np.nan), "-o",
                       ms=3, label=f"{label}: $\\sigma_v^2$ = {run['sigma_v2_end']:.3g}, "
                             f"$\\sigma_v^2/\\langle V\\rangle^2$ = {run['sigma_v2_over_meanV2_end']:.3f}")
        ax[2].loglog(ds["time"].values[1:], ds["sigma_v2"].values[1:], label=label)
        if name == "real_exact":
            S = ds["S"].values
            V0 = ds["V0"].values
            theta_a = float(np.degrees(ds.attrs["theta_a"]))
    V0s = None
    if theta_a is not None:
        Sstar = (1 + np.radians(theta_a) / 2) * np.cbrt(V0)
        bins = np.concatenate([[0.0, 1e-3], np.linspace(0.01, max(0.05, float(S.max())), 20)])
        ax[1].hist(S, bins=bins, histtype="step", label=f"S [R0] ({np.mean(S > 0.01):.0%} with S > 0.01)")
        ax[1].hist(S / Sstar, bins=20, histtype="step", label="S / S*(V0) Willett at theta_a")
        ax[1].set_yscale("log")
        ax[1].set_xlabel("gap S [R0] and S / S*")
        ax[1].set_ylabel("bridges")
        ax[1].legend(fontsize=8)
        V0s = ds["V0"].values
    ax[0].set_xlabel(r"$V(t_{end}) / \langle V\rangle$")
    ax[0].set_ylabel("pdf")
    if V0s is not None:
        x0 = V0s / V0s.mean()
        cnt, e = np.histogram(x0, bins=30, range=(0.0, max(4.0, float(x0.max()))))
        ax[0].semilogy(0.5 * (e[1:] + e[:-1]), np.where(cnt > 0, cnt / (x0.size * np.diff(e)), np.nan), ":",
                       color="gray", label="initial volumes (after preparation)")
    ax[0].legend(fontsize=7)
    ax[2].set_xlabel("t [T0]")
    ax[2].set_ylabel(r"$\sigma_v^2$ [$R_0^6$]")
    ax[2].legend(fontsize=8)
    b = summary["bed"]
    fig.suptitle(f"set-up A, {b['n_beads']} beads, {b['n_bridges']} bridges, network model, "
                 f"theta_r = {summary['theta_r_deg']:g} deg, dtheta = {summary['dtheta_deg']:g} deg: "
                 f"real gaps vs zero gaps")
    fig.tight_layout()
    try:
        return save_figure(fig, out / "gaps_vs_zero_gaps.png", dpi=120)
    finally:
        plt.close(fig)


if __name__ == "__main__":
    print(main())
