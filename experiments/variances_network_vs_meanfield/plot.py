"""Redraw the sigma_p^2 / sigma_v^2 NW-vs-MF figure from the results files of run.py.

Usage: python plot.py [--out-dir results]   -> results/variances_nw_vs_mf.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pendular.analysis.plots import plot_binned_relaxation, plot_variances
from pendular.io.results import open_results

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> list[Path]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out-dir", default=str(HERE / "results"))
    args = ap.parse_args(argv)
    d = Path(args.out_dir)
    files = sorted(d.glob("network_dtheta*.nc")) + sorted(d.glob("meanfield_dtheta*.nc"))
    if not files:
        raise SystemExit(f"no results in {d}; run run.py first")
    datasets = [open_results(f) for f in files]
    out = [d / "variances_nw_vs_mf.png", d / "binned_relaxation_nw_vs_mf.png"]
    plot_variances(datasets, out[0])
    plot_binned_relaxation([ds for ds in datasets if ds.attrs["dtheta_deg"] == max(
        x.attrs["dtheta_deg"] for x in datasets)], out[1])
    for p in out:
        print(p)
    return out


if __name__ == "__main__":
    main()
