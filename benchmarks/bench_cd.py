"""Contact Dynamics benchmarks: Gauss-Seidel throughput and the wall time of a bed preparation.

Run: python benchmarks/bench_cd.py [--n-beads 2500] [--cycles 2] [--sweeps 200]
Prints contacts x sweeps per second of the numba Gauss-Seidel kernel on a
poured bed, and the phases of a preparation (pour, shake, settle) with their
steps, mean sweeps per step and wall time, plus an extrapolation of the
shaking phase to 20 cycles. Timings depend on the machine load; say so
when you quote them.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import importlib

# the module itself (the package pendular.particles exports its function `prepare` under that name)
prep = importlib.import_module("pendular.particles.prepare")
from pendular.particles.deposit import random_deposit, random_radii
from pendular.particles.dynamics import Beads, Box, CDParams, CDSystem
from pendular.particles.gauss_seidel import gs_solve_nb


def bench_gauss_seidel(n_beads: int, sweeps: int, seed: int = 1) -> dict:
    rng = np.random.default_rng(seed)
    r = random_radii(n_beads, 0.8, rng)
    L = max(8.0, (float((4 / 3 * np.pi * r ** 3).sum()) / 0.6) ** (1 / 3))
    x = random_deposit(r, L, L, rng, solid_fraction=0.2)
    s = CDSystem(Beads.at_rest(x, r), Box(L, L), wall_on=False)
    p = CDParams(dt=0.02, mu=0.3, tol=1e-3, max_iter=300)
    t0 = time.perf_counter()
    info, _ = prep.settle(s, p, 1e-6, 40.0)
    t_pour = time.perf_counter() - t0
    c = info.contacts
    b = s.beads
    args = (c.i, c.j, c.normal, c.gap)
    v0, w0 = b.v.copy(), b.w.copy()
    v0[:, 2] -= p.dt
    gs_solve_nb(*args, v0.copy(), w0.copy(), 1 / b.mass, b.r, 1 / b.inertia, 0.0, p.dt, p.mu, 0.0, 2,
                np.zeros((c.i.size, 3)))  # compile / load cache
    t0 = time.perf_counter()
    it, _ = gs_solve_nb(*args, v0.copy(), w0.copy(), 1 / b.mass, b.r, 1 / b.inertia, 0.0, p.dt, p.mu, 0.0,
                        sweeps, np.zeros((c.i.size, 3)))
    dt = time.perf_counter() - t0
    return {"n_beads": n_beads, "candidate_contacts": int(c.i.size),
            "loaded_contacts": int(((info.P * c.normal).sum(1) > 0).sum()), "sweeps": int(it),
            "contact_sweeps_per_s": c.i.size * it / dt, "pour_wall_s": t_pour, "pour_steps": round(s.t / p.dt)}


def bench_prepare(n_beads: int, cycles: int) -> dict:
    """Time each phase of prepare() by wrapping step()."""
    counts = {"steps": 0, "sweeps": 0}
    orig = prep.step

    def counting_step(sys, p):
        info = orig(sys, p)
        counts["steps"] += 1
        counts["sweeps"] += info.sweeps
        return info

    prep.step = counting_step
    try:
        cfg = prep.PrepareConfig(n_beads=n_beads, cycles=cycles)
        t0 = time.perf_counter()
        bed = prep.prepare(cfg)
        wall = time.perf_counter() - t0
    finally:
        prep.step = orig
    shake_steps = cycles * cfg.steps_per_cycle
    return {"n_beads": n_beads, "cycles": cycles, "wall_s": wall, "steps": counts["steps"],
            "shake_steps": shake_steps, "mean_sweeps_per_step": counts["sweeps"] / counts["steps"],
            "wall_s_per_step": wall / counts["steps"], **bed.summary()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-beads", type=int, default=2500)
    ap.add_argument("--cycles", type=int, default=2)
    ap.add_argument("--sweeps", type=int, default=200)
    ap.add_argument("--skip-prepare", action="store_true")
    a = ap.parse_args()
    gs = bench_gauss_seidel(a.n_beads, a.sweeps)
    print(json.dumps({"gauss_seidel": gs}, indent=1))
    if not a.skip_prepare:
        pr = bench_prepare(a.n_beads, a.cycles)
        # extrapolate: the shaking steps cost about the measured mean per step
        pr["extrapolated_wall_s_20_cycles"] = pr["wall_s"] + (20 - a.cycles) * 200 * pr["wall_s_per_step"]
        print(json.dumps({"prepare": pr}, indent=1))


if __name__ == "__main__":
    main()
