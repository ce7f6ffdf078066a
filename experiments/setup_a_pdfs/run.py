"""Set-up A: volume PDFs at several times, <theta>(V), and mode fractions over time (network model).

Usage: python run.py [--n-beads 2500] [--cycles 20] [--t-end 100] [--bed bed.nc] [--out-dir results]
Writes <model>_dtheta<d>.nc, summary.json and pdfs_theta_modes_dtheta<d>.png per run.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from pendular.analysis import setup_a as an
from pendular.io.packings import read_prepared
from pendular.io.results import write_results
from pendular.config import load_experiment
from pendular.setup_a import prepared_bed, run_bed

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-beads", type=int, default=None)
    ap.add_argument("--cycles", type=int, default=None)
    ap.add_argument("--t-end", type=float, default=None, help="end time [T0]")
    ap.add_argument("--bed", default=None)
    ap.add_argument("--out-dir", default=str(HERE / "results"))
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    exp = load_experiment(HERE / "config.toml", prepare={"n_beads": args.n_beads, "cycles": args.cycles},
                          integrator={"t_end": args.t_end})
    cfg = exp.prepare.to_prepare_config()
    run = {"theta_r_deg": exp.hysteresis.theta_r_deg, "dtheta_deg": exp.sweep.dtheta_deg, "models": exp.sweep.models,
           "t_end": exp.integrator.t_end, "rtol": exp.integrator.rtol, "T0_s": exp.output.T0_s,
           "n_times": exp.output.n_times}
    # a given bed file is used as it is; otherwise results/bed.nc is reused only if made with this config
    bed = (read_prepared(args.bed) if args.bed
           else prepared_bed(cfg, out / "bed.nc", progress=not args.no_progress))
    result: dict = {"bed": bed.summary(), "runs": []}
    for dth in run["dtheta_deg"]:
        for model in run["models"]:
            ds = run_bed(bed, theta_r=math.radians(run["theta_r_deg"]),
                         theta_a=math.radians(run["theta_r_deg"] + dth), t_end=run["t_end"], model=model,
                         T0=run["T0_s"], n_times=run["n_times"], rtol=run["rtol"],
                         progress=not args.no_progress)
            path = out / f"{model}_dtheta{dth:g}.nc"
            write_results(ds, path)
            fr = an.mode_fractions(ds)
            fig = an.plot_pdfs_theta_modes(ds, out / f"pdfs_theta_modes_{model}_dtheta{dth:g}.png")
            result["runs"].append({"dtheta_deg": dth, "model": model, "file": str(path), "figure": str(fig),
                                   "fractions_end": fr[-1].tolist(), "max_fraction_sum_error":
                                   float(abs(fr.sum(1) - 1).max()),
                                   "pdf_times_s": ds["pdf_time_s"].values.tolist()})
    (out / "summary.json").write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
