"""How much of a second rank this machine can give: 1 against 2 concurrent processes.

Strong scaling 1 -> 2 ranks can only be as good as the machine's own scaling from one busy
core to two. Two probes, each a single-threaded process, are run alone and then two at a
time (started together, both timed over the same repetitions), in interleaved rounds:

- ``compute``: independent multiply-add chains on a few registers' worth of data (no memory
  traffic): the cores' own scaling (two real cores give 2x; two hyperthreads of one core or
  an oversubscribed VM less);
- ``stream``: the triad ``a = b + s c`` over arrays of ``--n`` doubles (default 648 000, the
  bridges of set-up B at L = 60; three arrays of 5.2 MB): the memory system's scaling for the
  same working set as one RKC stage's streams;
- ``roof`` (with ``--roof PATH``): the project's lattice roof probe
  (``roofline_lattice.py L``), run the same way.

The ratio ``aggregate rate of 2 processes / rate of 1`` is the ceiling of the 1 -> 2 rank
speed-up for work of that kind on this machine at this moment (``uptime`` is printed too:
on a shared machine other jobs take cores). Usage::

    NUMBA_NUM_THREADS=1 python -m pendular.parallel.ceiling --rounds 4 [--roof tools/roofline_lattice.py --L 60]

Prints one JSON object: per probe the rates of every round (1 process; 2 processes, summed)
and the medians and their ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import numpy as np

__all__ = ["compute_rate", "stream_rate", "main"]


def compute_rate(seconds: float = 2.0) -> float:
    """Multiply-adds per second of one thread on register-resident data (8 independent chains)."""
    from numba import njit

    @njit(cache=False, fastmath=False)
    def chains(n, x):
        a = x[:8].copy()
        for _ in range(n):
            for j in range(8):
                a[j] = a[j] * 0.9999999 + 1e-7
        return a.sum()

    x = np.ones(8)
    chains(10, x)
    reps, t = 1 << 16, 0.0
    while True:
        t0 = time.perf_counter()
        chains(reps, x)
        t = time.perf_counter() - t0
        if t >= seconds / 4:
            break
        reps *= 4
    n = max(1, int(reps * seconds / t))
    t0 = time.perf_counter()
    chains(n, x)
    return 8.0 * n / (time.perf_counter() - t0)


def stream_rate(n: int = 648_000, seconds: float = 2.0) -> float:
    """Triad elements a[i] = b[i] + s c[i] per second of one thread over arrays of n doubles."""
    from numba import njit

    @njit(cache=False)
    def triad(a, b, c, s, reps):
        for _ in range(reps):
            for i in range(a.shape[0]):
                a[i] = b[i] + s * c[i]
        return a[0]

    rng = np.random.default_rng(0)
    a, b, c = np.zeros(n), rng.random(n), rng.random(n)
    triad(a, b, c, 0.5, 1)
    t0 = time.perf_counter()
    triad(a, b, c, 0.5, 4)
    per = (time.perf_counter() - t0) / 4
    reps = max(1, int(seconds / max(per, 1e-9)))
    t0 = time.perf_counter()
    triad(a, b, c, 0.5, reps)
    return n * reps / (time.perf_counter() - t0)


def _child(argv) -> int:
    kind, arg = argv[0], argv[1:]
    if kind == "compute":
        r = compute_rate(float(arg[0]))
    else:
        r = stream_rate(int(arg[1]), float(arg[0]))
    print(json.dumps({"rate": r}))
    return 0


def _launch(cmd, k):
    """Start k copies of cmd together; the sum of their rates (each prints JSON or 'bridge-steps/s=')."""
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
             for _ in range(k)]
    tot = 0.0
    for p in procs:
        out, err = p.communicate()
        if p.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed: {err[-500:]}")
        line = out.strip().splitlines()[-1]
        if line.startswith("{"):
            tot += float(json.loads(line)["rate"])
        else:       # the roof probe's "... bridge-steps/s=1.23e+08 ..."
            tot += float(line.split("bridge-steps/s=")[1].split()[0])
    return tot


def main(argv=None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    if argv and argv[0] == "--child":
        return _child(argv[1:])
    ap = argparse.ArgumentParser(prog="python -m pendular.parallel.ceiling", description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=2.0, help="timed seconds per probe run")
    ap.add_argument("--n", type=int, default=648_000, help="stream probe array length (doubles)")
    ap.add_argument("--roof", default="", help="path of roofline_lattice.py (optional)")
    ap.add_argument("--L", type=int, default=60, help="lattice size for the roof probe")
    args = ap.parse_args(argv)
    me = [sys.executable, "-m", "pendular.parallel.ceiling", "--child"]
    probes = {"compute": me + ["compute", str(args.seconds)],
              "stream": me + ["stream", str(args.seconds), str(args.n)]}
    if args.roof:
        probes["roof"] = [sys.executable, args.roof, str(args.L)]
    res = {k: {"one": [], "two": []} for k in probes}
    res["uptime"] = []
    for _ in range(int(args.rounds)):
        res["uptime"].append(os.getloadavg()[0])
        for k, cmd in probes.items():      # interleaved: 1, 2, 1, 2 ... per probe and round
            res[k]["one"].append(_launch(cmd, 1))
            res[k]["two"].append(_launch(cmd, 2))
    for k in probes:
        m1, m2 = statistics.median(res[k]["one"]), statistics.median(res[k]["two"])
        res[k].update({"median_one": m1, "median_two": m2, "ratio": m2 / m1})
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
