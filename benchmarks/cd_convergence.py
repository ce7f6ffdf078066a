"""Convergence of set-up A's agitation statistics in the Gauss-Seidel tolerance and the time step.

Run: PYTHONPATH=<src> NUMBA_NUM_THREADS=1 python benchmarks/cd_convergence.py [--n-beads 500]
     [--seeds 1 2 3] [--tols 3e-3 1e-3 3e-4 1e-4 3e-5] [--spc 200] [--cycles 2]
     [--gap-tols 0] [--pour-tol 1e-4] [--out FILE.json]

For each seed a bed is deposited and poured once (``prepare``'s sequence, at
``--pour-tol``), the liquid spread evenly over its contacts, and this poured
state is shaken for ``--cycles`` wall periods and settled (the ``prepare``
sequence after the pour) once per tolerance, so that every tolerance starts
from the same bed. Per run it reports the agitation statistics (bridges
formed and ruptured while shaking and settling, KS distance of the volumes
to the exponential, fraction at the formation volume, sigma_V^2/<V>^2,
packing fraction and coordination of the settled bed) and what the solver
left behind per shaking step: sweeps (mean, largest, how often max_iter
stopped the sweeps), the number of force-carrying bead pairs that appear and
disappear from one step to the next, the largest and mean overlap of the
contacts at the start of a step, and the complementarity residual of the
normal velocities in units of g dt (|u_n + S/dt| where P_n > 0, the
violation max(0, -(u_n + S/dt)) where P_n = 0; e_n = 0, see
:mod:`pendular.particles.gauss_seidel`).

Prints one JSON line per run and, with ``--out``, writes all of them as one
JSON list (atomically). CPU-heavy: 500 beads x 2 cycles x 5 tolerances x 3
seeds take ~30-60 min on one core of the 2-core box.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time

import numpy as np

from pendular.io.atomic import write_bytes_atomic
from pendular.io.beds import PreparedBed
from pendular.particles.dynamics import Beads, CDParams, CDSystem, gaps_min_image, step
from pendular.particles.liquid import Liquid
from pendular.particles.prepare import PrepareConfig, _touching, bed_statistics, deposit_system, settle


def pour(cfg: PrepareConfig, p: CDParams):
    """Deposit and pour as ``prepare`` does; returns (system, last StepInfo, poured stats, seconds)."""
    t0 = time.process_time()
    sys, _ = deposit_system(cfg)
    t_pour = 2.0 * math.sqrt(2.0 * float(sys.beads.x[:, 2].max())) + cfg.max_settle_s / cfg.t_g_s
    info, _ = settle(sys, p, cfg.settle_ke, t_pour)
    return sys, info, bed_statistics(sys, info), time.process_time() - t0


def normal_residual(sys: CDSystem, info, dt: float, v_wall: float, push_out: float = math.inf) -> tuple[float, float]:
    """(max, mean) complementarity residual of the end-of-step normal velocities, in g dt (against the
    target of :func:`pendular.particles.gauss_seidel.normal_target`: -S/dt, overlaps capped at push_out)."""
    c = info.contacts
    if c.i.size == 0:
        return 0.0, 0.0
    b = sys.beads
    n = c.normal
    j = c.j
    u = b.v[j] - b.r[j, None] * np.cross(b.w[j], n)
    wall = c.i < 0
    ii = np.where(wall, 0, c.i)
    ui = b.v[ii] + b.r[ii, None] * np.cross(b.w[ii], n)
    ui[wall] = (0.0, 0.0, v_wall)
    target = -c.gap / dt
    target = np.where(c.gap < 0.0, np.minimum(target, push_out), target)
    un = ((u - ui) * n).sum(1) - target
    pn = (info.P * n).sum(1)
    res = np.where(pn > 0.0, np.abs(un), np.maximum(0.0, -un)) / dt
    return float(res.max()), float(res.mean())


def final_statistics(sys: CDSystem, info, liq: Liquid, cfg: PrepareConfig) -> dict:
    """The agitation statistics of a settled bed: bridge counts, KS distance of the volumes to the
    exponential, fraction at the formation volume, sigma_V^2/<V>^2, packing and coordination in the
    bulk slab (``info``: the last step, its force-carrying contacts give the coordination)."""
    st = bed_statistics(sys, info)
    bi, bj, bV = liq.bridges()
    order = np.lexsort((bj, bi))
    bi, bj, bV = bi[order], bj[order], bV[order]
    xb, rb = sys.beads.x, sys.beads.r
    S = gaps_min_image(xb, rb, bi, bj, sys.box)
    xi = 2 * rb[bi] * rb[bj] / (rb[bi] + rb[bj])
    bed = PreparedBed(xb.copy(), rb.copy(), np.array([sys.box.lx, sys.box.ly, float((xb[:, 2] + rb).max())]),
                      bi, bj, np.maximum(S, 0.0), xi, bV, np.full(bi.size, math.radians(cfg.theta_a_deg)),
                      liq.film.copy(), bi[:0], bj[:0], {}, dataclasses.asdict(cfg))
    vs = bed.volume_statistics()
    return {"n_formed": liq.formed, "n_ruptured": liq.ruptured, "n_bridges": int(bi.size),
            "ks": vs["ks_exponential"], "frac_formation_volume": vs["fraction_at_formation_volume"],
            "sigma2_rel": float(bV.var() / bV.mean() ** 2) if bV.size else math.nan,
            "packing_fraction": st["packing_fraction"], "coordination": st["mean_coordination"],
            "liquid_drift": liq.drift()}


def initial_liquid(info0, st0: dict, r: np.ndarray, cfg: PrepareConfig) -> Liquid:
    """The liquid spread evenly over the force-carrying contacts of the poured bed, as ``prepare`` does."""
    ti, tj = _touching(info0)
    total = cfg.W * float((4.0 / 3.0 * math.pi * r ** 3).sum()) / st0["packing_fraction"]
    return Liquid.evenly(r.size, ti, tj, total, math.radians(cfg.theta_a_deg), cfg.v_new)


def shake_and_settle(sys0: CDSystem, info0, st0: dict, cfg: PrepareConfig, p: CDParams) -> dict:
    """The ``prepare`` sequence after the pour, from a copy of ``sys0``; returns the run's statistics."""
    sys = CDSystem(Beads(sys0.beads.x.copy(), sys0.beads.v.copy(), sys0.beads.w.copy(), sys0.beads.r.copy()),
                   sys0.box, cfg.wall, wall_on=cfg.cycles > 0)
    sys._keys, sys._P = sys0._keys.copy(), sys0._P.copy()
    r = sys.beads.r
    liq = initial_liquid(info0, st0, r, cfg)
    t0 = time.process_time()
    new_pn, sw, hit, opened, closed, ov_max, ov_mean, res_max, res_mean = [], [], 0, [], [], [], [], [], []
    prev = None
    for _ in range(int(cfg.cycles) * cfg.steps_per_cycle):
        zw0, zw1 = sys.z_wall(), sys.z_wall(sys.t + p.dt)
        info = step(sys, p)
        sw.append(info.sweeps)
        hit += info.sweeps >= p.max_iter
        g = info.contacts.gap
        ov_max.append(float(max(0.0, -g.min())) if g.size else 0.0)
        ov_mean.append(float(np.maximum(0.0, -g).mean()) if g.size else 0.0)
        rm, ra = normal_residual(sys, info, p.dt, (zw1 - zw0) / p.dt, p.push_out)
        res_max.append(rm)
        res_mean.append(ra)
        ti, tj = _touching(info)
        kk = ti * r.size + tj
        keys = set(kk.tolist())
        if prev is not None:
            opened.append(len(prev - keys))
            new = keys - prev
            closed.append(len(new))
            if new:   # normal impulses of the newly touching pairs, in units of m+ g dt
                pn = (info.P * info.contacts.normal).sum(1)
                pn = pn[(pn > 0.0) & (info.contacts.i >= 0)]   # the pairs of _touching, in its order
                isnew = np.isin(kk, np.fromiter(new, np.int64))
                new_pn.extend((pn[isnew] / (4.0 / 3.0 * math.pi * p.dt)).tolist())
        prev = keys
        liq.update(sys.beads.x, sys.beads.r, sys.box.lx, sys.box.ly, ti, tj)
    formed_shake, ruptured_shake = liq.formed, liq.ruptured
    t_shake = time.process_time() - t0
    sys.stop_wall()
    info, settled = settle(sys, p, cfg.settle_ke, cfg.max_settle_s / cfg.t_g_s, liquid=liq)
    t_all = time.process_time() - t0
    sw = np.asarray(sw)
    return {"n_formed_shake": formed_shake, "n_ruptured_shake": ruptured_shake,
            **final_statistics(sys, info, liq, cfg), "settled": bool(settled),
            "sweeps_mean": float(sw.mean()), "sweeps_max": int(sw.max()), "max_iter_hits": int(hit),
            "steps": int(sw.size), "opened_per_step": float(np.mean(opened)),
            "closed_per_step": float(np.mean(closed)),
            "new_touch_pn_median_mgdt": float(np.median(new_pn)) if new_pn else math.nan,
            "new_touch_frac_pn_below_1e-6_mgdt": float(np.mean(np.asarray(new_pn) < 1e-6)) if new_pn else math.nan,
            "new_touch_frac_pn_below_1e-3_mgdt": float(np.mean(np.asarray(new_pn) < 1e-3)) if new_pn else math.nan,
            "overlap_max": float(np.max(ov_max)), "overlap_mean": float(np.mean(ov_mean)),
            "residual_max_gdt": float(np.median(res_max)), "residual_mean_gdt": float(np.mean(res_mean)),
            "cpu_shake_s": t_shake, "cpu_s": t_all}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-beads", type=int, default=500)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--tols", type=float, nargs="+", default=[3e-3, 1e-3, 3e-4, 1e-4, 3e-5])
    ap.add_argument("--gap-tols", type=float, nargs="+", default=[0.0],
                    help="CDParams.gap_tol values (R0; 0: the L1 criterion alone), each with every --tols")
    ap.add_argument("--spc", type=int, nargs="+", default=[200], help="steps per cycle (each is a pour)")
    ap.add_argument("--cycles", type=int, default=2)
    ap.add_argument("--relax", type=float, default=1.0)
    ap.add_argument("--max-iter", type=int, default=20000)
    ap.add_argument("--pour-tol", type=float, default=1e-4)
    ap.add_argument("--cd", action="append", default=[], metavar="KEY=VALUE",
                    help="other CDParams field for the shaking (value parsed as JSON)")
    ap.add_argument("--out", default="")
    a = ap.parse_args()
    extra = {k: json.loads(v) for k, v in (s.split("=", 1) for s in a.cd)}
    rows = []
    for spc in a.spc:
        for seed in a.seeds:
            cfg = PrepareConfig(n_beads=a.n_beads, cycles=a.cycles, steps_per_cycle=spc, seed=seed)
            pp = CDParams(dt=cfg.dt, mu=cfg.mu, tol=a.pour_tol, max_iter=a.max_iter)
            sys0, info0, st0, t_pour = pour(cfg, pp)
            for tol, gap_tol in [(t, g) for g in a.gap_tols for t in a.tols]:
                p = CDParams(dt=cfg.dt, mu=cfg.mu, tol=tol, max_iter=a.max_iter, relax=a.relax, gap_tol=gap_tol,
                             **extra)
                row = {"n_beads": a.n_beads, "seed": seed, "spc": spc, "tol": tol, "gap_tol": gap_tol,
                       "relax": a.relax,
                       **extra, "poured_packing_fraction": st0["packing_fraction"], "cpu_pour_s": t_pour}
                row.update(shake_and_settle(sys0, info0, st0, cfg, p))
                print(json.dumps(row), flush=True)
                rows.append(row)
                if a.out:
                    write_bytes_atomic(a.out, json.dumps(rows, indent=1).encode())


if __name__ == "__main__":
    main()
