"""Rank-local kernels: the fused RKC stage + fast trial on owned bridges (general incidence),
and the lattice kernels on a rank's owned z rows (lattice row plans).

The serial lattice run fuses the stage and the next trial (``numba_kernels.lattice_stage_trial``);
a rank's owned bridges are not a full periodic lattice, so they would run the two general
kernels in turn (one more pass over the arrays: measured 1.19x slower on one rank at L = 60).
This is the same fusion over blocks of owned bridges with the general flux
(``numba_kernels._flux`` on local bead indices), so every value is the serial one: the flux
and the increment are the same expressions, the pressure the same ``fast_pressure``.
"""

import numpy as np
from numba import prange

from pendular._jit import jit, pjit
from pendular.backends import numba_kernels as k
from pendular.backends.protocol import FAIL_NONE, FAIL_NONFINITE
from pendular.bridge.fastpath import fast_pressure, outside, pressure_work

__all__ = ["stage_trial_fast_own", "lattice_sums_rows", "lattice_rhs_rows", "lattice_stage_trial_rows",
           "sum_row", "stage_trial_row"]

_BLOCK = 1024


@pjit
def stage_trial_fast_own(G, Tp, inv_hu, inv_hs, V_max, tab, bead_a, bead_b, nb, C, V0, beta, theta,
                         theta_r, theta_a, P, Sigma, Dprev, Dcur, F0, mu, nu, mut, gt, h):
    """Dcur <- mu Dprev + nu Dcur + h (mut F(P) + gt F0), then P <- fast trial at V0 + Dcur.

    Per block: the stage (scalar) then the trial of the same bridges (vectorised); a block
    with a volume outside (0, V_max] (a non-finite increment included) is redone on the
    general path, which reports the failure. Returns (first failing bridge or -1, code).
    """
    n = V0.shape[0]
    sC = 1 if C.shape[0] > 1 else 0
    nblk = (n + _BLOCK - 1) // _BLOCK
    slow = np.zeros(max(nblk, 1), np.int64)
    for c in prange(nblk):
        lo = c * _BLOCK
        hi = min(n, lo + _BLOCK)
        out = 0
        for i in range(lo, hi):
            f = k._flux(0, i, bead_a, bead_b, nb, C, sC, P, Sigma, 0.0, 0.0)
            d = mu * Dprev[i] + nu * Dcur[i] + h * (mut * f + gt * F0[i])
            Dcur[i] = d
            out += outside(V0[i] + d, V_max)
        slow[c] = out
        for i in range(lo, hi):
            P[i] = fast_pressure(G, Tp, inv_hu, inv_hs, V_max, V0[i] + Dcur[i], beta[i])
    if not slow.any():
        return -1, FAIL_NONE
    return k._redo_chunks(slow, _BLOCK, tab, V0, Dcur, 1.0, np.zeros(1), np.ones(1), beta, theta,
                          theta_r, theta_a, P)


# --- the lattice kernels on a rank's rows (decompose.make_plans(..., lattice_rows=True)) -----
# The serial lattice kernels (numba_kernels.lattice_bead_sums, lattice_rhs, lattice_stage_trial)
# loop over z rows r = x L + y of 3 L contiguous bridges; here the same per-row work runs over
# the rank's rows, on the local window of whole x planes: a global bead x L^2 + (y L + z) is
# local bead pmap[x] L^2 + (y L + z). The row offsets come from the serial _lattice_row
# (global, periodic) and are mapped into the window, so every value (the fluxes, the stage
# increments, the blocked fast trial) is the serial one bit for bit.


@jit
def _local_bead(b, L2, pmap):
    """Window bead of the global bead b (its x plane through pmap)."""
    x = b // L2
    return pmap[x] * L2 + (b - x * L2)


@jit
def _rows_up(r, L, pmap):
    """Local first beads of global row r and of its +x and +y rows (``_lattice_row`` in the window)."""
    row, rx, ry = k._lattice_row(r, L)
    L2 = L * L
    return _local_bead(row, L2, pmap), _local_bead(rx, L2, pmap), _local_bead(ry, L2, pmap)


@jit
def _rows_down(r, L, pmap):
    """Local first beads of global row r and of its -x and -y rows (the bead sums' neighbours)."""
    x = r // L
    y = r - x * L
    L2 = L * L
    return (_local_bead(r * L, L2, pmap), _local_bead(k._wrap_down(x, L) * L2 + y * L, L2, pmap),
            _local_bead(x * L2 + k._wrap_down(y, L) * L, L2, pmap))


# the row bodies are the serial kernels' own (one loop body for both)
sum_row = k._lattice_sum_row
stage_trial_row = k._lattice_stage_trial_row


@pjit
def lattice_sums_rows(L, pmap, rows, P, Sigma):
    """Sigma of the beads of the global rows ``rows`` (local window arrays)."""
    for j in prange(rows.shape[0]):
        row, rx, ry = _rows_down(rows[j], L, pmap)
        sum_row(L, P, Sigma, row, rx, ry)


@pjit
def lattice_rhs_rows(L, pmap, r0, r1, C, P, Sigma, F):
    """F = dV/dt on the bridges of global rows r0..r1-1; returns (first local non-finite or -1, code)."""
    nr = r1 - r0
    flag = np.zeros(max(nr, 1), np.int64)
    for j in prange(nr):
        row, rx, ry = _rows_up(r0 + j, L, pmap)
        flag[j] = k._lattice_rhs_row(L, C, P, Sigma, F, row, rx, ry)
    for j in range(nr):
        if flag[j] != 0:
            row, _, _ = _rows_up(r0 + j, L, pmap)
            for i in range(3 * row, 3 * row + 3 * L):
                if not np.isfinite(F[i]):
                    return i, FAIL_NONFINITE
    return -1, FAIL_NONE


@pjit
def _lattice_stage_trial_rows(G, Tp, inv_hu, inv_hs, V_max, L, pmap, r0, r1, C, V0, beta, P, Sigma,
                              Dprev, Dcur, F0, mu, nu, mut, gt, h):
    """Per owned row (global r0..r1-1): :func:`stage_trial_row`; its count of volumes outside."""
    nr = r1 - r0
    slow = np.zeros(max(nr, 1), np.int64)
    nblk = (nr + L - 1) // L
    for b in prange(nblk):
        # work arrays of the blocked trial, once per L rows (the serial kernel: once per x plane)
        vb = np.empty(3 * L)
        wf, wi = pressure_work(3 * L)
        for j in range(b * L, min(nr, (b + 1) * L)):
            row, rx, ry = _rows_up(r0 + j, L, pmap)
            slow[j] = stage_trial_row(G, Tp, inv_hu, inv_hs, V_max, L, C, V0, beta, P, Sigma, Dprev,
                                      Dcur, F0, mu, nu, mut, gt, h, row, rx, ry, vb, wf, wi)
    return slow


def lattice_stage_trial_rows(G, Tp, inv_hu, inv_hs, V_max, tab, L, pmap, r0, r1, first, C, V0, beta,
                             theta, theta_r, theta_a, P, Sigma, Dprev, Dcur, F0, mu, nu, mut, gt, h):
    """``numba_kernels.lattice_stage_trial`` on the owned rows r0..r1-1 of a rank's window.

    ``first``: the local index of the first owned bridge (row r0). A row with a volume outside
    the fast law is redone by the general law, as serially (whole rows). Returns (first failing
    local bridge or -1, code).
    """
    slow = _lattice_stage_trial_rows(G, Tp, inv_hu, inv_hs, V_max, int(L), pmap, int(r0), int(r1),
                                     float(C), V0, beta, P, Sigma, Dprev, Dcur, F0, float(mu),
                                     float(nu), float(mut), float(gt), float(h))
    if not slow.any():
        return -1, FAIL_NONE
    nown = 3 * int(L) * (int(r1) - int(r0))
    idx = k._redo_list(slow, 3 * int(L), nown, k._NOIDX) + int(first)
    _, bad, code, _ = k._general(k.OP_TRIAL, tab, V0, Dcur, 1.0, k._S0, k._XI1, beta, theta, theta_r,
                                 theta_a, P, idx=idx)
    return int(bad), int(code)
