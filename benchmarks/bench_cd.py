"""Contact Dynamics benchmarks: Gauss-Seidel throughput, step A/B comparisons and a bed preparation.

Run: python benchmarks/bench_cd.py [--n-beads 2500] [--cycles 2] [--sweeps 200] [--ab-steps 40]
Prints

* contacts x sweeps per second of the numba Gauss-Seidel kernels (key order,
  and the slab-parallel kernel) on a poured bed;
* an A/B of the time stepping on a shaken bed: the fresh cell-list search with
  the key-ordered sweep ("cells/key", the original scheme) against the Verlet
  list ("verlet/key") and the Verlet list with the slab sweep ("verlet/slabs"),
  interleaved (A, B, C, A, B, C, ...) from copies of the same state, with
  medians of the CPU time per step and their ratios;
* the phases of a preparation (pour, shake, settle): steps, mean sweeps per
  step, wall and CPU time, and an extrapolation of the shaking to 20 cycles.

CPU times (process_time) are less sensitive to a busy machine than wall
times, but with several threads they add the threads up; the number of
threads is numba's (NUMBA_NUM_THREADS). Say how busy the machine was when
you quote them.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import importlib
import json
import math
import time

import numpy as np

# the module itself (the package pendular.particles exports its function `prepare` under that name)
prep = importlib.import_module("pendular.particles.prepare")
from pendular.particles.deposit import random_deposit, random_radii  # noqa: E402
from pendular.particles.dynamics import Beads, Box, CDParams, CDSystem, step  # noqa: E402
from pendular.particles.gauss_seidel import gs_solve_nb, gs_solve_slabs_nb, slab_order  # noqa: E402

SCHEMES = {"cells/key": dict(neighbours="cells", ordering="key"),
           "verlet/key": dict(neighbours="verlet", ordering="key"),
           "verlet/slabs": dict(neighbours="verlet", ordering="slabs")}


def _poured(n_beads: int, seed: int = 1):
    cfg = prep.PrepareConfig(n_beads=n_beads)
    rng = np.random.default_rng(seed)
    r = random_radii(n_beads, cfg.r_pol, rng)
    L = max(8.0, (float((4 / 3 * np.pi * r ** 3).sum()) / 0.6) ** (1 / 3))
    x = random_deposit(r, L, L, rng, solid_fraction=0.2)
    s = CDSystem(Beads.at_rest(x, r), Box(L, L), cfg.wall, wall_on=False)
    p = CDParams(dt=cfg.dt, mu=cfg.mu, tol=cfg.tol, max_iter=cfg.max_iter)
    t0 = time.perf_counter()
    info, _ = prep.settle(s, p, cfg.settle_ke, cfg.max_settle_s / cfg.t_g_s)
    return s, p, info, time.perf_counter() - t0


def bench_gauss_seidel(s, p, info, sweeps: int) -> dict:
    c = info.contacts
    b = s.beads
    v0, w0 = b.v.copy(), b.w.copy()
    v0[:, 2] -= p.dt
    first = np.where(c.i >= 0, c.i, c.j)
    slabs = slab_order(b.x[first, 0], s.box.lx, 2.0 * float(b.r.max()) + p.alert)
    out = {"n_beads": b.n, "candidate_contacts": int(c.i.size),
           "loaded_contacts": int(((info.P * c.normal).sum(1) > 0).sum())}
    runs = {"key": (gs_solve_nb, np.arange(c.i.size), ())}
    if slabs is not None:
        runs["slabs"] = (gs_solve_slabs_nb, slabs[0], (slabs[1],))
        out["slabs"] = int(slabs[1].size - 1)
    for name, (fn, perm, extra) in runs.items():
        args = (c.i[perm], c.j[perm], np.ascontiguousarray(c.normal[perm]), c.gap[perm])
        for _ in range(2):  # the first call compiles or loads the cache
            t0 = time.perf_counter()
            it, _ = fn(*args, v0.copy(), w0.copy(), 1 / b.mass, b.r, 1 / b.inertia, 0.0, p.dt, p.mu, 0.0,
                       sweeps, np.zeros((c.i.size, 3)), *extra)
            dt = time.perf_counter() - t0
        out[f"contact_sweeps_per_s_{name}"] = c.i.size * it / dt
    return out


def bench_steps(s, p, n_steps: int, reps: int) -> dict:
    """Interleaved A/B/C of the schemes from copies of one state; CPU s per step, medians."""
    times = {k: [] for k in SCHEMES}
    sweeps = {k: 0 for k in SCHEMES}
    for k, kw in SCHEMES.items():  # warm up (compile, load caches)
        s2 = copy.deepcopy(s)
        s2._verlet = None
        step(s2, dataclasses.replace(p, **kw))
    for _ in range(reps):
        for k, kw in SCHEMES.items():
            s2 = copy.deepcopy(s)
            s2._verlet = None
            pk = dataclasses.replace(p, **kw)
            t0 = time.process_time()
            for _ in range(n_steps):
                sweeps[k] += step(s2, pk).sweeps
            times[k].append((time.process_time() - t0) / n_steps)
    base = float(np.median(times["cells/key"]))
    return {k: {"cpu_s_per_step_median": float(np.median(v)), "ratio_to_cells_key": float(np.median(v)) / base,
                "mean_sweeps": sweeps[k] / (reps * n_steps)} for k, v in times.items()}


def bench_prepare(n_beads: int, cycles: int) -> dict:
    """Time each phase of prepare() by wrapping step() and settle()."""
    counts = {"steps": 0, "sweeps": 0}
    phases = {}
    orig_step, orig_settle = prep.step, prep.settle

    def counting_step(sys, p):
        info = orig_step(sys, p)
        counts["steps"] += 1
        counts["sweeps"] += info.sweeps
        return info

    def timed_settle(*a, **k):
        c0, t0, w0 = dict(counts), time.process_time(), time.perf_counter()
        res = orig_settle(*a, **k)
        name = "settle" if k.get("liquid") is not None else "pour"
        phases[name] = {"steps": counts["steps"] - c0["steps"], "sweeps": counts["sweeps"] - c0["sweeps"],
                        "cpu_s": time.process_time() - t0, "wall_s": time.perf_counter() - w0}
        return res

    prep.step, prep.settle = counting_step, timed_settle
    try:
        cfg = prep.PrepareConfig(n_beads=n_beads, cycles=cycles)
        t0, c0 = time.perf_counter(), time.process_time()
        bed = prep.prepare(cfg)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        prep.step, prep.settle = orig_step, orig_settle
    sh = {"steps": counts["steps"], "sweeps": counts["sweeps"], "cpu_s": cpu, "wall_s": wall}
    for ph in phases.values():
        for k in sh:
            sh[k] -= ph[k]
    phases["shake"] = sh
    for ph in phases.values():
        ph["mean_sweeps_per_step"] = ph["sweeps"] / max(ph["steps"], 1)
        ph["cpu_s_per_step"] = ph["cpu_s"] / max(ph["steps"], 1)
    per_cycle = sh["cpu_s"] / cycles if cycles else math.nan
    return {"n_beads": n_beads, "cycles": cycles, "wall_s": wall, "cpu_s": cpu, "phases": phases,
            "shake_cpu_s_per_cycle": per_cycle,
            "extrapolated_cpu_s_20_cycles": cpu + (20 - cycles) * per_cycle, **bed.summary()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-beads", type=int, default=2500)
    ap.add_argument("--cycles", type=int, default=2)
    ap.add_argument("--sweeps", type=int, default=200)
    ap.add_argument("--ab-steps", type=int, default=40, help="steps per A/B repeat (0: skip the A/B)")
    ap.add_argument("--ab-reps", type=int, default=5)
    ap.add_argument("--skip-prepare", action="store_true")
    a = ap.parse_args()
    s, p, info, t_pour = _poured(a.n_beads)
    gs = bench_gauss_seidel(s, p, info, a.sweeps)
    gs["pour_wall_s"] = t_pour
    print(json.dumps({"gauss_seidel": gs}, indent=1))
    if a.ab_steps > 0:
        # shake for one wall period so the A/B sees beds in flight and landing
        cfg = prep.PrepareConfig(n_beads=a.n_beads)
        s.t, s.wall_on = 0.0, True
        for _ in range(cfg.steps_per_cycle // 2):
            step(s, p)
        print(json.dumps({"steps_ab": bench_steps(s, p, a.ab_steps, a.ab_reps)}, indent=1))
    if not a.skip_prepare:
        print(json.dumps({"prepare": bench_prepare(a.n_beads, a.cycles)}, indent=1))


if __name__ == "__main__":
    main()
