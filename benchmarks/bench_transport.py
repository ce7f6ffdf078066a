"""Transport engine benchmarks (figures, not tests).

    python benchmarks/bench_transport.py [--L 100] [--tts-L 50] [--tts-wall 300] [--threads N]
                                         [--integrators rkc,euler] [--reference]

Prints: bridge-steps per second of one full flux evaluation (hysteresis trial
with table lookups + bead sums + fused RKC stage) on the L^3 lattice, bytes per
bridge (state + network + integrator work arrays), kernel load/compile time,
and time to solution of set-up B to t = 1 at --tts-L for each integrator (runs
longer than --tts-wall seconds stop early and are extrapolated from their steps),
and an estimate for L = 200. The throughput is measured with the S = 0 fast trial path
(``bridge/fastpath.py``) and, for comparison, with the general path (``--reference`` also
runs the time to solution on the general path). The same figures: ``pendular.transport.bench``.
"""

import argparse
import json
import time

from pendular.bridge.tables import get_table
from pendular.transport import bench, time_to_solution


def main():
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
    a = ap.parse_args()
    tab = get_table(progress=False)
    out = {}
    for fast in (True, False):   # the machine is shared: compare within one process
        key = "throughput" if fast else "throughput_general_path"
        out[key] = bench(a.L, repeats=a.repeats, table=tab, threads=a.threads, fast_path=fast)
        print(json.dumps(out[key], indent=1), flush=True)
    if not a.skip_tts:
        for fast in (True, False) if a.reference else (True,):
            for name in a.integrators.split(","):
                t0 = time.perf_counter()
                r = time_to_solution(a.tts_L, integrator=name, table=tab, wall_limit=a.tts_wall,
                                     fast_path=fast)
                r["measured_wall_s"] = time.perf_counter() - t0
                out[f"tts_{name}" + ("" if fast else "_general_path")] = r
                print(json.dumps(r, indent=1), flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
