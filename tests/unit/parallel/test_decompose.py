"""Decomposition and reductions of pendular.parallel, without MPI.

A run on R ranks is bit for bit the serial run when (i) the ranks own whole serial
reduction chunks, (ii) every bead sum an owned bridge needs is gathered over the same
bridges in the same order as the serial kernel and (iii) the halo lists deliver each
ghost from its owner. These tests check each on lattices and on a packing, with the
halo exchange done by indexing (what MPIBackend.exchange sends).
"""

import math
import subprocess
import sys

import numpy as np
import pytest

import pendular
from pendular.backends import numba_kernels as k
from pendular.errors import DomainError
from pendular.parallel import decompose as dc
from pendular.parallel import reduce as red
from pendular.parallel.backend import gather_sums

DUMP = "tests/data/liggghts_pour.dump"


@pytest.fixture(scope="module")
def packing_net():
    import pathlib

    path = pathlib.Path(__file__).resolve().parents[2] / "data" / "liggghts_pour.dump"
    return pendular.network_from_packing(pendular.read_packing(str(path)), bridge_gap=0.05)


def _nets(packing_net):
    return [pendular.cubic_lattice(5), pendular.cubic_lattice(8), packing_net]


def test_chunks_are_the_serial_kernels_chunks():
    assert dc.NCHUNK == k._NCHUNK
    for n in (1, 5, 63, 64, 65, 1000, 3 * 8 ** 3):
        nch, size = k._nchunks(n)
        b = dc.chunk_bounds(n)
        assert b.shape[0] == nch + 1 and b[0] == 0 and b[-1] == n
        assert np.all(np.diff(b)[:-1] <= size) and all(b[c] == min(n, c * size) for c in range(nch + 1))


@pytest.mark.parametrize("nranks", [1, 2, 3, 4, 7])
def test_every_bridge_is_owned_exactly_once_in_whole_chunks(packing_net, nranks):
    for net in _nets(packing_net):
        plans = dc.make_plans(net, nranks)
        owned = np.concatenate([p.bridges[p.own] for p in plans])
        assert np.array_equal(owned, np.arange(net.n_bridges))
        b = plans[0].bounds
        for p in plans:
            assert p.own_lo == b[p.chunks[0]] and p.own_hi == b[p.chunks[1]] and p.n_own > 0
            assert np.array_equal(p.bridges[p.own], np.arange(p.own_lo, p.own_hi))
            assert np.all(np.diff(p.bridges) > 0)


def _serial_bead_sums(net, P):
    S = np.zeros(net.n_beads)
    if getattr(net, "lattice_L", 0):
        k.lattice_bead_sums(net.L, P, S)
    else:
        k.bead_sums(net.a_ptr, net.b_ptr, net.b_perm, P, S)
    return S


@pytest.mark.parametrize("nranks", [2, 3, 4])
def test_ghosts_cover_every_bead_sum_bit_for_bit(packing_net, nranks):
    rng = np.random.default_rng(nranks)
    for net in _nets(packing_net):
        P = rng.normal(size=net.n_bridges) * 10.0 ** rng.integers(-3, 3, net.n_bridges)
        ref = _serial_bead_sums(net, P)
        ex = net.explicit() if hasattr(net, "explicit") else net
        for p in dc.make_plans(net, nranks):
            # the beads of every owned bridge are local, with their global bridge counts
            a = ex.bead_a[p.own_lo:p.own_hi]
            b = ex.bead_b[p.own_lo:p.own_hi]
            assert np.array_equal(p.beads[p.own_a], a) and np.array_equal(p.beads[p.own_b], b)
            assert np.array_equal(p.nb, ex.bridges_per_bead[p.beads])
            # the halo exchange by indexing: own values plus the ghosts from their owners
            Pl = np.full(p.n_local, np.nan)
            Pl[p.own] = P[p.own_lo:p.own_hi]
            for q, idx in p.recv.items():
                Pl[idx] = P[p.bridges[idx]]
            assert np.isfinite(Pl).all()
            Sig = np.zeros(p.beads.size)
            gather_sums(p.sum_ptr, p.sum_idx, Pl, Sig, p.lattice)
            assert np.array_equal(Sig.view(np.int64), ref[p.beads].view(np.int64))


@pytest.mark.parametrize("nranks", [2, 4])
def test_halo_lists_pair_up_in_global_order(packing_net, nranks):
    for net in _nets(packing_net):
        plans = dc.make_plans(net, nranks)
        for p in plans:
            ghosts = np.setdiff1d(np.arange(p.n_local), np.arange(p.own.start, p.own.stop))
            got = np.sort(np.concatenate(list(p.recv.values()))) if p.recv else np.zeros(0, int)
            assert np.array_equal(got, ghosts)
            for q, idx in p.recv.items():
                assert q != p.rank
                other = plans[q]
                assert np.array_equal(p.bridges[idx], other.bridges[other.send[p.rank]])
                s = other.send[p.rank]
                assert np.all((s >= other.own.start) & (s < other.own.stop))
            r, s = p.halo_doubles()
            assert r == p.n_ghost and s == sum(plans[q].recv[p.rank].size for q in p.send)


def test_lattice_halo_is_about_four_planes_per_neighbour():
    L = 12
    for p in dc.make_plans(pendular.cubic_lattice(L), 2):
        # one -x plane below, the 3 L^2 bridges of the plane above (ragged cuts add a little)
        assert 4 * L * L <= p.n_ghost <= 4 * L * L + 3 * L * L


def test_mean_field_plans_have_no_ghosts():
    for p in dc.make_plans(pendular.cubic_lattice(6), 3, ghosts=False):
        assert p.n_ghost == 0 and not p.recv and not p.send


def test_padding_is_a_power_of_two():
    for p in dc.make_plans(pendular.cubic_lattice(7), 3, pad_pow2=True):
        assert p.n_array >= p.n_local and p.n_array & (p.n_array - 1) == 0 and p.n_array < 2 * p.n_local


@pytest.mark.parametrize("nranks, share", [(2, 0.45), (2, 0.3), (3, 0.25), (4, 0.2)])
def test_root_share_gives_rank_zero_that_fraction_to_a_chunk(nranks, share):
    n = 3 * 20 ** 3
    b = dc.chunk_bounds(n)
    cuts = dc.split_chunks(b, nranks, root_share=share)
    own = np.diff(b[cuts])
    assert own.sum() == n and np.all(own > 0)
    chunk = b[1] - b[0]
    assert abs(own[0] - share * n) <= chunk / 2 + 1                      # nearest chunk boundary
    rest = (1 - share) * n / (nranks - 1)
    assert np.all(np.abs(own[1:] - rest) <= chunk + 1)
    # the default (None) and 1 / nranks are the equal split of before
    assert np.array_equal(dc.split_chunks(b, nranks), dc.split_chunks(b, nranks, root_share=1 / nranks))


def test_root_share_outside_zero_one_is_one_line():
    with pytest.raises(DomainError, match=r"root_share = 1.5 is outside the allowed range \(0, 1\)"):
        dc.split_chunks(dc.chunk_bounds(1000), 2, root_share=1.5)


def test_default_root_share_balances_recording(monkeypatch):
    from pendular.errors import ConfigError
    from pendular.parallel import launch

    monkeypatch.delenv(launch.ROOT_SHARE_ENV, raising=False)
    w = launch.RECORD_WEIGHT
    for P in (2, 3, 8):
        f0 = launch.default_root_share(P)
        n = (1 - f0) / (P - 1)                      # every other rank's share
        assert math.isclose(f0 + w, n) or f0 == 0.5 / P      # stepping + recording = the others' stepping
    assert launch.default_root_share(1) == 1.0
    assert launch.default_root_share(64) == 0.5 / 64          # never below half a share
    monkeypatch.setenv(launch.ROOT_SHARE_ENV, "0.4")
    assert launch.default_root_share(2) == 0.4
    monkeypatch.setenv(launch.ROOT_SHARE_ENV, "half")
    with pytest.raises(ConfigError, match="PENDULAR_MPI_ROOT_SHARE = 'half' is not a number"):
        launch.default_root_share(2)


def test_bad_rank_counts_name_the_range():
    with pytest.raises(DomainError, match=r"nranks = 65 is outside the allowed range \[1, 64\]"):
        dc.make_plans(pendular.cubic_lattice(5), 65)
    with pytest.raises(DomainError, match=r"rank = 2 is outside the allowed range \[0, 1\]"):
        dc.make_plan(pendular.cubic_lattice(5), 2, 2)


# --- reductions ------------------------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 7, 64, 65, 999, 20000])
def test_chunk_sums_equal_the_serial_kernels_bit_for_bit(n):
    rng = np.random.default_rng(n)
    x = rng.normal(size=n) * 10.0 ** rng.integers(-8, 8, n)
    assert red.serial_sum(x) == float(k.chunked_sum(x))
    V = rng.uniform(1e-4, 1.0, n)
    D, F0, F1 = (rng.normal(size=n) * 1e-3 for _ in range(3))
    b = dc.chunk_bounds(n)
    part = np.zeros(b.shape[0] - 1)
    red.chunk_partials_rkc(V, D, F0, F1, 1e-3, 1e-7, 1e-4, b, 0, b.shape[0] - 1, 0, part)
    assert float(red.combine(part)) == float(k.rkc_error_sq(V, D, F0, F1, 1e-3, 1e-7, 1e-4))


@pytest.mark.parametrize("nranks", [2, 3, 5])
def test_rank_partials_in_chunk_order_give_the_serial_sum(nranks):
    net = pendular.cubic_lattice(9)
    x = np.random.default_rng(0).normal(size=net.n_bridges)
    parts = []
    for p in dc.make_plans(net, nranks):
        xl = np.zeros(p.n_local)
        xl[p.own] = x[p.own_lo:p.own_hi]
        part = np.zeros(p.chunks[1] - p.chunks[0])
        red.chunk_partials_sum(xl[p.own], p.bounds, p.chunks[0], p.chunks[1], p.own_lo, part)
        parts.append(part)
    assert float(red.combine(np.concatenate(parts))) == float(k.chunked_sum(x))


def test_local_units_is_exact_for_power_of_two_lengths():
    rng = np.random.default_rng(3)
    for _ in range(2000):
        S = float(rng.uniform(0, 10) * 10.0 ** rng.integers(-6, 6))
        n_glob = int(rng.integers(100, 10 ** 7))
        nl = 1 << int(rng.integers(4, 24))
        assert red.local_units(S, n_glob, nl) / nl == S / n_glob


# --- recursive coordinate bisection ----------------------------------------------------------

@pytest.mark.parametrize("nparts", [1, 2, 3, 4, 6, 8])
def test_rcb_balances_weights(nparts):
    rng = np.random.default_rng(nparts)
    X = rng.uniform(0, [10, 4, 20], size=(3000, 3))
    w = rng.integers(1, 8, 3000).astype(float)
    part = dc.rcb_partition(X, w, nparts)
    assert set(np.unique(part)) == set(range(nparts))
    per = np.bincount(part, weights=w, minlength=nparts)
    depth = math.ceil(math.log2(nparts)) if nparts > 1 else 0
    assert np.all(np.abs(per - w.sum() / nparts) <= depth * w.max() + 1e-9)
    assert np.array_equal(part, dc.rcb_partition(X, w, nparts))       # deterministic


def test_rcb_cuts_the_longest_axis_first():
    X = np.column_stack([np.arange(100.0), np.zeros(100), np.zeros(100)])
    part = dc.rcb_partition(X, np.ones(100), 2)
    assert np.array_equal(part, (np.arange(100) >= 50).astype(int))


def test_rcb_order_is_a_permutation_of_compact_ranges():
    X = np.random.default_rng(1).uniform(0, 1, size=(4096, 3))
    perm = dc.rcb_order(X, leaf=64)
    assert np.array_equal(np.sort(perm), np.arange(4096))
    # each quarter of the order is an RCB brick: its extent is about half the box on two axes
    for q in range(4):
        ext = np.ptp(X[perm[q * 1024:(q + 1) * 1024]], axis=0)
        assert np.sort(ext)[:2].max() < 0.6


def test_rcb_rejects_bad_weights():
    with pytest.raises(DomainError, match=r"weights\[1\] = -1.0 is outside the allowed range"):
        dc.rcb_partition(np.zeros((3, 3)), np.array([1.0, -1.0, 1.0]), 2)


def test_importing_parallel_imports_no_mpi():
    code = ("import sys, pendular.parallel, pendular.parallel.decompose, pendular.parallel.reduce, "
            "pendular.parallel.backend, pendular.parallel.run; print('mpi4py' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# --- ruptures across ranks -------------------------------------------------------------------

@pytest.mark.parametrize("nranks", [2, 3])
def test_ruptures_on_rank_boundaries_replay_the_serial_rule_bit_for_bit(packing_net, nranks):
    from pendular.parallel.events import replay_rupture
    from pendular.simulation.events import Liquid

    net = packing_net
    rng = np.random.default_rng(nranks)
    V = rng.exponential(0.02, net.n_bridges)
    plans = dc.make_plans(net, nranks)
    # ruptured: bridges whose beads carry bridges of other ranks, neighbours of each other
    # (a later one receives from an earlier one), and one twice
    cut = plans[1].own_lo
    near = np.flatnonzero(np.abs(np.arange(net.n_bridges) - cut) < 40)
    rup = list(rng.permutation(near)[:25]) + [int(near[0])]
    ser = Liquid((net.bead_a, net.bead_b), net.n_bridges, net.n_beads)
    Vs = V.copy()
    rec = ser.rupture(rup, Vs)
    inc = ser._incidence()
    for p in plans:
        alive = np.ones(net.n_bridges, bool)
        film = np.zeros(net.n_beads)
        Vl = V[p.bridges].copy()

        got = replay_rupture(rup, V[rup], inc, alive, film, Vl, p.bridges)
        assert np.array_equal(got, rec) and np.array_equal(alive, ser.alive)
        assert np.array_equal(film.view(np.int64), ser.film.view(np.int64))
        assert np.array_equal(Vl.view(np.int64), Vs[p.bridges].view(np.int64))
    # liquid conserved across ranks as in the serial run
    assert abs(Vs.sum() + ser.film.sum() - V.sum()) <= 1e-14 * V.sum()


@pytest.mark.parametrize("argv,msg", [
    (["setup-b", "--L", "2"], "L = 2 is outside the allowed range [3, 2000]"),
    (["setup-b", "--t-end", "0"], "t_end = 0.0 T0 is outside the allowed range (0, inf) T0"),
    (["setup-b", "--mean-volume", "2"], "mean_volume = 2.0 R0^3 is outside the allowed range (0, 1] R0^3"),
    (["packing"], "packing needs a FILE"),
    (["setup-b", "--L", "5", "--restart", "/nonexistent/ck.npz"], "restart = '/nonexistent/ck.npz' is not a readable"),
])
def test_driver_reports_bad_options_in_one_line(capsys, argv, msg):
    from pendular.parallel import run as prun

    assert prun.main(argv + ["--serial"]) == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and len(err.splitlines()) == 1
