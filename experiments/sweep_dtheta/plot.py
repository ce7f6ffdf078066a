"""Redraw paper Fig. 7 from run.py's files: sigma_v^2(t) per dtheta, inset sigma_v^2(inf) vs dtheta.

Usage: python plot.py [--out-dir results] [--figure PATH]  -> results/fig7_sigma_v2_vs_dtheta.png
Each curve's plateau is checked (late slope over the last decade, |slope| <= 0.01) before its last
value is called sigma_v^2(inf); the fit uses only those, >= 3 points, error from the covariance.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from pendular.analysis.paper_figures import plot_fig7, sweep_table
from pendular.io.results import open_results

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", default=str(HERE / "results"))
    ap.add_argument("--figure", default=None)
    args = ap.parse_args(argv)
    d = Path(args.out_dir)
    datasets = sorted((open_results(f) for f in d.glob("network_dtheta*.nc")),
                      key=lambda ds: float(ds.attrs["dtheta_deg"]))
    if not datasets:
        raise SystemExit(f"no results in {d}; run run.py first")
    table = sweep_table(datasets)
    plot_fig7(datasets, Path(args.figure) if args.figure else d / "fig7_sigma_v2_vs_dtheta.png", table)
    for r in table["runs"]:
        print(f"dtheta = {r['dtheta_deg']:g} deg: sigma_v2(t_end) = {r['sigma_v2_end']:.4g}, late slope "
              f"{r['late_slope']:.2g}, plateau {'yes' if r['plateau'] else 'NO'}")
    f = table["fit"]
    if f:
        print(f"sigma_v2(inf) ~ dtheta^({f['exponent']:.3f} +- {f['exponent_se']:.3f}) ({f['n_points']} points)")
    else:
        print(f"no fit: {table['fit_error']}")
    return table


if __name__ == "__main__":
    main()
