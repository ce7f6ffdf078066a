"""Per-stage communication costs on this machine: the inputs of the weak-scaling model (docs/mpi.md).

    mpiexec -n 2 python -m pendular.parallel.commbench [--doubles 1600 4800 14400] [--reps 2000]

Times, on 2 ranks, the two operations of an RKC stage: the halo exchange (Isend/Irecv of
``doubles`` float64 each way, as ``MPIBackend.exchange``) and the failure-flag reduction
(an 8-byte Allreduce MIN), plus the 64-double Allgatherv of the chunk partials. Prints one
JSON line on rank 0 (median and mean microseconds).
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def main(argv=None) -> int:
    from mpi4py import MPI

    ap = argparse.ArgumentParser(prog="python -m pendular.parallel.commbench")
    ap.add_argument("--doubles", type=int, nargs="+", default=[1600, 4800, 14400, 40000])
    ap.add_argument("--reps", type=int, default=2000)
    a = ap.parse_args(argv)
    comm = MPI.COMM_WORLD
    r, n = comm.Get_rank(), comm.Get_size()
    peer = 1 - r if n == 2 else None
    out = {"ranks": n, "library": MPI.Get_library_version().splitlines()[0]}

    def timeit(f):
        comm.Barrier()
        ts = np.empty(a.reps)
        for k in range(a.reps):
            t = time.perf_counter()
            f()
            ts[k] = time.perf_counter() - t
        return {"median_us": float(np.median(ts) * 1e6), "mean_us": float(ts.mean() * 1e6)}

    out["allreduce_8B"] = timeit(lambda: comm.allreduce(r, op=MPI.MIN))
    part = np.zeros(64 // n)
    allp = np.zeros(64)
    counts = [64 // n] * n
    out["allgatherv_64_doubles"] = timeit(lambda: comm.Allgatherv(part, [allp, counts]))
    if peer is not None:
        for m in a.doubles:
            s, rb = np.ones(m), np.empty(m)

            def ex():
                q = [comm.Irecv(rb, source=peer, tag=1), comm.Isend(s, dest=peer, tag=1)]
                MPI.Request.Waitall(q)
            out[f"halo_{m}_doubles"] = timeit(ex)
    if r == 0:
        json.dump(out, sys.stdout)
        sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
