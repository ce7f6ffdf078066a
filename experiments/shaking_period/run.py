"""Issue 15.4: the bridge volumes after shaking against the shaking period over the flow time T0.

Prepares one set-up A bed per (period / T0, hysteresis) with ``PrepareConfig(flow="coupled")``
(the liquid flows between the Contact Dynamics steps, shaking and settling) and one with
``flow="none"`` (the paper's model, the limit period / T0 -> 0). Every bed has the same beads,
deposit, wall motion and seed, so the bead motion is the same (set-up A has no capillary
forces); only the liquid differs. Writes, per bed, results/<label>.npz (V, xi, S, theta [rad]
of the bridges after settling, before any static run) and results/<label>.json (stats,
sigma_v^2 / <V>^2, KS to the exponential, fraction at the formation volume).
A bed whose file exists is skipped (the sweep resumes).

    nice -n 10 python run.py [--dtheta 25 0] [--ratios 1e-6 1e-4 ...] [--flow-every 10] [--n-beads 200]
        [--cycles 5] [--results results]

The convergence in flow_every of README.md:
    python run.py --no-paper --n-beads 60 --cycles 2 --ratios 1e-4 --dtheta 25 --flow-every 2 5 10 20 \
        --results results/flow_every
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from pendular.io.atomic import atomic_write
from pendular.particles.prepare import PrepareConfig, prepare

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
#: the sweep of README.md: period / T0 over 7 decades, the paper's limit first
RATIOS = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0)
DTHETAS = (25.0, 0.0)
THETA_A = 32.0
#: the beds: 200 beads, 5 wall periods at Gamma = 3, 50 Hz, 100 CD steps per period, seed 1
BASE = dict(n_beads=200, cycles=5, steps_per_cycle=100, seed=1, theta_a_deg=THETA_A)


def label(ratio: float | None, dtheta: float, flow_every: int = 10) -> str:
    if ratio is None:
        return "none"
    tail = "" if flow_every == 10 else f"_k{flow_every}"
    return f"r{ratio:.0e}_dth{dtheta:g}{tail}"


def config(ratio: float | None, dtheta: float, flow_every: int = 10, **base) -> PrepareConfig:
    """The bed of one sweep point: flow none (ratio None) or coupled at period / T0 = ratio."""
    kw = {**BASE, **base}
    if ratio is None:
        return PrepareConfig(**kw)
    period = PrepareConfig(**kw).period_s
    return PrepareConfig(**kw, flow="coupled", T0_s=period / ratio, theta_r_deg=THETA_A - dtheta,
                         flow_every=flow_every)


def volume_summary(bed) -> dict:
    """sigma_v^2 / <V>^2, KS to the exponential and the fraction at the formation volume of a bed."""
    V = np.asarray(bed.V, dtype=float)
    out = dict(bed.volume_statistics())
    out.update(n_bridges=int(V.size), mean_V=float(V.mean()), sigma_v2_rel=float(V.var() / V.mean() ** 2))
    th = np.degrees(np.asarray(bed.theta, dtype=float))
    out.update(theta_min_deg=float(th.min()), theta_max_deg=float(th.max()), theta_mean_deg=float(th.mean()))
    return out


def run_one(cfg: PrepareConfig, name: str, results: Path = RESULTS) -> dict:
    """Prepare one bed, write results/<name>.npz and return its summary row."""
    bed = prepare(cfg)
    row = {"label": name, "flow": cfg.flow, "period_over_T0": cfg.period_over_T0 if cfg.flow == "coupled" else 0.0,
           "dtheta_deg": cfg.theta_a_deg - cfg.theta_r_deg if cfg.flow == "coupled" else None,
           "flow_every": cfg.flow_every, "config": asdict(cfg), "stats": bed.stats, **volume_summary(bed)}

    def write(f):
        buf = io.BytesIO()
        np.savez(buf, V=bed.V, xi=bed.xi, S=bed.S, theta=bed.theta, bridge_i=bed.bridge_i, bridge_j=bed.bridge_j)
        f.write(buf.getvalue())

    results.mkdir(parents=True, exist_ok=True)
    atomic_write(results / f"{name}.npz", write)
    text = json.dumps(row, default=float, sort_keys=True, indent=1) + "\n"
    atomic_write(results / f"{name}.json", lambda f: f.write(text.encode()))
    return row


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dtheta", type=float, nargs="+", default=list(DTHETAS))
    ap.add_argument("--ratios", type=float, nargs="+", default=list(RATIOS))
    ap.add_argument("--flow-every", type=int, nargs="+", default=[10])
    ap.add_argument("--no-paper", action="store_true", help="skip the flow = none bed")
    ap.add_argument("--results", type=Path, default=RESULTS)
    ap.add_argument("--n-beads", type=int, default=BASE["n_beads"])
    ap.add_argument("--cycles", type=int, default=BASE["cycles"])
    a = ap.parse_args(argv)
    size = dict(n_beads=a.n_beads, cycles=a.cycles)
    todo: list[tuple[float | None, float, int]] = [] if a.no_paper else [(None, 0.0, 10)]
    todo += [(r, d, k) for d in a.dtheta for k in a.flow_every for r in a.ratios]
    for ratio, dth, k in todo:
        name = label(ratio, dth, k)
        if (a.results / f"{name}.npz").exists():
            continue
        t0 = time.perf_counter()
        row = run_one(config(ratio, dth, k, **size), name, a.results)
        print(f"{name}: {row['n_bridges']} bridges, sigma_v^2/<V>^2 = {row['sigma_v2_rel']:.4f}, "
              f"KS = {row['ks_exponential']:.3f}, at v_new {row['fraction_at_formation_volume']:.3f}, "
              f"drift {row['stats']['liquid_drift']:.1e}, {time.perf_counter() - t0:.0f} s", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
