"""A transport run on all MPI ranks, and the same run serially, for comparison.

``integrate(net, tab, params, V, ...)`` integrates the initial volumes V on the network
through :class:`TransportProblem` and a registered integrator, stepping to every output time
as the engine does. With ``comm`` it runs on the ranks of ``comm`` with
:class:`~pendular.parallel.backend.MPIBackend` (each rank holds its local arrays only; the
final state is gathered on rank 0); without, the plain numba backend on one process.

What this prototype does not do yet (the engine's part): events (ruptures; ``pb.event`` is
left unset, so a run whose bridges reach their rupture gap fails as a serial run without
events would), the recorder's PDFs. ``pendular run`` under mpiexec goes through the engine
instead (``parallel.launch.Ranks``); this driver stays for benchmarks and array comparisons.

Entry for tests and benchmarks (prints one JSON line on rank 0)::

    mpiexec -n 2 python -m pendular.parallel.run setup-b --L 20 --t-end 1e-3 --compare
    mpiexec -n 2 python -m pendular.parallel.run packing tests/data/liggghts_pour.dump --compare
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from pendular.errors import ConfigError, PendularError, check_range

__all__ = ["integrate", "main"]


def _serial_total(x):
    from pendular.parallel.reduce import serial_sum

    return serial_sum(x)


_STATE = ("V", "beta", "theta", "mode", "P")
_COUNTERS = ("n_steps", "n_rejected", "n_rhs", "n_trials")
#: the RKC step controller's memory (TransportState since checkpoint format 3): without it a
#: restart takes other steps than the uninterrupted run
_CONTROLLER = ("rho", "rho_age", "rho_interval", "err_old", "h_old")


def _state_from(ck, idx=None, n_array=None):
    """TransportState from a checkpoint dict (global arrays), restricted to idx and padded."""
    from pendular.transport.state import TransportState

    arrs = []
    for k in _STATE:
        a = np.asarray(ck[k])
        a = a if idx is None else a[idx]
        if n_array is not None and n_array > a.size:     # padding: copies, never read
            a = np.concatenate([a, np.repeat(a[:1], n_array - a.size)])
        arrs.append(np.ascontiguousarray(a))
    return TransportState(*arrs, float(ck["t"]), float(ck["h"]), *(int(ck[k]) for k in _COUNTERS),
                          float(ck["rho"]), int(ck["rho_age"]), int(ck["rho_interval"]), float(ck["err_old"]),
                          float(ck["h_old"]))


def write_checkpoint(path, out) -> None:
    """The gathered state, counters, atol and total0 of :func:`integrate` (rank 0), atomically."""
    from pendular.io.atomic import atomic_write

    data = {k: out[k] for k in _STATE}
    data.update({k: np.asarray(out[k]) for k in _COUNTERS + _CONTROLLER + ("t", "h", "atol")})
    data["total0"] = np.asarray(out["total"][0])
    atomic_write(path, lambda f: np.savez(f, **data))


def read_checkpoint(path) -> dict:
    """The dict of :func:`write_checkpoint`; any unreadable or incomplete file is one ConfigError."""
    need = _STATE + _COUNTERS + _CONTROLLER + ("t", "h", "atol", "total0")
    try:
        with np.load(path) as z:
            d = {k: (z[k] if z[k].ndim else z[k][()]) for k in z.files}
    except (OSError, ValueError, EOFError) as exc:
        raise ConfigError(f"restart = {str(path)!r} is not a readable checkpoint ({exc})") from None
    missing = [k for k in need if k not in d]
    if missing:
        raise ConfigError(f"restart = {str(path)!r} lacks {', '.join(missing)}: not a parallel.run checkpoint")
    return d


def _boundary_bridges(n, nranks, k):
    """k bridges around each cut between the ranks' chunk ranges, shuffled (seed 0), one twice."""
    from pendular.parallel.decompose import chunk_bounds, split_chunks

    b = chunk_bounds(n)
    cuts = b[split_chunks(b, nranks)][1:-1]
    rup = np.concatenate([np.arange(max(c - k // 2, 0), min(c + k - k // 2, n)) for c in cuts])
    rup = np.random.default_rng(0).permutation(rup)
    return np.append(rup, rup[:1]).astype(np.int64)


def _rupture_boundary(net, st, k, comm, plan, nranks):
    """Rupture bridges around the rank cuts in st (in place); returns the films (beads,)."""
    from pendular.simulation.events import Liquid

    ex = net.explicit() if hasattr(net, "explicit") else net
    liq = Liquid((ex.bead_a, ex.bead_b), net.n_bridges, net.n_beads)
    rup = _boundary_bridges(net.n_bridges, nranks, k)
    if comm is None:
        liq.rupture(rup, st.V)
        return liq.film
    from pendular.parallel.events import gather_ruptured, replay_rupture

    Vr = gather_ruptured(comm, plan, rup, st.V)
    alive = np.ones(net.n_bridges, bool)
    film = np.zeros(net.n_beads)

    replay_rupture(rup, Vr, liq._incidence(), alive, film, st.V, plan.bridges)
    return film


def integrate(net, tab, params, V, *, times, model="network", integrator="rkc", comm=None,
              pad_pow2=False, restart=None, stop_after=None, rupture_boundary=0, nranks_cut=None):
    """Integrate the initial volumes V (global, (n,)) through ``times`` (increasing, [T0]).

    Returns (on every rank; the arrays only on rank 0, None elsewhere) a dict: counters
    (n_steps, n_rhs, n_trials, n_rejected), ``t``, ``wall_s`` (the stepping loop),
    ``total`` (the serial chunked sum of V at every output time), ``volume_drift``, the
    final ``V``, ``beta``, ``theta``, ``mode``, ``P`` and, for MPI, the backend's ``stats``.
    pad_pow2: local arrays of power-of-two length (``decompose.make_plans``): bit for bit
    with the serial run; without, within round-off (the integrators' division by the local length).
    restart: a :func:`read_checkpoint` dict (written on any rank count) to continue from;
    stop_after: stop after that many output times (for a checkpoint, :func:`write_checkpoint`).
    rupture_boundary: at the end, rupture that many bridges around every cut between the
    ranks (``nranks_cut`` ranks; default the MPI size: the serial run passes it) by the engine's
    liquid rule (``parallel.events`` on ranks, ``Liquid.rupture`` serially); adds ``film``.
    """
    from pendular.backends.numba_backend import NumbaBackend
    from pendular.transport.integrators import TransportProblem, get_integrator
    from pendular.transport.state import initial_state

    V = np.ascontiguousarray(V, np.float64)
    atol = 1e-3 * params.rtol * float(np.mean(V)) if restart is None else float(restart["atol"])
    if comm is None:
        st = initial_state(net, tab, params, volumes=V) if restart is None else _state_from(restart)
        pb = TransportProblem(net, tab, params, model=model, backend=NumbaBackend(), atol=atol)
        total = _serial_total
        own = slice(0, net.n_bridges)
        be = None
    else:
        from pendular.parallel.backend import MPIBackend
        from pendular.parallel.decompose import LocalNetwork, make_plan

        plan = make_plan(net, comm.Get_size(), comm.Get_rank(), ghosts=(model == "network"),
                         pad_pow2=pad_pow2, lattice_rows=True)
        lnet = LocalNetwork(plan, net)
        Vl = V[plan.bridges]
        if plan.n_array > Vl.size:    # padding: any volume the table takes (never read)
            Vl = np.concatenate([Vl, np.full(plan.n_array - Vl.size, float(np.mean(V)))])
        st = (initial_state(lnet, tab, params, volumes=Vl) if restart is None
              else _state_from(restart, plan.bridges, plan.n_array))
        be = MPIBackend(NumbaBackend(), comm, plan)
        pb = TransportProblem(lnet, tab, params, model=model, backend=be, atol=atol)
        total = be.global_total
        own = plan.own
    scheme = get_integrator(integrator)(pb)
    pb.adopt(st)
    totals = [total(st.V) if restart is None else float(restart["total0"])]
    w0 = time.perf_counter()
    for j, t_out in enumerate(t for t in times if t > st.t):
        if stop_after is not None and j >= stop_after:
            break
        while st.t < t_out:
            scheme.step(st, float(t_out))
        totals.append(total(st.V))
    wall = time.perf_counter() - w0
    out = {"n_steps": st.n_steps, "n_rhs": st.n_rhs, "n_trials": st.n_trials,
           "n_rejected": st.n_rejected, "t": float(st.t), "h": float(st.h), "atol": atol, "wall_s": wall,
           **{k: getattr(st, k) for k in _CONTROLLER},
           "total": totals, "volume_drift": (totals[-1] - totals[0]) / totals[0],
           "n_bridges": int(net.n_bridges), "ranks": 1 if comm is None else comm.Get_size()}
    names = _STATE
    if nranks_cut is None:
        nranks_cut = 1 if comm is None else comm.Get_size()
    if rupture_boundary:
        out["film"] = _rupture_boundary(net, st, rupture_boundary, comm, None if comm is None else plan,
                                        nranks_cut)
    if comm is None:
        out.update({k: getattr(st, k) for k in names})
        return out
    out["stats"] = dict(be.stats)
    out["stats"]["halo_doubles_per_exchange"] = plan.halo_doubles()
    out["stats"]["n_own"], out["stats"]["n_ghost"] = plan.n_own, plan.n_ghost
    out["stats_all"] = comm.gather(out["stats"], root=0)
    out["wall_s"] = comm.allreduce(wall, op=be.MPI.MAX)
    counts = comm.gather(plan.n_own, root=0)
    for k in names:
        a = np.ascontiguousarray(getattr(st, k)[own])
        full = np.empty(net.n_bridges, a.dtype) if comm.Get_rank() == 0 else None
        comm.Gatherv(a, [full, counts] if full is not None else None, root=0)
        out[k] = full
    return out


def _setup(args):
    import pendular
    from pendular.bridge.tables import get_table
    from pendular.simulation import ExponentialVolumes, OutputGrid
    from pendular.transport.state import TransportParams

    check_range("t_end", args.t_end, 0.0, math.inf, lo_open=True, hi_open=True, unit="T0")
    check_range("n_times", args.n_times, 2, 100000)
    check_range("mean_volume", args.mean_volume, 0.0, 1.0, lo_open=True, unit="R0^3")
    check_range("rtol", args.rtol, 0.0, 1.0, lo_open=True)
    check_range("bridge_gap", args.bridge_gap, 0.0, math.inf, unit="R0")
    if args.stop_after is not None:
        check_range("stop_after", args.stop_after, 1, args.n_times)
    if args.what == "packing" and not args.file:
        raise ConfigError("packing needs a FILE (a packing: CSV, LAMMPS dump or prepared bed)")
    tab = get_table(progress=False)
    if args.what == "setup-b":
        check_range("L", args.L, 3, 2000)
        net = pendular.cubic_lattice(int(args.L))
    else:
        pk = pendular.read_packing(args.file)
        if args.rcb_order:       # beads renumbered so that contiguous ranges are compact bricks
            import dataclasses

            from pendular.parallel.decompose import rcb_order

            perm = rcb_order(pk.centres)
            pk = dataclasses.replace(pk, centres=pk.centres[perm], radii=pk.radii[perm], ids=pk.ids[perm])
        net = pendular.network_from_packing(pk, bridge_gap=args.bridge_gap)
    xi3 = np.asarray(net.xi, np.float64)
    vmax = math.exp(tab.x_max) * (float(xi3.min()) ** 3)
    V, _ = ExponentialVolumes(mean=args.mean_volume, seed=args.seed).draw(net.n_bridges, vmax)
    params = TransportParams(theta_r=math.radians(args.theta_r_deg), theta_a=math.radians(args.theta_a_deg),
                             C_meanfield=1.0, rtol=args.rtol)
    times = OutputGrid(n_times=args.n_times).times(float(args.t_end))[1:]
    return net, tab, params, V, times


def _compare(a, b):
    """Max relative difference and bit identity of the final arrays of two runs."""
    out = {}
    for k in ("V", "beta", "theta", "P"):
        x, y = np.asarray(a[k]), np.asarray(b[k])
        d = np.abs(x - y) / np.maximum(np.abs(y), 1e-300)
        out[f"max_rel_diff_{k}"] = float(d.max()) if d.size else 0.0
        out[f"bitwise_{k}"] = bool(np.array_equal(x.view(np.int64), y.view(np.int64)))
    out["bitwise_mode"] = bool(np.array_equal(a["mode"], b["mode"]))
    out["same_counters"] = all(a[k] == b[k] for k in ("n_steps", "n_rhs", "n_trials", "n_rejected"))
    out["bitwise_total"] = a["total"][-1] == b["total"][-1] and a["total"][0] == b["total"][0]
    if "film" in a:
        out["bitwise_film"] = bool(np.array_equal(a["film"].view(np.int64), b["film"].view(np.int64)))
        liquid = float(np.sum(a["V"]) + np.sum(a["film"]))
        out["rupture_liquid_drift"] = (liquid - a["total"][-1]) / a["total"][-1]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pendular.parallel.run", description=__doc__.split("\n")[0])
    ap.add_argument("what", choices=("setup-b", "packing"))
    ap.add_argument("file", nargs="?", default="", help="packing file (what = packing)")
    ap.add_argument("--L", type=int, default=20)
    ap.add_argument("--bridge-gap", type=float, default=0.0)
    ap.add_argument("--rcb-order", action="store_true",
                    help="number the packing's beads in RCB order (serial and parallel runs alike)")
    ap.add_argument("--t-end", type=float, default=1e-3)
    ap.add_argument("--n-times", type=int, default=12)
    ap.add_argument("--model", choices=("network", "meanfield"), default="network")
    ap.add_argument("--integrator", choices=("rkc", "euler"), default="rkc")
    ap.add_argument("--mean-volume", type=float, default=0.02)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--theta-r-deg", type=float, default=7.0)
    ap.add_argument("--theta-a-deg", type=float, default=32.0)
    ap.add_argument("--rtol", type=float, default=1e-4)
    ap.add_argument("--compare", action="store_true", help="rank 0 also runs it serially and compares")
    ap.add_argument("--serial", action="store_true", help="only the serial run (no MPI)")
    ap.add_argument("--stop-after", type=int, default=None, help="stop after this many output times")
    ap.add_argument("--checkpoint", default="", help="write the final state here (gathered on rank 0)")
    ap.add_argument("--restart", default="", help="continue from this checkpoint (any rank count)")
    ap.add_argument("--rupture-boundary", type=int, default=0,
                    help="at the end, rupture this many bridges around each cut between ranks")
    ap.add_argument("--pad-pow2", action="store_true",
                    help="local arrays of power-of-two length: bit for bit with the serial run")
    args = ap.parse_args(argv)
    try:
        net, tab, params, V, times = _setup(args)
        restart = read_checkpoint(args.restart) if args.restart else None
    except PendularError as exc:        # one line, exit 2 (as the CLI's user errors)
        print(f"error: {exc}", file=sys.stderr)
        return 2
    kw = dict(times=times, model=args.model, integrator=args.integrator)
    run_kw = dict(restart=restart, stop_after=args.stop_after, rupture_boundary=args.rupture_boundary)
    if args.serial:
        res = integrate(net, tab, params, V, **kw, **run_kw)
        rank = 0
    else:
        from mpi4py import MPI

        comm = MPI.COMM_WORLD
        rank = comm.Get_rank()
        res = integrate(net, tab, params, V, comm=comm, pad_pow2=args.pad_pow2, **kw, **run_kw)
    if rank != 0:
        return 0
    rep = {k: res[k] for k in ("ranks", "n_bridges", "n_steps", "n_rhs", "n_trials", "n_rejected", "t",
                               "wall_s", "volume_drift")}
    rep["stats"] = res.get("stats_all")
    if args.checkpoint:
        write_checkpoint(args.checkpoint, res)
    if args.compare:       # the serial run uninterrupted (from t = 0) to where this one stopped
        ser = integrate(net, tab, params, V, **kw, rupture_boundary=args.rupture_boundary,
                        nranks_cut=res["ranks"],
                        stop_after=None if args.stop_after is None and restart is None else
                        sum(1 for t in times if t <= res["t"] * (1 + 1e-15)))
        rep["serial_wall_s"] = ser["wall_s"]
        rep["serial_counters"] = {k: ser[k] for k in ("n_steps", "n_rhs", "n_trials", "n_rejected")}
        rep.update(_compare(res, ser))
    json.dump(rep, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
