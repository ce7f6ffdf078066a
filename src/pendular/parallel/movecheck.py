"""Moving gaps on MPI ranks against the serial run: ``mpiexec -n N python -m pendular.parallel.movecheck``.

The problem: the beads of a packing file (a CSV, a LAMMPS / LIGGGHTS dump: its first frame)
with a bridge at every pair within ``--bridge-gap``, initial volumes from an exponential draw
(``--seed``), and gaps that move linearly (``Simulation.move_gaps``) to S_end by ``--t-gaps``:
a random ``--grow-fraction`` of the bridges (seed ``--seed``) opens by ``--grow`` R0, the rest
closes by ``--shrink`` R0 (not below contact). The run goes on to ``--t-end`` (static gaps
after ``--t-gaps``). Every rank runs it on the ranks (``parallel.launch.Ranks``); rank 0 then
runs it serially and prints one JSON line: the counters of both runs and whether the final
state, the liquid (alive flags, films), ``gap_ruptures`` and every results variable are bit
for bit the serial ones, with the ruptures whose liquid crossed a rank boundary
(``mpi_ruptured_across_ranks``). Lengths R0, volumes R0^3, time T0.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

__all__ = ["moving_run", "compare", "main"]


def moving_run(net, S_end, t_gaps: float, t_end: float, *, comm=None, table=None, seed: int = 1,
               mean_volume: float = 0.02, model: str = "network", integrator: str = "rkc",
               rupture: str = "exact", n_times: int = 8, theta_deg=(7.0, 32.0), ranks_first: bool = True):
    """(Simulation, Results) of the moving-gap run on ``net`` (serial with comm None, else on its ranks).

    ranks_first: attach the ranks before ``move_gaps`` (the run decomposes the moved network
    again), else after it.
    """
    from pendular import ExponentialVolumes, Hysteresis, OutputGrid, Simulation
    from pendular.parallel.launch import Ranks

    sim = Simulation(net, Hysteresis.from_degrees(*theta_deg), volumes=ExponentialVolumes(mean=mean_volume, seed=seed),
                     model=model, integrator=integrator, table=table, rupture=rupture, progress_table=False)
    if comm is not None and ranks_first:
        sim.ranks = Ranks(comm, sim._net, model)
    sim.move_gaps(S_end, t_gaps)
    if comm is not None and not ranks_first:
        sim.ranks = Ranks(comm, sim._net, model)
    res = sim.run(t_end, output=OutputGrid(n_times=n_times), progress=False)
    return sim, res


def compare(a, ra, b, rb) -> dict:
    """Whether simulation ``a`` (results ``ra``) equals ``b`` (``rb``) bit for bit, item by item."""
    def same(x, y):
        x, y = np.asarray(x), np.asarray(y)
        return bool(x.shape == y.shape and x.dtype == y.dtype and np.array_equal(x, y, equal_nan=x.dtype.kind == "f"))

    out = {f"bitwise_{k}": same(getattr(a.state, k), getattr(b.state, k)) for k in ("V", "beta", "theta", "P", "mode")}
    out["bitwise_alive"] = same(a.liquid.alive if a.liquid.alive is not None else [],
                                b.liquid.alive if b.liquid.alive is not None else [])
    out["bitwise_film"] = same(a.liquid.film, b.liquid.film)
    out["same_gap_ruptures"] = a.gap_ruptures == b.gap_ruptures
    out["bitwise_S"] = same(a.S, b.S)
    da, db = ra.dataset, rb.dataset
    out["same_variables"] = set(da.data_vars) == set(db.data_vars)
    out["bitwise_results"] = [v for v in db.data_vars if v not in da or not same(da[v].values, db[v].values)] == []
    keys = ("n_steps", "n_rejected", "rhs_evaluations", "trial_evaluations", "n_ruptured_run", "n_bridges_final")
    out["same_counters"] = all(ra.stats[k] == rb.stats[k] for k in keys)
    return out


def _setup(args):
    import pendular

    pk = pendular.read_packing(args.file)
    net = pendular.network_from_packing(pk, bridge_gap=args.bridge_gap)
    rng = np.random.default_rng(args.seed)
    S = np.asarray(np.broadcast_to(np.asarray(net.S, np.float64), (net.n_bridges,)))
    grow = rng.random(net.n_bridges) < args.grow_fraction
    S_end = np.where(grow, S + args.grow, np.maximum(S - args.shrink, 0.0))
    return net, S_end


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pendular.parallel.movecheck", description=__doc__.split("\n")[0])
    ap.add_argument("file", help="a packing (CSV or dump: its first frame)")
    ap.add_argument("--bridge-gap", type=float, default=0.05)
    ap.add_argument("--grow", type=float, default=0.3)
    ap.add_argument("--shrink", type=float, default=0.02)
    ap.add_argument("--grow-fraction", type=float, default=0.3)
    ap.add_argument("--t-gaps", type=float, default=0.02)
    ap.add_argument("--t-end", type=float, default=0.04)
    ap.add_argument("--n-times", type=int, default=8)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--model", choices=("network", "meanfield"), default="network")
    ap.add_argument("--integrator", choices=("rkc", "euler"), default="rkc")
    ap.add_argument("--rupture", choices=("exact", "willett"), default="exact")
    ap.add_argument("--ranks-after", action="store_true", help="attach the ranks after move_gaps")
    args = ap.parse_args(argv)
    from mpi4py import MPI

    from pendular.bridge.tables import get_table
    from pendular.errors import PendularError, check_range

    comm = MPI.COMM_WORLD
    try:
        for name in ("grow", "shrink"):
            check_range(name, getattr(args, name), 0.0, math.inf, hi_open=True, unit="R0")
        check_range("grow_fraction", args.grow_fraction, 0.0, 1.0)
        net, S_end = _setup(args)
    except PendularError as exc:
        if comm.Get_rank() == 0:
            print(f"error: {exc}", file=sys.stderr)
        return 2
    tab = get_table(progress=False)
    kw = dict(table=tab, seed=args.seed, model=args.model, integrator=args.integrator, rupture=args.rupture,
              n_times=args.n_times)
    sim, res = moving_run(net, S_end, args.t_gaps, args.t_end, comm=comm, ranks_first=not args.ranks_after, **kw)
    if comm.Get_rank() != 0:
        return 0
    ser, rser = moving_run(net, S_end, args.t_gaps, args.t_end, **kw)
    rep = {"ranks": comm.Get_size(), "n_bridges": int(net.n_bridges),
           "n_growing": int(np.count_nonzero(S_end > np.asarray(np.broadcast_to(net.S, S_end.shape)))),
           "n_gap_ruptures": len(ser.gap_ruptures), "n_ruptured_run": int(rser.stats["n_ruptured_run"]),
           "n_steps": int(res.stats["n_steps"]), "serial_n_steps": int(rser.stats["n_steps"]),
           "rhs_evaluations": int(res.stats["rhs_evaluations"]),
           "serial_rhs_evaluations": int(rser.stats["rhs_evaluations"]),
           "volume_drift": float(res.stats["volume_drift"]),
           "mpi_ruptured_across_ranks": int(sim.attrs.get("mpi_ruptured_across_ranks", 0))}
    rep.update(compare(sim, res, ser, rser))
    json.dump(rep, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
