"""Benchmark of the exact bridge solver: first-call (compile or cache load) time, cold and
warm sliding solves per second, pinned solves and rupture gaps per second.

Run:  python benchmarks/bench_solver.py [--n 2000]
Prints figures only (not a test).  The first-call time is the numba compile time when the
on-disk cache is cold (e.g. after a code change) and the cache-load time otherwise.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np


def main(n: int = 2000, seed: int = 0) -> None:
    t0 = time.perf_counter()
    from pendular.bridge import profile as pr
    t_import = time.perf_counter() - t0

    first = {}
    for name, call in [("sliding_nb (cold signature)", lambda: pr.sliding_nb(1e-3, 0.01, 0.3)),
                       ("sliding_nb (warm signature)", lambda: pr.sliding_nb(1e-3, 0.01, 0.3, 0.15, -50.0)),
                       ("pinned_nb", lambda: pr.pinned_nb(1e-3, 0.01, 0.17)),
                       ("rupture_nb", lambda: pr.rupture_nb(1e-3, 0.3))]:
        t = time.perf_counter()
        call()
        first[name] = time.perf_counter() - t
    print(f"import pendular.bridge.profile: {t_import * 1e3:.1f} ms")
    for k, v in first.items():
        print(f"first call {k:30s}: {v:8.3f} s  (numba compile, or cache load if cached)")

    rng = np.random.default_rng(seed)
    V = 10.0 ** rng.uniform(-10, -0.5, n)
    th = np.radians(rng.uniform(0, 80, n))
    # rupture gaps
    t = time.perf_counter()
    S_star = np.array([pr.rupture_nb(V[i], th[i])[7] for i in range(n)])
    t_rup = time.perf_counter() - t
    q = rng.uniform(0, 0.95, n)
    S = S_star * (1 - (1 - q) ** 2)
    # cold sliding solves at S = 0 and at random gaps below rupture
    for label, gaps in (("S = 0", np.zeros(n)), ("0 <= S < S*", S)):
        t = time.perf_counter()
        fails = 0
        for i in range(n):
            fails += pr.sliding_nb(V[i], gaps[i], th[i])[0] != 0
        dt = time.perf_counter() - t
        print(f"cold sliding solves, {label:12s}: {n / dt:9.0f} /s  ({dt / n * 1e6:7.1f} us each, {fails} failures)")
    # warm: lines in ln V at fixed (S, theta), as a table builder does
    nl, nv = max(1, n // 100), 100
    t = time.perf_counter()
    fails = 0
    for j in range(nl):
        theta = math.radians(rng.uniform(0, 80))
        Vs = np.logspace(-10, -0.5, nv)
        r0, Pg = -1.0, 0.0
        for Vk in Vs:
            o = pr.sliding_nb(Vk, 0.0, theta, r0, Pg)
            fails += o[0] != 0
            r0, Pg = o[4], o[1]
    dt = time.perf_counter() - t
    print(f"warm sliding solves along ln V : {nl * nv / dt:9.0f} /s  ({dt / (nl * nv) * 1e6:7.1f} us each, {fails} failures)")
    # pinned: the filling angle of the sliding bridge at theta + 10 deg, so that a pinned
    # bridge with theta in the domain exists
    betas = np.array([pr.sliding_nb(V[i], S[i], min(th[i] + 0.17, 1.5))[2] for i in range(n)])
    t = time.perf_counter()
    fails = 0
    for i in range(n):
        fails += pr.pinned_nb(V[i], S[i], betas[i])[0] != 0
    dt = time.perf_counter() - t
    print(f"cold pinned solves, 0 <= S < S*: {n / dt:9.0f} /s  ({dt / n * 1e6:7.1f} us each, {fails} failures)")
    print(f"rupture gaps                   : {n / t_rup:9.0f} /s  ({t_rup / n * 1e3:7.2f} ms each)")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000)
    args = ap.parse_args()
    main(args.n)
