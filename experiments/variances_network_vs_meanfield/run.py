"""Run the sigma_p^2 / sigma_v^2 network-vs-mean-field figure: NW and MF for several dtheta.

Usage: python run.py [--L 40] [--t-end 1] [--dtheta 0,8,25] [--out-dir results]
(defaults: the paper's configuration in config.toml, which takes long at L = 200).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pendular.config import load_config
from pendular.runs import integrator_names, run_sweep

HERE = Path(__file__).resolve().parent
DTHETA_DEG = "0,8,25"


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
    result = run_sweep(cfg, dtheta, ["network", "meanfield"], args.out_dir,
                       log=lambda m: print(m, file=sys.stderr), L=args.L, t_end=args.t_end,
                       progress=False if args.no_progress else None)
    from pendular.analysis.paper_figures import plot_fig6
    from pendular.analysis.plots import noise_floor
    from pendular.io.results import open_results

    datasets = [open_results(f) for f in result["files"]]
    fig6 = Path(args.out_dir) / "fig6_variances_nw_vs_mf.png"
    plot_fig6(datasets, fig6)
    result["fig6"] = str(fig6)
    result["noise_floor"] = {Path(f).stem: dict(zip(("sigma_v2", "sigma_p2"), noise_floor(ds)))
                             for f, ds in zip(result["files"], datasets)}
    result["final"] = {Path(f).stem: {k: float(ds[k].values[-1]) for k in ("sigma_v2", "sigma_p2")}
                       for f, ds in zip(result["files"], datasets)}
    (Path(args.out_dir) / "summary.json").write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
