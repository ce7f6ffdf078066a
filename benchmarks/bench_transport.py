"""Transport engine benchmarks (figures, not tests).

    python benchmarks/bench_transport.py [--L 100] [--tts-L 50] [--tts-wall 300] [--threads N]
                                         [--integrators rkc,euler] [--reference] [--rkc2-only]
    python benchmarks/bench_transport.py --tile-packing DUMP NX NY OUT.csv

The second form writes a big packing for ``pendular bench --packing``: the
(x, y)-periodic packing DUMP (e.g. tests/data/liggghts_pour.dump) repeated NX x NY
times side by side (13 x 13 of the test pour: 371,800 beads, 1.07e6 bridges;
each bridge its own xi, the contacts at S = 0).

Prints: bridge-steps per second of one full flux evaluation (hysteresis trial
with table lookups + bead sums + fused RKC stage) on the L^3 lattice, bytes per
bridge (state + network + integrator work arrays), kernel load/compile time,
and time to solution of set-up B to t = 1 at --tts-L for each integrator (runs
longer than --tts-wall seconds stop early and are extrapolated from their steps),
and an estimate for L = 200. The throughput is measured with the S = 0 fast trial path
(``bridge/fastpath.py``) and, for comparison, with the general path (``--reference`` also
runs the time to solution on the general path). The same figures: ``pendular.transport.bench``.

Beside each figure it prints the memory-roof probe measured in the same run (the trivial-pressure
lattice stage of ``../shared/tools/roofline_lattice.py`` next to the repository, or the script named by
``PENDULAR_ROOF_PROBE``), as ``roof_bridge_steps_per_s`` and the ratio ``fraction_of_roof``; a time to
solution also in roof-step times (wall x roof / bridges). Without the probe those keys are absent and
a line says so. ``--rkc2-only`` also runs the "rkc" time to solution without RKC2's first-order
landing steps (``RKC2.ORDER1_STAGES = 0``: the scheme before session 8's change) as ``tts_rkc2_only``,
the two interleaved in the same sitting, with their flux evaluations.
"""

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

from pendular.bridge.tables import get_table
from pendular.transport import bench, time_to_solution


def roof_probe_path():
    """The roof probe script: $PENDULAR_ROOF_PROBE, else ../shared/tools/roofline_lattice.py."""
    env = os.environ.get("PENDULAR_ROOF_PROBE")
    p = Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared" / "tools" / "roofline_lattice.py"
    return p if p.is_file() else None


def roof(L, threads=None):
    """Bridge-steps/s of the roof probe at L (same thread count), or None without the probe."""
    p = roof_probe_path()
    if p is None:
        return None
    env = dict(os.environ)
    if threads is not None:
        env["NUMBA_NUM_THREADS"] = str(threads)
    out = subprocess.run([sys.executable, str(p), str(L)], capture_output=True, text=True, env=env,
                         timeout=900)
    m = re.search(r"bridge-steps/s=([0-9.eE+-]+)", out.stdout)
    return float(m.group(1)) if m else None


def with_roof(r, L, threads):
    """r with the roof probe of the same sitting and the ratio to it (in place)."""
    rf = roof(L, threads)
    if rf is None:
        print("roof probe not found (set PENDULAR_ROOF_PROBE): figures without their roof ratio",
              file=sys.stderr)
        return r
    r["roof_bridge_steps_per_s"] = rf
    if "bridge_steps_per_s" in r:
        r["fraction_of_roof"] = r["bridge_steps_per_s"] / rf
    return r


def tile_packing(src, nx, ny, out):
    """Write the packing ``src`` repeated nx x ny times along its periodic x, y axes (CSV, R0)."""
    import numpy as np

    from pendular.io.packings import Packing, read_packing, write_csv

    pk = read_packing(src)
    if not (pk.periodic[0] and pk.periodic[1]):
        raise SystemExit(f"{src}: x and y must be periodic to tile it")
    shifts = np.array([(i * pk.box[0], j * pk.box[1], 0.0) for i in range(nx) for j in range(ny)])
    centres = (pk.centres[None, :, :] + shifts[:, None, :]).reshape(-1, 3)
    radii = np.tile(pk.radii, nx * ny)
    box = np.array([nx * pk.box[0], ny * pk.box[1], pk.box[2]])
    write_csv(Packing(centres, radii, box, pk.periodic), out)
    return radii.size


def main():
    import sys

    if len(sys.argv) == 6 and sys.argv[1] == "--tile-packing":
        n = tile_packing(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5])
        print(f"wrote {sys.argv[5]}: {n} beads")
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("--L", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tts-L", type=int, default=50)
    ap.add_argument("--tts-wall", type=float, default=300.0)
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument("--skip-tts", action="store_true")
    ap.add_argument("--integrators", default="rkc,euler")
    ap.add_argument("--reference", action="store_true",
                    help="time to solution also on the general (non-fast) trial path")
    ap.add_argument("--rkc2-only", action="store_true",
                    help="also time rkc without its first-order landing steps (RKC2.ORDER1_STAGES = 0)")
    a = ap.parse_args()
    tab = get_table(progress=False)
    out = {}
    for fast in (True, False):   # the machine is shared: compare within one process
        key = "throughput" if fast else "throughput_general_path"
        out[key] = with_roof(bench(a.L, repeats=a.repeats, table=tab, threads=a.threads, fast_path=fast),
                             a.L, a.threads)
        print(json.dumps(out[key], indent=1), flush=True)
    if not a.skip_tts:
        for fast in (True, False) if a.reference else (True,):
            names = a.integrators.split(",")
            if a.rkc2_only and "rkc" in names:
                names.insert(names.index("rkc") + 1, "rkc2_only")
            for name in names:
                from pendular.transport.integrators import RKC2

                kept = RKC2.ORDER1_STAGES
                if name == "rkc2_only":
                    RKC2.ORDER1_STAGES = 0
                t0 = time.perf_counter()
                try:
                    r = time_to_solution(a.tts_L, integrator="rkc" if name == "rkc2_only" else name, table=tab,
                                         wall_limit=a.tts_wall, fast_path=fast)
                finally:
                    RKC2.ORDER1_STAGES = kept
                r["measured_wall_s"] = time.perf_counter() - t0
                rf = roof(a.tts_L, a.threads)
                if rf is not None and r.get("n_bridges"):
                    r["roof_bridge_steps_per_s"] = rf
                    r["roof_step_times"] = r["measured_wall_s"] * rf / r["n_bridges"]
                out[f"tts_{name}" + ("" if fast else "_general_path")] = r
                print(json.dumps(r, indent=1), flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
