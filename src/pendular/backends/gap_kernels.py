"""Numba kernels of the gap law (``bridge.gaplaw``) and its composition with the other two laws.

A run with a fast path has three bridge laws (docs/DESIGN.md, "Fast trial path"):
the S = 0 fast law over all bridges (vectorised, ``numba_kernels._fast_*``), the
gap law over the gap bridges ``FastPath.gen`` (this module: one pass over that
index list, each bridge at its *current* gap S/xi, so moving gaps need nothing
else), and the general law (``numba_kernels.general_ops``, the only kernel that
reaches the exact solver) over the sorted union of the chunks holding a volume
outside the fast law and the gap bridges the gap law cannot take (``flag``).
Later passes overwrite earlier ones, and every bridge is on exactly one law, the
same one in trial, commit and stiffness (a gap bridge in a slow chunk is the
general law's in all three). The composition is in Python, as in numba_kernels:
no fast or gap kernel links a copy of the solver path.

The gap law's results are pure functions of each bridge's inputs (no reductions
across bridges), so they do not depend on the thread count; failures are the
general law's, whose lists are increasing, and the stiffness reports the lowest
failing bridge of its three parts.
"""

from __future__ import annotations

import numpy as np
from numba import prange

from pendular._jit import pjit
from pendular.backends import numba_kernels as k
from pendular.backends.protocol import FAIL_NONE, FAIL_NONFINITE
from pendular.bridge.fastpath import unit_scale, xi_arg
from pendular.bridge.gaplaw import gap_args, gap_outside, gap_pressure, gap_state

__all__ = ["gap_pressures", "gap_trials", "gap_commits", "gap_stiffness", "trial_pressures_gap", "commit_gap",
           "stiffness_gap", "project_sliding_gap"]


@pjit
def _gap_trials(S_min, Ba, Br, Tp, y_lo, inv_hy, inv_hq, q_max, inv_hs, V_lo, V_max, idx, V0, D, cD,
                S, xi, beta, Pg):
    # the hot loop: branch-free, no flag, contiguous output (AVX2 has gathers but no scatter).
    # Fixed chunks: LLVM vectorises the inner loop, and its vector and scalar (remainder)
    # code differ in the last bits of P, so which bridges fall in a remainder must not
    # depend on the thread count; commit_gap takes its pressures from this same kernel.
    m = idx.shape[0]
    nch, size = k._nchunks(m)
    for c in prange(nch):
        for kk in range(c * size, min(m, (c + 1) * size)):
            i = idx[kk]
            ix3, ix = unit_scale(xi, i)
            Pg[kk] = gap_pressure(S_min, Ba, Br, Tp, y_lo, inv_hy, inv_hq, q_max, inv_hs, V_lo,
                                  V_max, (V0[i] + cD * D[i]) * ix3, S[i] * ix, beta[i]) * ix


@pjit
def _gap_flags(S_min, Ba, bad, y_lo, inv_hy, inv_hq, q_max, V_lo, V_max, idx, V0, D, cD, S, xi, Pg, P,
               slow, size, flag):
    for kk in prange(idx.shape[0]):
        i = idx[kk]
        ix3, ix = unit_scale(xi, i)
        o = gap_outside(S_min, Ba, bad, y_lo, inv_hy, inv_hq, q_max, V_lo, V_max,
                        (V0[i] + cD * D[i]) * ix3, S[i] * ix)
        flag[kk] = 1 if (o != 0) | (slow[i // size] != 0) else 0
        P[i] = Pg[kk]


def gap_pressures(S_min, Ba, Br, Tp, Tt, bad, y_lo, inv_hy, inv_hq, q_max, inv_hs, V_lo, V_max,
                  theta_r, theta_a, idx, V0, D, cD, S, xi, beta):
    """(len(idx),) gap-law trial pressures at V0 + cD D (no range check): the values that trial and
    commit both use, bit for bit."""
    Pg = np.empty(idx.shape[0])
    _gap_trials(S_min, Ba, Br, Tp, y_lo, inv_hy, inv_hq, q_max, inv_hs, V_lo, V_max, idx, V0, D, cD,
                S, xi, beta, Pg)
    return Pg


def gap_trials(S_min, Ba, Br, Tp, Tt, bad, y_lo, inv_hy, inv_hq, q_max, inv_hs, V_lo, V_max,
               theta_r, theta_a, idx, V0, D, cD, S, xi, beta, P, slow, size, flag):
    """P[i] = gap-law trial pressure at V0 + cD D for i = idx[k]; flag[k] = 1 where the general law
    must redo it (off the gap law, or in a chunk of ``size`` bridges with slow[c] != 0).

    S: (n,) (a network with gap bridges and contacts has per-bridge gaps). Two passes, as the
    fast law's: the vectorisable pressure loop, then the flags and the scatter into P.
    """
    Pg = gap_pressures(S_min, Ba, Br, Tp, Tt, bad, y_lo, inv_hy, inv_hq, q_max, inv_hs, V_lo, V_max,
                       theta_r, theta_a, idx, V0, D, cD, S, xi, beta)
    _gap_flags(S_min, Ba, bad, y_lo, inv_hy, inv_hq, q_max, V_lo, V_max, idx, V0, D, cD, S, xi, Pg, P,
               slow, size, flag)


@pjit
def gap_commits(S_min, Ba, Br, Tp, Tt, bad, y_lo, inv_hy, inv_hq, q_max, inv_hs, V_lo, V_max,
                theta_r, theta_a, idx, V0, D, cD, S, xi, beta, theta, mode, P, Pg, slow, size, flag):
    """V0 += cD D and the gap law's (mode, beta, theta) for i = idx[k] on the gap law, P = Pg[k] (from
    :func:`gap_pressures`, so equal to the trial's bit for bit); the others are left untouched and
    flagged as in :func:`gap_trials` (the same flags at the same volumes)."""
    sS = 1 if S.shape[0] > 1 else 0
    for kk in prange(idx.shape[0]):
        i = idx[kk]
        ix3, ix = unit_scale(xi, i)
        vn = V0[i] + cD * D[i]
        v = vn * ix3
        s = S[i * sS] * ix
        o = gap_outside(S_min, Ba, bad, y_lo, inv_hy, inv_hq, q_max, V_lo, V_max, v, s)
        f = 1 if (o != 0) | (slow[i // size] != 0) else 0
        flag[kk] = f
        if f == 0:
            md, b, th, _ = gap_state(S_min, Ba, Br, Tp, Tt, y_lo, inv_hy, inv_hq, q_max, inv_hs,
                                     V_lo, V_max, theta_r, theta_a, v, s, beta[i])
            V0[i] = vn
            beta[i] = b
            theta[i] = th
            mode[i] = md
            P[i] = Pg[kk]


@pjit
def gap_stiffness(S_min, Ba, Br, Tp, Tt, bad, y_lo, inv_hy, inv_hq, q_max, inv_hs, V_lo, V_max,
                  theta_r, theta_a, model, idx, V0, S, xi, beta, bead_a, bead_b, nb, C, rel, slow,
                  size, flag, out):
    """out[k] = w_i |dP/dV|_i by the gap law (one-sided differences at V0 (1 +- rel) about its own
    centre, as the fast law's); flag[k] = 1 where any of the three volumes is off the law."""
    sS = 1 if S.shape[0] > 1 else 0
    sC = 1 if C.shape[0] > 1 else 0
    for kk in prange(idx.shape[0]):
        i = idx[kk]
        ix3, ix = unit_scale(xi, i)
        v = V0[i]
        dv = rel * v
        s = S[i * sS] * ix
        bo = beta[i]
        pp = gap_pressure(S_min, Ba, Br, Tp, y_lo, inv_hy, inv_hq, q_max, inv_hs, V_lo, V_max,
                          (v + dv) * ix3, s, bo)
        pm = gap_pressure(S_min, Ba, Br, Tp, y_lo, inv_hy, inv_hq, q_max, inv_hs, V_lo, V_max,
                          (v - dv) * ix3, s, bo)
        p0 = gap_pressure(S_min, Ba, Br, Tp, y_lo, inv_hy, inv_hq, q_max, inv_hs, V_lo, V_max,
                          v * ix3, s, bo)
        o = (gap_outside(S_min, Ba, bad, y_lo, inv_hy, inv_hq, q_max, V_lo, V_max, (v + dv) * ix3, s)
             + gap_outside(S_min, Ba, bad, y_lo, inv_hy, inv_hq, q_max, V_lo, V_max, (v - dv) * ix3, s)
             + gap_outside(S_min, Ba, bad, y_lo, inv_hy, inv_hq, q_max, V_lo, V_max, v * ix3, s))
        flag[kk] = 1 if (o != 0) | (slow[i // size] != 0) else 0
        val = max(abs(pp - p0), abs(p0 - pm)) * ix / dv
        if model == 0:
            val *= k._weight(C, sC, nb, bead_a[i], bead_b[i])
        out[kk] = val


def _parts(fast):
    """(fast-law pressure args, gap args) of a FastPath carrying a gap law."""
    from pendular.bridge.fastpath import pressure_args

    return pressure_args(fast), gap_args(fast.gap)


def trial_pressures_gap(fast, tab, V0, D, cD, S, xi, beta, theta, theta_r, theta_a, P):
    """:func:`numba_kernels.trial_pressures_fast` with the gap law for ``fast.gen`` (``fast.gap``).

    Returns (first failing bridge or -1, code); failures are the general law's.
    """
    pa, ga = _parts(fast)
    gen = fast.gen
    n = V0.shape[0]
    x = xi_arg(xi)
    cD = float(cD)
    k._fast_pressures(*pa, V0, D, cD, x, beta, P)
    nch, size = k._nchunks(n)
    slow = k._outside_chunks(V0, D, cD, x, pa[4], nch, size)
    flag = np.zeros(gen.shape[0], np.int8)
    if gen.shape[0]:
        gap_trials(*ga, gen, V0, D, cD, S, x, beta, P, slow, size, flag)
    gout = gen[flag != 0]
    if gout.shape[0] == 0 and not slow.any():
        return -1, FAIL_NONE
    idx = k._redo_list(slow, size, n, gout)
    _, bad, code, _ = k._general(k.OP_TRIAL, tab, V0, D, cD, S, xi, beta, theta, theta_r, theta_a,
                                 P, idx=idx)
    return int(bad), int(code)


def commit_gap(fast, tab, V0, D, cD, S, xi, beta, theta, mode, theta_r, theta_a, P):
    """:func:`numba_kernels.commit_fast` with the gap law for ``fast.gen``; returns the failures.

    The gap bridges and the slow chunks get their old (V0, beta, theta) back after the
    vectorised fast-law commit; then the gap law commits the gap bridges it takes and
    the general law the rest (the same partition as :func:`trial_pressures_gap`).
    """
    from pendular.bridge.fastpath import state_args

    sa = state_args(fast)
    ga = gap_args(fast.gap)
    gen = fast.gen
    n = V0.shape[0]
    x = xi_arg(xi)
    cD = float(cD)
    nch, size = k._nchunks(n)
    slow = k._outside_chunks(V0, D, cD, x, sa[5], nch, size)
    keep_idx = k._redo_list(slow, size, n, gen)
    keep = (V0[keep_idx], beta[keep_idx], theta[keep_idx])
    k._fast_commit(*sa, V0, D, cD, x, beta, theta, mode, P)
    V0[keep_idx], beta[keep_idx], theta[keep_idx] = keep
    flag = np.zeros(gen.shape[0], np.int8)
    if gen.shape[0]:
        Pg = gap_pressures(*ga, gen, V0, D, cD, S, x, beta)
        gap_commits(*ga, gen, V0, D, cD, S, x, beta, theta, mode, P, Pg, slow, size, flag)
    gout = gen[flag != 0]
    if gout.shape[0] == 0 and not slow.any():
        return 0
    idx = k._redo_list(slow, size, n, gout)
    return int(k._general(k.OP_COMMIT, tab, V0, D, cD, S, xi, beta, theta, theta_r, theta_a, P,
                          idx=idx, mode=mode)[3])


def stiffness_gap(fast, model, tab, V0, S, xi, beta, theta, theta_r, theta_a, P0, bead_a, bead_b,
                  nb, C, rel):
    """:func:`numba_kernels.stiffness_fast` with the gap law for ``fast.gen``.

    Returns (max_i w_i |dP/dV|_i, first failing bridge or -1, code): the lowest failing
    bridge of the fast-law, gap-law and general-law parts.
    """
    pa, ga = _parts(fast)
    gen = fast.gen
    n = V0.shape[0]
    x = xi_arg(xi)
    rel = float(rel)
    nch, size = k._nchunks(n)
    slow = k._outside_chunks(V0, V0, rel, x, pa[4], nch, size)
    v, bad, code = k._fast_stiffness(*pa, int(model), V0, x, beta, bead_a, bead_b, nb, C, rel, slow,
                                     size, gen)
    v, bad, code = float(v), int(bad), int(code)
    flag = np.zeros(gen.shape[0], np.int8)
    if gen.shape[0]:
        out = np.zeros(gen.shape[0])
        gap_stiffness(*ga, int(model), gen, V0, S, x, beta, bead_a, bead_b, nb, C, rel, slow, size,
                      flag, out)
        on = flag == 0
        vals = out[on]
        if vals.shape[0]:
            fin = np.isfinite(vals)
            if not fin.all():
                first = int(gen[on][np.flatnonzero(~fin)[0]])
                if bad < 0 or first < bad:
                    bad, code = first, FAIL_NONFINITE
            v = max(v, float(np.max(np.where(fin, vals, 0.0))))
    gout = gen[flag != 0]
    if gout.shape[0] == 0 and not slow.any():
        return v, bad, code
    idx = k._redo_list(slow, size, n, gout)
    vg, bg, cg, _ = k._general(k.OP_STIFFNESS, tab, V0, V0, 0.0, S, xi, beta, theta, theta_r,
                               theta_a, P0, idx=idx, model=model, bead_a=bead_a, bead_b=bead_b, nb=nb,
                               C=C, rel=rel)
    if bg >= 0 and (bad < 0 or bg < bad):
        bad, code = int(bg), int(cg)
    return max(v, float(vg)), bad, code


@pjit
def _gap_project(S_min, Ba, Br, Tp, Tt, bad, y_lo, inv_hy, inv_hq, q_max, inv_hs, V_lo, V_max,
                 theta_r, theta_a, idx, V, S, xi, beta, theta, mode, P):
    sS = 1 if S.shape[0] > 1 else 0
    for kk in prange(idx.shape[0]):
        i = idx[kk]
        ix3, ix = unit_scale(xi, i)
        v = V[i] * ix3
        s = S[i * sS] * ix
        if mode[i] != 0 and gap_outside(S_min, Ba, bad, y_lo, inv_hy, inv_hq, q_max, V_lo, V_max,
                                        v, s) == 0:
            md, b, th, p = gap_state(S_min, Ba, Br, Tp, Tt, y_lo, inv_hy, inv_hq, q_max, inv_hs,
                                     V_lo, V_max, theta_r, theta_a, v, s,
                                     0.0 if mode[i] > 0 else 10.0)
            beta[i] = b
            theta[i] = th
            mode[i] = md
            P[i] = p * ix


def project_sliding_gap(fast, V, beta, theta, mode, P):
    """Advancing / receding gap bridges on the gap law take its sliding state at V (in place).

    As the fast law's ``project_sliding_fast`` (beta_old = 0 / 10 rad lies beyond either
    bound), at each bridge's gap ``fast.S``; gap bridges off the gap law are left as they are.
    """
    gen = fast.gen
    if gen.shape[0]:
        _gap_project(*gap_args(fast.gap), gen, V, fast.S, xi_arg(fast.xi), beta, theta, mode, P)


def kernels_cold() -> bool:
    """True when a gap-law kernel is not in numba's cache yet (``numba_kernels.kernels_cold`` lists
    only the general and fast-law kernels; a run whose bridges have gaps also compiles these)."""
    from pendular._jit import cache_is_cold

    return cache_is_cold(_gap_trials, _gap_flags, gap_commits, gap_stiffness, _gap_project)
