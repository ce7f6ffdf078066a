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

from pendular import load_table
from pendular.analysis import setup_a as an
from pendular.config import load_experiment, replace_options, replace_sections
from pendular.runs import output_grid, prepared_bed, simulation_from_config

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
    exp = load_experiment(HERE / "config.toml", integrator={"t_end": args.t_end}, sweep={"r_pol": rp},
                          prepare={"n_beads": args.n_beads, "cycles": args.cycles})
    progress = not args.no_progress
    table = load_table(exp.table.preset, progress=progress)
    it = exp.integrator
    runs = {}
    result: dict = {"runs": []}
    for r in exp.sweep.r_pol:
        run_cfg = replace_options(replace_sections(exp, prepare={"r_pol": r}), theta_a=exp.hysteresis.theta_r_deg,
                                  model="network")     # what this run is: dtheta = 0 on the r_pol bed
        bed_path = out / f"bed_rpol{r:g}.nc"
        bed = prepared_bed(run_cfg, bed_path, progress=progress)
        path = out / f"network_rpol{r:g}.nc"
        sim = simulation_from_config(run_cfg, table=table, bed=bed,
                                     attrs={"source": str(bed_path), "output_path": str(path)})
        res = sim.run(it.t_end, output=output_grid(exp), progress=progress, save_state=True)
        res.write(path)
        ds = res.dataset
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
