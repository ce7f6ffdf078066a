"""Set-up A binned relaxation: bridges grouped by V(t=0), mean volume vs time, network and mean field.

Usage: python run.py [--n-beads 2500] [--cycles 20] [--t-end 100] [--bed bed.nc] [--out-dir results]
Prepares the bed (or reuses --bed / results/bed.nc made with the same config), runs
every (dtheta, model) of config.toml, writes <model>_dtheta<d>.nc, summary.json and
binned_relaxation.png.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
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
    ap.add_argument("--bed", default=None, help="prepared bed file (pendular prepare output)")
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
    runs: dict[float, dict] = {}
    result: dict = {"bed": bed.summary(), "runs": []}
    for dth in exp.sweep.dtheta_deg:
        for model in exp.sweep.models:
            t0 = time.perf_counter()
            run_cfg = replace_options(exp, theta_a=h.theta_r_deg + dth, model=model)   # what this run is
            path = out / f"{model}_dtheta{dth:g}.nc"
            sim = simulation_from_config(run_cfg, table=table, bed=bed, attrs={**source, "output_path": str(path)})
            res = sim.run(it.t_end, output=output_grid(exp), progress=progress, save_state=True)
            res.write(path)
            ds = res.dataset
            runs.setdefault(dth, {})[model] = ds
            spread = an.bin_spread(ds)
            result["runs"].append({
                "dtheta_deg": dth, "model": model, "file": str(path), "wall_s": time.perf_counter() - t0,
                "n_bridges": ds.attrs["n_bridges"], "n_ruptured_beyond": ds.attrs["n_ruptured_beyond"],
                "n_ruptured_run": ds.attrs["n_ruptured_run"],
                "liquid_drift": float(abs(ds["volume_drift"].values).max()),   # bridges + films, whole run
                "sigma_p2_0": float(ds["sigma_p2"].values[0]), "sigma_p2_end": float(ds["sigma_p2"].values[-1]),
                "sigma_v2_0": float(ds["sigma_v2"].values[0]), "sigma_v2_end": float(ds["sigma_v2"].values[-1]),
                "bin_spread_0": float(spread[0]), "bin_spread_end": float(spread[-1])})
            print(json.dumps(result["runs"][-1]), file=sys.stderr)
    for dth, r in runs.items():
        if "network" in r and "meanfield" in r:
            t = r["network"]["time"].values
            early = float(t[len(t) // 3])
            result.setdefault("mf_deviation_early", {})[f"{dth:g}"] = {
                "t_max": early, "max_dev_over_meanV": an.binned_deviation(r["network"], r["meanfield"], early)}
    result["figure"] = str(an.plot_binned_relaxation(runs, out / "binned_relaxation.png"))
    (out / "summary.json").write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
