"""Set-up A: volume PDFs at several times, <theta>(V), and mode fractions over time (network model).

Usage: python run.py [--n-beads 2500] [--cycles 20] [--t-end 100] [--bed bed.nc] [--out-dir results]
Writes <model>_dtheta<d>.nc, summary.json and pdfs_theta_modes_dtheta<d>.png per run.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pendular import load_table
from pendular.analysis import setup_a as an
from pendular.config import load_experiment, replace_options
from pendular.io.beds import read_bed
from pendular.runs import output_grid, prepared_bed, simulation_from_config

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
    progress = not args.no_progress
    # a given bed file is used as it is; otherwise results/bed.nc is reused only if made with this config
    bed = read_bed(args.bed) if args.bed else prepared_bed(exp, out / "bed.nc", progress=progress)
    table = load_table(exp.table.preset, progress=progress)
    it, h = exp.integrator, exp.hysteresis
    source = {"source": str(args.bed or out / "bed.nc")}
    result: dict = {"bed": bed.summary(), "runs": []}
    for dth in exp.sweep.dtheta_deg:
        for model in exp.sweep.models:
            run_cfg = replace_options(exp, theta_a=h.theta_r_deg + dth, model=model)   # what this run is
            path = out / f"{model}_dtheta{dth:g}.nc"
            sim = simulation_from_config(run_cfg, table=table, bed=bed, attrs={**source, "output_path": str(path)})
            res = sim.run(it.t_end, output=output_grid(exp), progress=progress, save_state=True)
            res.write(path)
            ds = res.dataset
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
