"""Set-up A: final volume PDF at dtheta = 0 vs polydispersity r_pol, and sigma_v^2(t_end) vs r_pol.

Usage: python run.py [--n-beads 2500] [--cycles 20] [--t-end 100] [--r-pol 0.5,0.6,0.8,1.0] [--out-dir results]
Prepares one bed per r_pol (bed_rpol<r>.nc, reused if made with the same config), runs the
network model at dtheta = 0, writes network_rpol<r>.nc, summary.json and final_pdf_vs_rpol.png.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from pendular.analysis import setup_a as an
from pendular.io.results import write_results
from pendular.config import load_experiment
from pendular.setup_a import prepared_bed, run_bed

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-beads", type=int, default=None)
    ap.add_argument("--cycles", type=int, default=None)
    ap.add_argument("--t-end", type=float, default=None, help="end time [T0]")
    ap.add_argument("--r-pol", default=None, help="comma-separated r_pol values")
    ap.add_argument("--out-dir", default=str(HERE / "results"))
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rp = [float(x) for x in args.r_pol.split(",")] if args.r_pol else None
    exp = load_experiment(HERE / "config.toml", integrator={"t_end": args.t_end}, sweep={"r_pol": rp})
    run = {"theta_r_deg": exp.hysteresis.theta_r_deg, "r_pol": exp.sweep.r_pol, "t_end": exp.integrator.t_end,
           "rtol": exp.integrator.rtol, "T0_s": exp.output.T0_s, "n_times": exp.output.n_times}
    runs = {}
    result: dict = {"runs": []}
    for r in run["r_pol"]:
        cfg = load_experiment(HERE / "config.toml", prepare={"n_beads": args.n_beads, "cycles": args.cycles,
                                                             "r_pol": r}).prepare.to_prepare_config()
        bed = prepared_bed(cfg, out / f"bed_rpol{r:g}.nc", progress=not args.no_progress)
        th = math.radians(run["theta_r_deg"])
        ds = run_bed(bed, theta_r=th, theta_a=th, t_end=run["t_end"], model="network", T0=run["T0_s"],
                     n_times=run["n_times"], rtol=run["rtol"], progress=not args.no_progress)
        path = out / f"network_rpol{r:g}.nc"
        write_results(ds, path)
        runs[r] = ds
        result["runs"].append({"r_pol": r, "file": str(path), "n_bridges": ds.attrs["n_bridges"],
                               "mean_V": float(ds["mean_V"].values[0]),
                               "sigma_v2_end": an.final_variance(ds),
                               "cv_end": math.sqrt(an.final_variance(ds)) / float(ds["mean_V"].values[-1]),
                               "sigma_p2_0": float(ds["sigma_p2"].values[0]),
                               "sigma_p2_end": float(ds["sigma_p2"].values[-1]),
                               "n_ruptured_run": ds.attrs["n_ruptured_run"]})
    result["figure"] = str(an.plot_final_pdf_vs_rpol(runs, out / "final_pdf_vs_rpol.png"))
    (out / "summary.json").write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
