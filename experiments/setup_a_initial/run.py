"""Set-up A: post-shaking volume distribution and its exponential fit, for several agitations.

Usage: python run.py [--n-beads 400] [--cycles N] [--only K] [--out-dir results]
For each [[sweep.agitation]] of config.toml prepares the bed (bed_<k>.nc, reused if made with
the same config), fits pdf ~ exp(-V/<V>) by maximum likelihood and reports the fit
quality (KS distance, MLE Gamma shape k: 1 = exponential), how much the shaking renewed
the bridges (ruptures per bridge) and the fraction of tiny bridges (V < 10 v_new xi^3).
Writes summary.json and initial_distribution_<k>.png.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from pendular.analysis import setup_a as an
from pendular.config import load_experiment
from pendular.particles.prepare import PrepareConfig
from pendular.runs import prepared_bed

HERE = Path(__file__).resolve().parent


def configs(path: Path, **override) -> list[PrepareConfig]:
    """One PrepareConfig per [[sweep.agitation]] of the config ([prepare] with overrides; None = keep)."""
    exp = load_experiment(path, prepare=override)
    return [p.to_prepare_config() for p in exp.agitations()]


def describe(bed) -> dict:
    """Fit and renewal measures of one prepared bed."""
    fit = an.fit_exponential(bed.V)
    v_new = bed.config["v_new"]
    tiny = bed.V < 10 * v_new * bed.xi ** 3  # bridges formed during shaking that never received liquid
    _, counts = np.unique(bed.V, return_counts=True)
    return {"fit": fit._asdict(), "n_bridges": int(bed.V.size),
            "ruptures_per_bridge": bed.stats["n_ruptured"] / bed.V.size,
            "formed_per_bridge": bed.stats["n_formed"] / bed.V.size,
            "tiny_fraction": float(np.mean(tiny)), "tiny_liquid_fraction": float(bed.V[tiny].sum() / bed.V.sum()),
            "fit_without_tiny": an.fit_exponential(bed.V[~tiny])._asdict() if (~tiny).sum() >= 2 else None,
            "largest_equal_volume_fraction": float(counts.max() / bed.V.size),
            "packing_fraction": bed.stats["packing_fraction"], "settled": bool(bed.stats["settled"]),
            "film_fraction": float(bed.film.sum() / (bed.V.sum() + bed.film.sum()))}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-beads", type=int, default=None)
    ap.add_argument("--cycles", type=int, default=None)
    ap.add_argument("--only", default=None, help="comma-separated agitation indices to run")
    ap.add_argument("--out-dir", default=str(HERE / "results"))
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    cfgs = configs(HERE / "config.toml", n_beads=args.n_beads, cycles=args.cycles)
    only = [int(k) for k in args.only.split(",")] if args.only else range(len(cfgs))
    result = {"runs": []}
    for k in only:
        cfg = cfgs[k]
        bed = prepared_bed(cfg, out / f"bed_{k}.nc", progress=not args.no_progress)
        d = describe(bed)
        d.update({"index": k, "gamma": cfg.wall.gamma, "frequency_hz": cfg.frequency_hz, "cycles": cfg.cycles,
                  "amplitude_R0": cfg.wall.amplitude, "config": asdict(cfg)})
        fit = an.ExponentialFit(**d["fit"])
        d["figure"] = str(an.plot_initial_distribution(
            bed.V, out / f"initial_distribution_{k}.png", fit=fit,
            title=f"Gamma = {cfg.wall.gamma:.3g}, f = {cfg.frequency_hz:g} Hz, {cfg.cycles} cycles"))
        result["runs"].append(d)
    (out / "summary.json").write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
