"""Cost of a trajectory run per frame: reading, neighbour search, events (formation, rupture, rebuild), flow.

Generates a sheared simple cubic lattice (tests/data/make_sheared_trajectory.py) of N^2 (N - 1) beads
as one dump file per frame, runs :class:`pendular.simulation.trajectory.TrajectoryRun` on it and
prints one JSON object: sizes, total wall, the per-frame-interval medians and means of each part,
event counts, the largest volume drift and the peak resident memory.

    python benchmarks/bench_trajectory.py --side 47 --frames 100          # 1.0e5 beads
    python benchmarks/bench_trajectory.py --side 12 --frames 20 --T0 1000  # quick
    python benchmarks/bench_trajectory.py --side 47 --frames 100 --no-flow # all but the engine

``--dt`` / ``--T0`` set the model time per frame (steps_per_frame dt / T0 = 1000 dt / T0): the flow's
cost grows with it (the integrator's steps), the other parts do not.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import resource
import sys
import tempfile
import time
import types
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _generator():
    spec = importlib.util.spec_from_file_location("make_sheared_trajectory",
                                                  ROOT / "tests" / "data" / "make_sheared_trajectory.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--side", type=int, default=47, help="lattice side N (N x N x (N-1) beads)")
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--gamma", type=float, default=None, help="total shear strain [default 0.1 per frame]")
    ap.add_argument("--dt", type=float, default=1e-3, help="seconds per TIMESTEP unit (1000 per frame)")
    ap.add_argument("--T0", type=float, default=100.0, help="T0 [s]")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--no-flow", action="store_true",
                    help="events only, no transport between frames (times everything but the engine)")
    ap.add_argument("--dir", default=None, help="where to write the dumps (default: a temporary directory)")
    ap.add_argument("--keep", default=None,
                    help="a directory to write the dumps to once and reuse them from (same side, frames, gamma)")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="time the parts by wall clock, or by this process's CPU time (cpu: the cost of a "
                         "1-thread run on a box shared with other work)")
    a = ap.parse_args()
    from pendular import Hysteresis, load_table
    from pendular.io.trajectory import read_trajectory
    from pendular.simulation import trajectory as trajectory_module
    from pendular.simulation.trajectory import TrajectoryRun

    if a.clock == "cpu":    # the module's per-part timers read this process's CPU time instead of the wall clock
        trajectory_module.time = types.SimpleNamespace(perf_counter=time.process_time, strftime=time.strftime,
                                                       gmtime=time.gmtime)

    gen = _generator()
    gamma = 0.1 * (a.frames - 1) if a.gamma is None else a.gamma
    with tempfile.TemporaryDirectory(dir=a.dir) as tmp:
        w = time.perf_counter()
        where = Path(tmp) if a.keep is None else Path(a.keep)
        name = f"shear{a.side}_{a.frames}_{gamma:g}"
        files = [where / f"{name}.{1000 * k}" for k in range(a.frames)]
        if a.keep is None or not all(f.is_file() for f in files):
            where.mkdir(parents=True, exist_ok=True)
            files = gen.write_sheared_trajectory(where / name, a.side, a.side, a.side - 1, n_frames=a.frames,
                                                 gamma=gamma, per_frame_files=True)
        t_write = time.perf_counter() - w
        table = load_table(progress=False)
        w = time.perf_counter()
        traj = read_trajectory(files)
        t_index = time.perf_counter() - w
        run = TrajectoryRun(traj, Hysteresis.from_degrees(7, 32), dt=a.dt, T0=a.T0, table=table)
        res = run.run(threads=a.threads, flow=not a.no_flow)
    ds = res.dataset
    parts = {}
    for k in ("time_read_s", "time_neighbours_s", "time_events_s", "time_flow_s"):
        v = ds[k].values[1:]
        parts[k.replace("time_", "").replace("_s", "")] = {"median_s": float(np.median(v)), "mean_s": float(v.mean()),
                                                           "total_s": float(v.sum())}
    out = {"flow": not a.no_flow, "n_beads": int(traj.n_beads), "n_frames": int(traj.n_frames), "gamma": gamma,
           "model_time_per_frame_T0": 1000 * a.dt / a.T0, "n_bridges_first": int(ds["n_bridges"].values[0]),
           "n_bridges_last": int(ds["n_bridges"].values[-1]), "n_formed": int(ds["n_formed"].sum()),
           "n_ruptured": int(ds["n_ruptured"].sum()), "max_abs_volume_drift": float(np.abs(ds["volume_drift"]).max()),
           "clock": a.clock, "wall_s": float(ds.attrs["wall_s"]), "write_dumps_s": t_write, "index_s": t_index,
           "per_frame_total_median_s": float(sum(p["median_s"] for p in parts.values())),
           "extrapolated_100_frames_min": 99 * float(sum(p["mean_s"] for p in parts.values())) / 60.0,
           "per_frame": parts, "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
           "load_avg": os.getloadavg()[0], "python": sys.version.split()[0]}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
