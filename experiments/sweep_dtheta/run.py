"""Run the dtheta sweep: network model at theta_r = 7 deg for dtheta = 0, 4, 8, 15, 25 deg.

Usage: python run.py [--L 40] [--t-end 1] [--dtheta 0,4,8,15,25] [--out-dir results]
Writes one results file per dtheta, summary.json with the late-time sigma_v^2 and
the fitted power law sigma_v^2(late) ~ dtheta^a, and the two sweep figures.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pendular.config import load_config
from pendular.runs import integrator_names, run_sweep

HERE = Path(__file__).resolve().parent
DTHETA_DEG = "0,4,8,15,25"


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--L", type=int, default=None, help="beads per side (override config)")
    ap.add_argument("--t-end", type=float, default=None, help="end time [T0] (override config)")
    ap.add_argument("--dtheta", default=DTHETA_DEG, help="comma-separated dtheta [deg]")
    ap.add_argument("--out-dir", default=str(HERE / "results"))
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    cfg = load_config(HERE / "config.toml", integrators=integrator_names())
    dtheta = [float(x) for x in args.dtheta.split(",")]
    result = run_sweep(cfg, dtheta, ["network"], args.out_dir,
                       log=lambda m: print(m, file=sys.stderr), L=args.L, t_end=args.t_end,
                       progress=False if args.no_progress else None)
    from pendular.analysis.paper_figures import plot_fig7, sweep_table
    from pendular.io.results import open_results

    datasets = [open_results(f) for f in result["files"]]
    table = sweep_table(datasets)
    result["plateau_check"] = table
    fig7 = Path(args.out_dir) / "fig7_sigma_v2_vs_dtheta.png"
    plot_fig7(datasets, fig7, table)
    result["fig7"] = str(fig7)
    (Path(args.out_dir) / "summary.json").write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
