"""Throughput and memory of the transport engine on set-up B lattices (``pendular bench``)."""

from __future__ import annotations

import math
import time

import numpy as np

from pendular.errors import check_range

__all__ = ["bench", "bench_packing", "time_to_solution"]


def _work_bytes(net, integrator):
    n = net.n_bridges
    per = {"euler": 1, "rkc": 3}.get(integrator, 3)  # float64 work arrays per bridge
    return per * 8 * n + 8 * net.n_beads


def bench(L=100, *, repeats=5, integrator="rkc", table=None, theta_r_deg=7.0, theta_a_deg=32.0,
          mean_volume=0.02, seed=1, backend="numba", threads=None, fast_path=True,
          roof=True) -> dict:
    """Bridge-steps per second of one full flux evaluation on the L^3 lattice, and bytes per bridge.

    One flux evaluation = bead sums + the RKC stage update + the hysteresis trial of
    every bridge at the new stage volumes (table lookups; the pinned inversion),
    i.e. what a stage of the integrator costs (on the implicit lattice with the
    fast path, the last two are one fused pass). The state is first relaxed by one RKC step
    from the paper's initial condition so that the mix of modes is realistic.
    Returned keys: L, n_bridges, bridge_steps_per_s, seconds_per_evaluation,
    transport_only_bridge_steps_per_s (bead sums + flux without the trial),
    bytes_per_bridge (state + network + integrator work arrays), state_bytes_per_bridge,
    compile_s (first call, from the numba cache if warm), setup_s, threads, fast_path (whether
    the S = 0 fast trial of ``bridge.fastpath`` ran; ``fast_path=False`` forces the general path).
    With ``roof`` (and the numba backend), also roof_bridge_steps_per_s: the memory-roof probe
    (``transport._roof.roof_step``, the kernels of the project's ``roofline_lattice.py``: P =
    -sqrt(2 pi / V), bead sums, an Euler update; same threads) on the same lattice, timed in
    the same rounds as the stage (stage, probe, stage, probe, ...), and ratio_to_roof =
    bridge_steps_per_s / roof_bridge_steps_per_s (medians of the rounds). The probe holds
    its own V, P (n,) and bead sums while it runs (not counted in bytes_per_bridge).
    """
    from pendular.network import cubic_lattice

    check_range("L", L, 3, 2000)
    t0 = time.perf_counter()
    net = cubic_lattice(int(L))
    out = _measure(net, time.perf_counter() - t0, repeats=repeats, integrator=integrator,
                   table=table, theta_r_deg=theta_r_deg, theta_a_deg=theta_a_deg,
                   mean_volume=mean_volume, seed=seed, backend=backend, threads=threads,
                   fast_path=fast_path, roof=roof and backend == "numba")
    return {"L": int(L), **out}


def _roof_probe(net):
    """A callable: one memory-roof probe stage on the lattice ``net`` (its own arrays, seed 0)."""
    from pendular.transport._roof import roof_step

    L = int(net.lattice_L)
    rng = np.random.Generator(np.random.PCG64(0))
    V = rng.exponential(0.02, (L, L, L, 3)) + 1e-3
    P = np.empty_like(V)
    B = np.empty((L, L, L))
    roof_step(V, P, B, L, 1e-9)    # compiles (or loads) the probe

    def step():
        roof_step(V, P, B, L, 1e-9)
    return step


def bench_packing(path, *, bridge_gap=0.0, repeats=5, integrator="rkc", table=None,
                  theta_r_deg=7.0, theta_a_deg=32.0, mean_volume=0.02, seed=1, backend="numba",
                  threads=None, fast_path=True, lattice=True) -> dict:
    """:func:`bench` on the bridge network of a packing file, and on a lattice of similar size.

    The packing is read by :func:`pendular.io.packings.read_packing` (lengths in R0 =
    the largest radius) and bridged by :func:`pendular.network.network_from_packing`
    (``bridge_gap`` [R0]; each bridge its own S and xi). Same keys as :func:`bench`
    (``L``: the comparison lattice's), plus packing (the path), n_beads,
    fraction_fast_law (bridges on the S = 0 fast law), fraction_gap_law (gap bridges on
    the gap law of ``bridge.gaplaw`` at the drawn volumes; the rest take the general law),
    gap_fallback (the fraction of the gap bridges off the gap law), and, with ``lattice``,
    lattice_bridge_steps_per_s of the L^3 lattice with 3 L^3 closest to the packing's bridge count, measured in the same call, and
    ratio_to_lattice = bridge_steps_per_s / lattice_bridge_steps_per_s; roof_bridge_steps_per_s
    is that lattice's roof probe and ratio_to_roof the packing's bridge_steps_per_s over it. Gap bridges
    whose drawn volume cannot span their gap (beyond the rupture gap at theta_a) are left
    out, as a run ruptures them first (counted in n_beyond_rupture).
    """
    from pendular.io.packings import read_packing
    from pendular.network import network_from_packing

    if table is None:
        from pendular.bridge.tables import get_table
        table = get_table(progress=False)
    t0 = time.perf_counter()
    net = network_from_packing(read_packing(path), bridge_gap=bridge_gap)
    setup = time.perf_counter() - t0
    kw = dict(repeats=repeats, integrator=integrator, table=table, theta_r_deg=theta_r_deg,
              theta_a_deg=theta_a_deg, mean_volume=mean_volume, seed=seed, backend=backend,
              threads=threads, fast_path=fast_path)
    net, V, n_out = _existing_bridges(net, table, mean_volume, seed, math.radians(theta_a_deg))
    out = _measure(net, setup, volumes=V, **kw)
    S = np.asarray(net.S)
    n_fast = (net.n_bridges if S[0] == 0.0 else 0) if S.shape[0] == 1 else int(np.sum(S == 0.0))
    L = max(3, int(round((net.n_bridges / 3.0) ** (1.0 / 3.0))))
    res = {"L": L, **out, "packing": str(path), "n_beads": int(net.n_beads), "n_beyond_rupture": n_out,
           "fraction_fast_law": (n_fast / net.n_bridges if out["fast_path"] else 0.0),
           **_gap_fractions(net, table, V, theta_r_deg, theta_a_deg, out["fast_path"],
                            backend == "numba" and fast_path)}
    if lattice:
        lat = bench(L, **kw)
        res["lattice_bridge_steps_per_s"] = lat["bridge_steps_per_s"]
        res["ratio_to_lattice"] = out["bridge_steps_per_s"] / lat["bridge_steps_per_s"]
        if "roof_bridge_steps_per_s" in lat:    # the packing against the lattice's roof probe
            res["roof_bridge_steps_per_s"] = lat["roof_bridge_steps_per_s"]
            res["ratio_to_roof"] = out["bridge_steps_per_s"] / lat["roof_bridge_steps_per_s"]
    return res


def _gap_fractions(net, table, V, theta_r_deg, theta_a_deg, fast, gap_law) -> dict:
    """fraction_gap_law (of all bridges) and gap_fallback (of the gap bridges) at volumes V."""
    S = np.broadcast_to(np.asarray(net.S, dtype=np.float64), (net.n_bridges,))
    g = S > 0.0
    n_gap = int(g.sum())
    if not (fast and gap_law and n_gap):
        return {"fraction_gap_law": 0.0, "gap_fallback": 1.0 if n_gap else 0.0}
    from pendular.backends.numba_backend import NumbaBackend
    from pendular.bridge.gaplaw import GAP_OK, gap_trial_np
    from pendular.transport.state import TransportParams

    params = TransportParams(theta_r=math.radians(theta_r_deg), theta_a=math.radians(theta_a_deg))
    ft = NumbaBackend().fast_path(table, net, params)      # the run's (cached) gap law
    xi = np.broadcast_to(np.asarray(net.xi, dtype=np.float64), (net.n_bridges,))[g]
    on = gap_trial_np(ft.gap, V[g] / xi ** 3, S[g] / xi, np.zeros(n_gap))[4] == GAP_OK
    return {"fraction_gap_law": float(on.sum()) / net.n_bridges,
            "gap_fallback": float(n_gap - on.sum()) / n_gap}


def _existing_bridges(net, table, mean_volume, seed, theta_a):
    """(network, volumes, count): the exponential draw, without the gap bridges beyond rupture."""
    from pendular.hysteresis import advancing_state
    from pendular.network.core import make_network

    rng = np.random.Generator(np.random.PCG64(seed))
    V = rng.exponential(float(mean_volume), net.n_bridges)
    V[V <= 0.0] = float(mean_volume)
    S = np.broadcast_to(np.asarray(net.S), (net.n_bridges,))
    xi = np.broadcast_to(np.asarray(net.xi), (net.n_bridges,))
    keep = np.ones(net.n_bridges, bool)
    for i in np.flatnonzero(S > 0.0):
        keep[i] = advancing_state(table, V[i], S[i], xi[i], theta_a)[2] == 0
    if keep.all():
        return net, V, 0
    C = np.asarray(net.conductance)
    sub = make_network(net.bead_a[keep], net.bead_b[keep], net.n_beads, S=S[keep], xi=xi[keep],
                       conductance=C if C.shape[0] > 1 else float(C[0]), box=net.box,
                       periodic=net.periodic)
    return sub, V[keep], int((~keep).sum())


def _measure(net, setup_s, *, repeats, integrator, table, theta_r_deg, theta_a_deg, mean_volume,
             seed, backend, threads, fast_path, volumes=None, roof=False) -> dict:
    """The figures of :func:`bench` on the network ``net`` (a lattice or any BridgeNetwork)."""
    import numba

    from pendular.transport.integrators import TransportProblem, get_integrator
    from pendular.transport.state import TransportParams, initial_state

    check_range("repeats", repeats, 1, 1e6)
    if table is None:
        from pendular.bridge.tables import get_table
        table = get_table(progress=False)
    old = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(int(threads))
    try:
        t0 = time.perf_counter()
        params = TransportParams(theta_r=math.radians(theta_r_deg), theta_a=math.radians(theta_a_deg))
        if volumes is None:
            st = initial_state(net, table, params, mean_volume=mean_volume, seed=seed, backend=backend)
        else:
            st = initial_state(net, table, params, volumes=volumes, backend=backend)
        setup_s += time.perf_counter() - t0
        if backend == "numba":
            from pendular.backends.numba_backend import NumbaBackend
            backend = NumbaBackend(fast_path=fast_path)
        t0 = time.perf_counter()
        pb = TransportProblem(net, table, params, backend=backend,
                              atol=1e-3 * params.rtol * float(np.mean(st.V)))
        fast_build_s = time.perf_counter() - t0
        pb.adopt(st)
        scheme = get_integrator(integrator)(pb)
        t0 = time.perf_counter()
        scheme.step(st, 1e-6)   # compiles (or loads) every kernel
        compile_s = time.perf_counter() - t0
        be = pb.backend
        D = np.zeros(net.n_bridges)
        F0 = np.zeros(net.n_bridges)
        D2 = np.zeros(net.n_bridges)
        pb.flux(st, st.P, F0)
        # a stage-sized increment: every volume changes by at most 10%
        h = 0.1 * float(np.min(st.V / np.maximum(np.abs(F0), 1e-300)))
        np.multiply(F0, h, out=D)
        P = st.P.copy()
        tr, ta = params.theta_r, params.theta_a
        bad, _ = be.trial_pressures(table, net, st.V, D, 1.0, st.beta, st.theta, tr, ta, P,
                                    **pb._fast_kw)
        if bad >= 0:
            raise RuntimeError(f"bench trial failed at bridge {bad}")
        # measured before anything else could build an explicit incidence of the lattice
        bytes_total = st.nbytes() + net.nbytes() + _work_bytes(net, integrator)
        probe = _roof_probe(net) if roof else None
        walls = []
        walls_r = []
        for _ in range(int(repeats)):
            # one RKC stage as the integrator runs it: bead sums, then the stage update and
            # the next trial (one fused pass on the lattice with the fast path)
            t1 = time.perf_counter()
            pb.flux_prepare(P)
            bad, _ = be.stage_trial(0, table, net, st.V, st.beta, st.theta, tr, ta, P, pb.Sigma,
                                    0.0, 0.0, D, D2, F0, 1.0, 0.0, 0.5, 0.1, h, **pb._fast_kw)
            walls.append(time.perf_counter() - t1)
            if bad >= 0:
                raise RuntimeError(f"bench trial failed at bridge {bad}")
            if probe is not None:   # the roof probe in the same rounds (interleaved)
                t1 = time.perf_counter()
                probe()
                walls_r.append(time.perf_counter() - t1)
        w = float(np.median(walls))
        F1 = np.zeros(net.n_bridges)
        walls_t = []
        for _ in range(int(repeats)):   # bead sums + flux alone (no hysteresis trial)
            t1 = time.perf_counter()
            pb.flux_prepare(P)
            be.rhs(0, net, P, pb.Sigma, 0.0, 0.0, F1)
            walls_t.append(time.perf_counter() - t1)
        w_t = float(np.median(walls_t))
        n = net.n_bridges
        return {"n_bridges": n, "integrator": integrator,
                "bridge_steps_per_s": n / w, "seconds_per_evaluation": w,
                "transport_only_bridge_steps_per_s": n / w_t,
                "bytes_per_bridge": bytes_total / n,
                "state_bytes_per_bridge": st.nbytes() / n,
                "compile_s": compile_s, "setup_s": setup_s, "fast_path": pb.fast is not None,
                "fast_build_s": fast_build_s, "threads": int(numba.get_num_threads()),
                **({"roof_bridge_steps_per_s": n / float(np.median(walls_r)),
                    "ratio_to_roof": float(np.median(walls_r)) / w} if walls_r else {}),
                "fractions": {"advancing": float(np.mean(st.mode == 1)),
                              "pinned": float(np.mean(st.mode == 0)),
                              "receding": float(np.mean(st.mode == -1))}}
    finally:
        numba.set_num_threads(old)


def time_to_solution(L=50, *, integrator="rkc", t_end=1.0, table=None, theta_r_deg=7.0,
                     theta_a_deg=32.0, mean_volume=0.02, seed=1, wall_limit=None, fast_path=True,
                     **params) -> dict:
    """Wall time of set-up B from t = 0 to t_end; with ``wall_limit`` [s] the run stops early
    and the total is extrapolated from the fraction of log-time covered (marked ``extrapolated``).
    ``fast_path=False`` runs the general trial path (the reference)."""
    from pendular.backends.numba_backend import NumbaBackend
    from pendular.network import cubic_lattice
    from pendular.transport.simulate import simulate
    from pendular.transport.state import TransportParams, initial_state

    if table is None:
        from pendular.bridge.tables import get_table
        table = get_table(progress=False)
    net = cubic_lattice(int(L))
    p = TransportParams(theta_r=math.radians(theta_r_deg), theta_a=math.radians(theta_a_deg), **params)
    st = initial_state(net, table, p, mean_volume=mean_volume, seed=seed)
    grid = np.geomspace(1e-8, t_end, 41)
    done = {"t": 0.0, "wall": 0.0}
    t0 = time.perf_counter()

    class _Stop(Exception):
        pass

    def obs(t, s):
        done["t"], done["wall"] = t, time.perf_counter() - t0
        if wall_limit is not None and done["wall"] > wall_limit:
            raise _Stop

    try:
        r = simulate(net, st, p, table=table, integrator=integrator, t_end=t_end, output_times=grid,
                     progress=False, observers=[obs], backend=NumbaBackend(fast_path=fast_path))
        return {"L": L, "integrator": integrator, "fast_path": fast_path, "wall_s": r.stats["wall_s"],
                "extrapolated": False,
                "rhs_evaluations": r.stats["rhs_evaluations"], "n_steps": r.stats["n_steps"],
                "bridge_steps_per_s": r.stats["bridge_steps_per_s"]}
    except _Stop:
        # late steps are limited by the (nearly constant) stiffness bound: extrapolate linearly in t
        w_step = done["wall"] / max(st.n_steps, 1)
        rest = (t_end - done["t"]) / st.h if st.h > 0 else math.inf
        return {"L": L, "integrator": integrator, "fast_path": fast_path, "t_reached": done["t"], "wall_s_partial": done["wall"],
                "rhs_evaluations_partial": st.n_rhs, "n_steps_partial": st.n_steps, "h_last": st.h,
                "extrapolated": True, "wall_s": done["wall"] + rest * w_step,
                "n_steps": st.n_steps + rest}
