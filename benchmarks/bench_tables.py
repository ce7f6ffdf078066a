"""Benchmark of the bridge tables: compile, build/load, and lookups for 1e7 bridges.

    python benchmarks/bench_tables.py [--preset default] [--n 10000000] [--fake]
    python benchmarks/bench_tables.py --convergence 32x12x12,64x24x24 [--n-check 1000]

Prints the first-call (compile or cache-load) time of the kernels, the table
build time (when not cached) and load time, and evaluations per second for
S = 0 and general S (P and beta: ``sliding_lookup_many``; P only: ``sliding_P_many``).
For single-core figures run it as ``NUMBA_NUM_THREADS=1 taskset -c 1 python ...``. ``--fake`` uses a small analytic stand-in table (no solver
needed) so the lookup speed can be measured on its own. Timings depend on the
load of the machine (the development box had 2 shared cores).
"""

import argparse
import math
import os
import time

import numpy as np


def _fake_table():
    from pendular.bridge import tables as T

    spec = T.TableSpec(nx=64, nq=24, ntheta=24, s_refine=1)
    x, q, t = T._axes(spec)
    X, Q, TH = np.meshgrid(x, q, t, indexing="ij")
    p = -np.cos(TH) * math.sqrt(2 * math.pi) * (1 + 0.3 * np.exp(X / 4)) * (1 + 0.1 * Q)
    c = 0.5 - 0.3 * np.sin(TH) - Q
    s = (1 + 0.5 * t)[None, :] * (1 + 0.2 * np.exp(x / 3))[:, None]
    return T._assemble(spec, p, c, s, build_time_s=0.0)


def _baseline(n):
    """Time a trivial prange loop (one log, one sqrt per element): a yardstick for machine load."""
    import numba

    @numba.njit(parallel=True)
    def trivial(v, out):
        for i in numba.prange(v.shape[0]):
            out[i] = math.log(v[i]) + math.sqrt(v[i])

    v = np.random.default_rng(1).uniform(0.1, 1.0, n)
    out = np.empty(n)
    trivial(v[:10], out[:10])
    t0 = time.perf_counter()
    trivial(v, out)
    print(f"{'baseline (log+sqrt prange loop)':37s} {time.perf_counter() - t0:8.3f} s for {n:.0e}")


def convergence(grids, n_check, theta_split):
    """Build tables on the grids "NXxNQxNT,..." and print their measured errors by region."""
    from pendular.bridge import tables as T

    solver = T._default_solver()
    for g in grids.split(","):
        nx, nq, nt = (int(v) for v in g.split("x"))
        spec = T.TableSpec(nx=nx, nq=nq, ntheta=nt, n_check=n_check)
        t0 = time.perf_counter()
        tab = T.build_table(spec, progress=False, solver=solver)
        dt = time.perf_counter() - t0
        pts = T.sample_points(tab, n_check, spec.seed + 1, spec.check_theta_max, solver)
        V, S, th = pts["V"], pts["S"], pts["theta"]
        P, beta, _ = T.sliding_lookup_many(tab, V, S, th)
        eP = np.abs(P - pts["P"]) / np.maximum(np.abs(pts["P"]), 1 / T.pscale(V, S))
        eb = np.abs(beta / pts["beta"] - 1)
        lo = th <= math.radians(theta_split)
        print(f"{g:>12s} build {dt:6.1f} s | stored: P {tab.err_P_max:.2e} (S=0 {tab.err_P0_max:.2e}) "
              f"beta {tab.err_beta_max:.2e} theta {tab.err_theta_max:.2e} rad S* {tab.err_Sstar_max:.2e} | "
              f"fresh theta<={theta_split:g}deg: P {eP[lo].max():.2e} beta {eb[lo].max():.2e}; "
              f"above: P {eP[~lo].max():.2e} beta {eb[~lo].max():.2e}", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="default")
    ap.add_argument("--n", type=int, default=10_000_000)
    ap.add_argument("--fake", action="store_true", help="analytic stand-in table (no solver)")
    ap.add_argument("--convergence", metavar="GRIDS", help='build grids "64x24x24,96x36x36" and print errors')
    ap.add_argument("--n-check", type=int, default=1000)
    ap.add_argument("--theta-split", type=float, default=70.0, help="deg; errors reported below/above")
    args = ap.parse_args()
    if args.convergence:
        convergence(args.convergence, args.n_check, args.theta_split)
        return

    t0 = time.perf_counter()
    from pendular.bridge import tables as T
    print(f"import                {time.perf_counter() - t0:8.3f} s")

    if args.fake:
        tab = _fake_table()
    else:
        spec = T.PRESETS[args.preset]
        from pendular.bridge.tables import _default_solver
        path = T.cache_path(spec, _default_solver().version)
        cached = path.exists()
        t0 = time.perf_counter()
        tab = T.get_table(spec)
        what = "load (cached)" if cached else "build + save"
        print(f"table {what:15s} {time.perf_counter() - t0:8.3f} s   ({path})")
        if cached:
            print(f"  (build time stored: {tab.build_time_s:.1f} s)")
        info = T.table_info(tab)
        print("  errors:", {k: (f"{v:.2e}" if isinstance(v, float) else v) for k, v in info["errors"].items()})

    n = args.n
    _baseline(n)
    rng = np.random.default_rng(0)
    V = np.exp(rng.uniform(tab.x0, tab.x_max, n))
    th = rng.uniform(tab.t0, min(tab.t_max, math.radians(80)), n)
    S0 = np.zeros(n)
    sstar, _ = T.rupture_lookup_many(tab, V[:10], th[:10])  # compile/load rupture kernel
    P = np.empty(n)

    for name, fn, argv in [
        ("sliding_P_s0_many", T.sliding_P_s0_many, (tab, V, th, P)),
        ("sliding_lookup_many S=0", T.sliding_lookup_many, (tab, V, S0, th)),
    ]:
        t0 = time.perf_counter()
        fn(*(a[:10] if isinstance(a, np.ndarray) else a for a in argv))
        print(f"first call {name:26s} {time.perf_counter() - t0:8.3f} s  (compile, or load from numba cache)")
        t0 = time.perf_counter()
        fn(*argv)
        dt = time.perf_counter() - t0
        print(f"{name:37s} {dt:8.3f} s for {n:.0e}  -> {n / dt:.3g} /s")

    # General S uniform in [0, S*). Points in the exact band around the branch crossing
    # theta_c(V) (about 2 % of this sample) go to the exact solver, ~0.1 ms each: the
    # interpolating kernels are timed on the rest, the band separately.
    bare = tab._replace(band_lo=np.zeros(0), band_hi=np.zeros(0), r_exact=2.0)
    sstar, _ = T.rupture_lookup_many(bare, V, th)
    S = sstar * rng.uniform(0, 1, n)
    exact = T._needs_exact_np(tab, np.log(V), S, th)
    print(f"points in the exact band: {exact.mean() * 100:.2f} %")
    Vo, So, tho = (np.ascontiguousarray(a[~exact]) for a in (V, S, th))
    no = Vo.size
    Po = np.empty(no)
    for name, fn, argv in [
        ("sliding_lookup_many general S", T.sliding_lookup_many, (tab, Vo, So, tho)),
        ("sliding_P_many general S", T.sliding_P_many, (tab, Vo, So, tho, Po)),
        ("sliding_dPdV_many general S", T.sliding_dPdV_many, (tab, Vo, So, tho)),
    ]:
        t0 = time.perf_counter()
        fn(*(a[:10] if isinstance(a, np.ndarray) else a for a in argv))
        print(f"first call {name:26s} {time.perf_counter() - t0:8.3f} s")
        t0 = time.perf_counter()
        fn(*argv)
        dt = time.perf_counter() - t0
        print(f"{name:37s} {dt:8.3f} s for {no:.2e} (outside the band) -> {no / dt:.3g} /s")
    nb = min(int(exact.sum()), 2000)
    if nb:
        Vb, Sb, thb = (np.ascontiguousarray(a[exact][:nb]) for a in (V, S, th))
        t0 = time.perf_counter()
        T.sliding_lookup_many(tab, Vb, Sb, thb)
        dt = time.perf_counter() - t0
        print(f"{'sliding_lookup_many, band (exact)':37s} {dt:8.3f} s for {nb}  -> {dt / nb * 1e3:.3f} ms per point")
        t0 = time.perf_counter()
        T.sliding_P_many(bare, V, S, th, P)
        dt = time.perf_counter() - t0
        print(f"{'sliding_P_many, all, band off':37s} {dt:8.3f} s for {n:.0e}  -> {n / dt:.3g} /s")

    m = min(no, 1_000_000)
    _, beta, _ = T.sliding_lookup_many(tab, Vo[:m], So[:m], tho[:m])
    T.pinned_lookup_many(tab, Vo[:10], So[:10], beta[:10], tho[:10])
    t0 = time.perf_counter()
    T.pinned_lookup_many(tab, Vo[:m], So[:m], beta[:m], tho[:m] + 0.05)
    dt = time.perf_counter() - t0
    print(f"{'pinned_lookup_many general S':37s} {dt:8.3f} s for {m:.0e}  -> {m / dt:.3g} /s")
    print(f"threads: NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', 'default')}")


if __name__ == "__main__":
    main()
