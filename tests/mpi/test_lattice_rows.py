"""Lattice row plans (``make_plans(..., lattice_rows=True)``) and the rank-local lattice kernels,
without MPI: every rank's window, filled by indexing as the halo exchange fills it, gives the
serial lattice kernels' bead sums, fluxes and fused stage + trial bit for bit, and the chunk
sums cut by rank boundaries (summed on across ranks) give the serial sums.
"""

import numpy as np
import pytest

import pendular
from pendular.backends import numba_kernels as k
from pendular.bridge.fastpath import build_fast_path, pressure_args
from pendular.bridge.tables import get_table
from pendular.parallel import decompose as dc
from pendular.parallel import kernels as pk
from pendular.parallel import reduce as red


def _bits(a, b):
    return np.array_equal(np.asarray(a).view(np.int64), np.asarray(b).view(np.int64))


def _plans(L, nranks, share=None):
    return dc.make_plans(pendular.cubic_lattice(L), nranks, lattice_rows=True, root_share=share)


def _window(p, x):
    """The rank's local copy of the global array x: owned values and the halo's ghosts only."""
    xl = np.full(p.n_local, np.nan)
    xl[p.own] = x[p.own_lo:p.own_hi]
    for idx in p.recv.values():
        xl[idx] = x[p.bridges[idx]]
    return xl


@pytest.mark.parametrize("L, nranks, share", [(6, 1, None), (6, 2, None), (8, 3, None), (8, 4, None),
                                              (7, 2, 0.3), (12, 2, 0.45), (5, 4, None)])
def test_row_plans_own_whole_rows_once_with_a_one_plane_halo(L, nranks, share):
    plans = _plans(L, nranks, share)
    owned = np.concatenate([p.bridges[p.own] for p in plans])
    assert np.array_equal(owned, np.arange(3 * L ** 3))
    for p in plans:
        assert p.lattice_L == L and p.own_lo == 3 * L * p.rows[0] and p.own_hi == 3 * L * p.rows[1]
        assert np.all(np.diff(p.bridges) > 0) and np.array_equal(p.bridges, np.sort(p.bridges))
        assert p.n_local <= min(3 * L ** 3, 3 * L * L * (p.rows[1] // L - p.rows[0] // L + 3))
        for q, idx in p.recv.items():          # ghosts come from their owners' owned bridges
            other = plans[q]
            assert np.array_equal(p.bridges[idx], other.bridges[other.send[p.rank]])
        if nranks == 1:
            assert not p.recv and p.n_local == 3 * L ** 3


@pytest.mark.parametrize("L, nranks", [(6, 1), (6, 2), (8, 3), (8, 4), (7, 2), (5, 4)])
def test_rank_lattice_kernels_are_the_serial_kernels_bit_for_bit(L, nranks):
    tab = get_table(progress=False)
    ft = build_fast_path(tab, np.radians(7.0), np.radians(32.0))
    rng = np.random.default_rng(L * 10 + nranks)
    n = 3 * L ** 3
    V0 = rng.uniform(0.005, 0.05, n)
    beta = rng.uniform(0.1, 0.6, n)
    P = rng.normal(size=n)
    Dprev, Dcur, F0 = (rng.normal(size=n) * 1e-4 for _ in range(3))
    C = 0.7
    Sig = np.zeros(L ** 3)
    k.lattice_bead_sums(L, P, Sig)
    F = np.zeros(n)
    k.lattice_rhs(L, C, P, Sig, F)
    Dser, Pser = Dcur.copy(), P.copy()
    k._lattice_stage_trial(*pressure_args(ft), L, C, V0, beta, Pser, Sig, Dprev, Dser, F0, 0.4, 0.3,
                           0.2, 0.1, 1e-3)
    for p in _plans(L, nranks):
        o = p.own
        Pl = _window(p, P)
        Sl = np.full(p.beads.size, np.nan)
        pk.lattice_sums_rows(L, p.pmap, p.sum_rows, Pl, Sl)
        need = (p.sum_rows[:, None] * L + np.arange(L)).ravel()
        assert _bits(Sl[np.searchsorted(p.beads, need)], Sig[need])
        Fl = np.full(p.n_local, np.nan)
        assert pk.lattice_rhs_rows(L, p.pmap, p.rows[0], p.rows[1], C, Pl, Sl, Fl) == (-1, 0)
        assert _bits(Fl[o], F[p.own_lo:p.own_hi])
        V0l, bl, Dpl, Dcl, F0l = (_window(p, a) for a in (V0, beta, Dprev, Dcur, F0))
        bad, _ = pk.lattice_stage_trial_rows(*pressure_args(ft), tab, L, p.pmap, p.rows[0], p.rows[1],
                                             o.start, C, V0l, bl, np.zeros(p.n_local), 0.1, 0.5, Pl,
                                             Sl, Dpl, Dcl, F0l, 0.4, 0.3, 0.2, 0.1, 1e-3)
        assert bad == -1
        assert _bits(Dcl[o], Dser[p.own_lo:p.own_hi]) and _bits(Pl[o], Pser[p.own_lo:p.own_hi])


@pytest.mark.parametrize("L, nranks, share", [(9, 2, None), (9, 3, None), (12, 2, 0.45), (8, 4, None),
                                              (5, 4, None), (3, 2, None)])
def test_chunks_cut_by_rank_boundaries_sum_on_to_the_serial_sum(L, nranks, share):
    n = 3 * L ** 3
    x = np.random.default_rng(n).normal(size=n) * 10.0 ** np.random.default_rng(1).integers(-6, 6, n)
    plans = _plans(L, nranks, share)
    carry, parts = 0.0, []
    for p in plans:        # in rank order: what MPIBackend._global_partials does with messages
        c0, c1 = p.chunks
        b = p.bounds
        part = np.zeros(c1 - c0)
        xo = x[p.own_lo:p.own_hi]
        red.span_partials_sum(xo, b, c0, c1, p.own_lo, p.own_hi, carry if b[c0] < p.own_lo else 0.0,
                              part, c0)
        cut_out = b[c1] > p.own_hi
        carry = part[-1] if cut_out else 0.0
        parts.append(part[:len(part) - int(cut_out)])
    allp = np.concatenate(parts)
    assert allp.size == b.shape[0] - 1
    assert float(red.combine(allp)) == float(k.chunked_sum(x))
