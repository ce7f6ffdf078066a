"""Set-up A: the same bed with its real gaps and with every gap set to zero (xi kept).

Usage: python run.py [--n-beads 1000] [--t-end 100] [--bed bed.nc] [--out-dir results]
Prepares the bed of config.toml's [prepare] (results/bed.nc, reused if made with the same
config), then runs the network model at theta_a = theta_r + dtheta for
  real_exact   : real gaps S, rupture at the exact rupture gap of the bridge table
  real_willett : real gaps S, rupture at Willett's S* = (1 + theta/2) V^(1/3) (the paper's)
  zero_gaps    : every S = 0, xi kept (no bridge can rupture)
Writes <case>.nc, summary.json and gaps_vs_zero_gaps.png (plot.py redraws it).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

from pendular import load_table
from pendular.config import load_experiment, replace_options, replace_sections
from pendular.io.atomic import atomic_write
from pendular.io.beds import read_bed
from pendular.runs import output_grid, prepared_bed, simulation_from_config

HERE = Path(__file__).resolve().parent
#: case name -> (gaps kept?, rupture criterion)
CASES = {"real_exact": (True, "exact"), "real_willett": (True, "willett"), "zero_gaps": (False, "exact")}


def zero_gaps(bed):
    """The same bed with every bridge gap S set to 0 (bead positions, xi and volumes kept)."""
    return dataclasses.replace(bed, S=np.zeros_like(bed.S))


def final_numbers(ds) -> dict:
    """Plateau measures of one run: sigma_v^2 at t_end and its relative change over the last
    decade of time, <V>, ruptures, contact-angle classes at t_end."""
    t = ds["time"].values
    s2 = ds["sigma_v2"].values
    k = int(np.searchsorted(t, t[-1] / 10.0))
    return {"sigma_v2_end": float(s2[-1]), "mean_V_end": float(ds["mean_V"].values[-1]),
            "sigma_v2_over_meanV2_end": float(s2[-1] / ds["mean_V"].values[-1] ** 2),
            "sigma_v2_change_last_decade": float(abs(s2[-1] - s2[k]) / s2[-1]),
            "n_alive_start": int(ds["n_alive"].values[0]), "n_alive_end": int(ds["n_alive"].values[-1]),
            "fraction_theta_near_a_end": float(ds["fraction_theta_near_a"].values[-1]),
            "fraction_theta_near_r_end": float(ds["fraction_theta_near_r"].values[-1]),
            "sigma_v2_start": float(s2[0]), "volume_drift_end": float(ds["volume_drift"].values[-1])}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-beads", type=int, default=None)
    ap.add_argument("--t-end", type=float, default=None, help="end time [T0]")
    ap.add_argument("--bed", default=None)
    ap.add_argument("--only", default=None, help="comma-separated case names")
    ap.add_argument("--out-dir", default=str(HERE / "results"))
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    exp = load_experiment(HERE / "config.toml", prepare={"n_beads": args.n_beads},
                          integrator={"t_end": args.t_end})
    progress = not args.no_progress
    bed = read_bed(args.bed) if args.bed else prepared_bed(exp, out / "bed.nc", progress=progress)
    table = load_table(exp.table.preset, progress=progress)
    h = exp.hysteresis
    dth = exp.sweep.dtheta_deg[0]
    base = replace_options(exp, theta_a=h.theta_r_deg + dth, model=exp.sweep.models[0])
    src = str(args.bed or out / "bed.nc")
    result: dict = {"bed": bed.summary(), "dtheta_deg": dth, "theta_r_deg": h.theta_r_deg, "runs": {}}
    # each run reads its bed from a file (network.source = "bed"): the real one and its zero-gap copy
    bed_file = Path(src)
    if not bed_file.is_file():
        bed.save(bed_file)
    zero_file = out / "bed_zero_gaps.nc"
    zero_gaps(bed).save(zero_file)
    names = args.only.split(",") if args.only else list(CASES)
    for name in names:
        keep, rupture = CASES[name]
        cfg = replace_sections(base, events={"rupture": rupture},
                               network={"source": "bed", "path": str(bed_file if keep else zero_file)})
        path = out / f"{name}.nc"
        sim = simulation_from_config(cfg, table=table, attrs={"source": str(bed_file), "gaps": "real" if keep
                                                               else "zero", "case": name, "output_path": str(path)})
        res = sim.run(exp.integrator.t_end, output=output_grid(exp), progress=progress, save_state=True)
        res.write(path)
        result["runs"][name] = {"file": str(path), "rupture": rupture, "gaps": "real" if keep else "zero",
                                "wall_s": res.stats.get("wall_s"), **final_numbers(res.dataset)}
    text = json.dumps(result, indent=1).encode()
    atomic_write(out / "summary.json", lambda fh: fh.write(text))
    from plot import main as plot_main

    result["figure"] = str(plot_main(["--out-dir", str(out)]))
    return result


if __name__ == "__main__":
    print(json.dumps(main(), indent=1))
