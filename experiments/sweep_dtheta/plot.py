"""Redraw the late-time sigma_v^2 vs dtheta figure (log-log, power-law fit) from run.py's files.

Usage: python plot.py [--out-dir results]   -> results/sigma_v2_late_vs_dtheta.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pendular.analysis.plots import fit_power_law, plot_sweep, plot_variances
from pendular.io.results import open_results
from pendular.runs import late_sigma_v2

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", default=str(HERE / "results"))
    args = ap.parse_args(argv)
    d = Path(args.out_dir)
    datasets = sorted((open_results(f) for f in d.glob("network_dtheta*.nc")),
                      key=lambda ds: float(ds.attrs["dtheta_deg"]))
    if not datasets:
        raise SystemExit(f"no results in {d}; run run.py first")
    dth = [float(ds.attrs["dtheta_deg"]) for ds in datasets]
    late = [late_sigma_v2(ds) for ds in datasets]
    fit = fit_power_law(dth, late)
    plot_sweep(dth, late, fit, d / "sigma_v2_late_vs_dtheta.png")
    plot_variances(datasets, d / "variances.png")
    print(f"sigma_v2(late) ~ dtheta^{fit.exponent:.3f} +- {fit.exponent_stderr:.3f} (dtheta in deg)")
    return {"dtheta_deg": dth, "sigma_v2_late": late, "exponent": fit.exponent,
            "exponent_stderr": fit.exponent_stderr}


if __name__ == "__main__":
    main()
