"""Set-up A diagnostics: where the tiny bridges and the gap bridges of a prepared bed come from.

Usage: python diagnose.py [--n-beads 400] [--set KEY=VALUE ...] [--label NAME] [--out results/diagnose.jsonl]

Runs one :func:`pendular.particles.prepare.prepare` with the [prepare] of config.toml (and the
overrides) and records, without changing the preparation, the liquid bridges at the end of the
shaking (a wrapper around the final ``settle``). It reports for the final bed:

* fraction of bridges at the formation volume v_new xi^3 (to 1e-9 relative), split into those
  formed during the shaking and those formed during the final settling;
* formations and ruptures in each phase;
* fraction of bridges with S > 1e-6, 1e-3, 0.01, 0.05 R0 and the same among force-carrying contacts
  of the final CD step;
* the KS distance of all volumes to the maximum-likelihood exponential, with and without the
  bridges at v_new.

Appends one JSON line per run to --out.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from scipy import stats as sst

import importlib

from pendular.config import load_experiment
from pendular.io.atomic import atomic_write

HERE = Path(__file__).resolve().parent
# the module (pendular.particles re-exports a function of the same name)
prep = importlib.import_module("pendular.particles.prepare")


def _value(s: str):
    for cast in (int, float):
        try:
            return cast(s)
        except ValueError:
            pass
    return s


def ks(V: np.ndarray) -> float:
    return float(sst.kstest(V, "expon", args=(0.0, float(V.mean()))).statistic) if V.size > 1 else float("nan")


def run(overrides: dict, save: str = "", split: str = "bead") -> dict:
    exp = load_experiment(HERE / "config.toml", prepare=overrides)
    cfg = exp.prepare.to_prepare_config() if hasattr(exp, "prepare") else None
    if cfg is None:
        raise SystemExit("config.toml has no [prepare]")
    snap: dict = {}
    orig = prep.settle

    def settle(sys, p, ke, t_max, *, liquid=None, **kw):
        if liquid is not None:
            i, j, V = liquid.bridges()
            snap.update(keys=set(zip(i.tolist(), j.tolist())), V=V, formed=liquid.formed,
                        ruptured=liquid.ruptured, film=float(liquid.film.sum()),
                        ke=0.5 * float((sys.beads.mass * (sys.beads.v ** 2).sum(1)).sum()) / sys.beads.n)
        return orig(sys, p, ke, t_max, liquid=liquid, **kw)

    orig_evenly = prep.Liquid.evenly

    def evenly(*a, **k):
        liq = orig_evenly(*a, **k)
        liq.split = split
        return liq

    prep.settle = settle
    prep.Liquid.evenly = staticmethod(evenly)
    t0 = time.perf_counter()
    try:
        bed = prep.prepare(cfg)
    finally:
        prep.settle = orig
        prep.Liquid.evenly = orig_evenly
    if save:
        bed.save(save)
        np.save(str(save) + ".shaking_V.npy", np.asarray(snap["V"]))
    V, S, xi = np.asarray(bed.V), np.asarray(bed.S), np.asarray(bed.xi)
    at_min = np.abs(V - cfg.v_new * xi ** 3) <= 1e-9 * cfg.v_new
    keys = list(zip(bed.bridge_i.tolist(), bed.bridge_j.tolist()))
    new_in_settle = np.array([k not in snap["keys"] for k in keys])
    contact = set(zip(np.asarray(bed.contact_i).tolist(), np.asarray(bed.contact_j).tolist()))
    is_contact = np.array([k in contact for k in keys])
    out = {
        "overrides": overrides, "split": split, "n_beads": int(cfg.n_beads), "n_bridges": int(V.size),
        "wall_s": time.perf_counter() - t0, "settled": bool(bed.stats["settled"]),
        "packing_fraction": bed.stats["packing_fraction"], "mean_coordination": bed.stats["mean_coordination"],
        "mean_V": float(V.mean()), "v_new_over_meanV": float(cfg.v_new / V.mean()),
        "ks_all": ks(V), "ks_without_at_min": ks(V[~at_min]),
        "frac_at_min": float(at_min.mean()),
        "frac_at_min_formed_in_settling": float((at_min & new_in_settle).mean()),
        "frac_at_min_formed_in_shaking": float((at_min & ~new_in_settle).mean()),
        "frac_formed_in_settling": float(new_in_settle.mean()),
        "bridges_end_of_shaking": len(snap["keys"]),
        "frac_at_min_end_of_shaking": float(np.mean(np.isclose(snap["V"], cfg.v_new, rtol=0.5)))
        if len(snap["V"]) else float("nan"),
        "formed_shaking": snap["formed"], "ruptured_shaking": snap["ruptured"],
        "formed_settling": bed.stats["n_formed"] - snap["formed"],
        "ruptured_settling": bed.stats["n_ruptured"] - snap["ruptured"],
        "ke_per_bead_end_of_shaking": snap["ke"],
        "frac_force_contact": float(is_contact.mean()),
        "film_fraction": float(bed.film.sum() / (V.sum() + bed.film.sum())),
    }
    for s in (1e-6, 1e-3, 1e-2, 5e-2):
        out[f"frac_S_gt_{s:g}"] = float(np.mean(S > s))
    out["frac_S_gt_0.01_noncontact"] = float(np.mean((S > 1e-2) & ~is_contact))
    m = V.mean()
    for q in (0.1, 0.3, 1.0, 2.0):   # empirical CDF at q <V> against the exponential's 1 - exp(-q)
        out[f"cdf_at_{q:g}_mean"] = [float(np.mean(V <= q * m)), float(1 - np.exp(-q))]
    out["cv"] = float(V.std() / m)
    out["frac_tiny_lt_10vnew"] = float(np.mean(V < 10 * cfg.v_new * xi ** 3))
    out["ks_end_of_shaking"] = ks(np.asarray(snap["V"]))
    out["ks_contacts_only"] = ks(V[S <= 1e-2])
    out["liquid_in_gap_bridges"] = float(V[S > 1e-2].sum() / V.sum())
    out["S_over_Sstar_p90"] = float(np.quantile(S / ((1 + cfg.theta_a_deg * np.pi / 360) * np.cbrt(V)), 0.9))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--set", nargs="*", default=[], help="KEY=VALUE overrides of [prepare]")
    ap.add_argument("--label", default="")
    ap.add_argument("--split", default="bead", choices=("bead", "bridge"),
                    help="rupture share rule during agitation (particles.liquid.Liquid.split)")
    ap.add_argument("--save", default="",
                    help="write the bed here (and the end-of-shaking volumes to SAVE.shaking_V.npy)")
    ap.add_argument("--out", default=str(HERE / "results" / "diagnose.jsonl"))
    args = ap.parse_args(argv)
    ov = {}
    for kv in args.set:
        k, v = kv.split("=", 1)
        ov[k] = _value(v)
    res = run(ov, args.save, args.split)
    res["label"] = args.label
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    text = (out.read_bytes() if out.is_file() else b"") + (json.dumps(res) + "\n").encode()
    atomic_write(out, lambda fh: fh.write(text))
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
