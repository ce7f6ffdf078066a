"""Redraw the sigma_p^2 / sigma_v^2 NW-vs-MF figure from the results files of run.py.

Usage: python plot.py [--out-dir results] [--figure PATH]
-> results/fig6_variances_nw_vs_mf.png (paper Fig. 6: sigma_p^2 and sigma_v^2, linear early-time insets)
   and results/binned_relaxation_nw_vs_mf.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pendular.analysis.paper_figures import plot_fig6
from pendular.analysis.plots import plot_binned_relaxation
from pendular.io.results import open_results

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> list[Path]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", default=str(HERE / "results"))
    ap.add_argument("--figure", default=None, help="path of the Fig. 6 PNG (default in OUT_DIR)")
    args = ap.parse_args(argv)
    d = Path(args.out_dir)
    files = sorted(d.glob("network_dtheta*.nc")) + sorted(d.glob("meanfield_dtheta*.nc"))
    if not files:
        raise SystemExit(f"no results in {d}; run run.py first")
    datasets = [open_results(f) for f in files]
    out = [Path(args.figure) if args.figure else d / "fig6_variances_nw_vs_mf.png",
           d / "binned_relaxation_nw_vs_mf.png"]
    plot_fig6(datasets, out[0])
    plot_binned_relaxation([ds for ds in datasets if ds.attrs["dtheta_deg"] == max(
        x.attrs["dtheta_deg"] for x in datasets)], out[1])
    for p in out:
        print(p)
    return out


if __name__ == "__main__":
    main()
