"""Numba kernels of the transport engine (parallel over bridges, deterministic sums).

All loops over bridges are split into a fixed number of contiguous chunks
(``_NCHUNK``) processed in ``prange``; per-chunk partial results (sums, maxima,
first failing bridge) are combined serially in chunk order. The result is then
bit-for-bit independent of the number of threads, which the bit-for-bit
restart guarantee needs.

Array shapes: ``n`` bridges, ``m`` beads. Per-bridge parameters ``S``, ``xi``
and the per-bead conductance ``C`` have length n (m) or 1 (uniform), read with a
stride of 1 or 0.

Two bridge laws (docs/DESIGN.md, "Fast trial path"):

- the *general law* (the bridge table, any S and xi, the exact solver inside its
  band): :func:`general_ops`, the one kernel that reaches the exact solver. Every
  general-law operation (trial, commit, stiffness, initial state) is an ``op`` of
  it over all bridges or over an index list, so numba/LLVM compile the solver
  path once instead of once per kernel (compile time of a first run);
- the *fast law* (``bridge.fastpath``: the resampled S = 0 tables under Derjaguin
  scaling): branch-free, vectorised loops over all bridges (``_fast_*``,
  ``lattice_stage_trial``) that never call the general law. Their results for the
  general-law bridges of the run (``FastPath.gen``) and for the chunks holding a
  volume outside the fast law's range are overwritten afterwards by
  :func:`general_ops` over the merged index list (:func:`_redo_list`). The two
  are composed in Python (``*_fast`` below): a numba call of general_ops from a
  fast kernel would link a copy of the solver into it again.

Failure codes returned with the first failing bridge index (-1 = none):
``FAIL_VOLUME`` (trial volume <= 0 or NaN), ``FAIL_TABLE`` (the hysteresis /
table kernel returned a nonzero status), ``FAIL_NONFINITE`` (a pressure or
flux that is NaN/inf).
"""

import numpy as np
from numba import prange

from pendular._jit import jit, pjit
from pendular.bridge import tables as _t
from pendular.bridge.fastpath import (fast_pressure_block, fast_state, outside,
                                      pressure_work, unit_scale, xi_arg)
from pendular.hysteresis import trial_state as reference_trial_state

from pendular.backends.protocol import FAIL_NONE, FAIL_NONFINITE, FAIL_TABLE, FAIL_VOLUME

_NCHUNK = 64

# The per-bridge return mapping is pendular.hysteresis.trial_state itself (bracketed:
# one sliding lookup decides advancing, Newton only for pinned bridges); general_ops
# inlines it, so there is one implementation of the general-law hysteresis rule.
trial_state = reference_trial_state

#: general_ops operations
OP_TRIAL = 0        # P[i] = trial pressure at V0[i] + cD D[i]
OP_COMMIT = 1       # V0[i] += cD D[i] and the return-mapped (mode, beta, theta, P)
OP_STIFFNESS = 2    # max_i w_i |dP/dV|_i at V0
OP_INITIAL = 3      # sliding bridges at theta_a (beta, P)

_NOIDX = np.zeros(0, np.int64)
_NOMODE = np.zeros(1, np.int8)
_NOINT = np.zeros(1, np.int32)
_NOF = np.zeros(1)
_S0 = np.zeros(1)
_XI1 = np.ones(1)


@jit
def _nchunks(n):
    """Number of chunks and chunk length for n items (fixed partition)."""
    nch = _NCHUNK if n >= _NCHUNK else max(n, 1)
    return nch, (n + nch - 1) // nch


@jit
def _first_bad(bad, code):
    """First failing index over chunks (chunks are ordered by bridge index)."""
    for c in range(bad.shape[0]):
        if bad[c] >= 0:
            return bad[c], code[c]
    return -1, FAIL_NONE


@jit
def _weight(C, sC, nb, a, b):
    """w_i = sum of C_a n_a over the two beads with n_a >= 2 (``BridgeNetwork.spectral_weight``)."""
    wa = C[a * sC] * nb[a] if nb[a] > 1 else 0.0
    wb = C[b * sC] * nb[b] if nb[b] > 1 else 0.0
    return wa + wb


# --- the general law: one kernel, one compiled copy of the exact-solver path ----------------


@jit
def _general_chunk(op, tab, idx, use_all, lo, hi, V0, D, cD, S, sS, xi, sX, beta, theta, mode,
                   theta_r, theta_a, P, model, bead_a, bead_b, nb, C, sC, rel):
    """``op`` on the bridges k = lo..hi-1 of the list (i = k, or idx[k]).

    Returns (maximum for OP_STIFFNESS, first failing bridge or -1, code, number of
    failures). Trial and stiffness stop at the first failure of the chunk; commit
    and initial states go on and count (initial states stop too).

    Every op goes through the one call of ``trial_state`` below (LLVM may inline a
    callee at each call site, so each site can cost a copy of the solver path): the
    stiffness evaluates its two neighbour volumes in a loop, and the initial
    sliding bridge at theta_a is the return mapping from beta_old = 0 with
    theta_r = theta_a (beta(V, S, theta_a) > 0 = beta_old: advancing, the same
    sliding lookup as ``hysteresis.advancing_state``).
    """
    mx = 0.0
    nbad = 0
    for k in range(lo, hi):
        i = k if use_all else idx[k]
        s_ = S[i * sS]
        x_ = xi[i * sX]
        v = V0[i]
        dv = 0.0
        ne = 1
        bo = 0.0
        to = theta_a
        tr = theta_a
        if op == OP_TRIAL or op == OP_COMMIT:
            v = V0[i] + cD * D[i]
            if op == OP_TRIAL:
                if not np.isfinite(v):
                    return mx, i, FAIL_NONFINITE, 1
                if not (v > 0.0):
                    return mx, i, FAIL_VOLUME, 1
        elif op == OP_STIFFNESS:
            dv = rel * v
            ne = 2
        if op != OP_INITIAL:
            bo = beta[i]
            to = theta[i]
            tr = theta_r
        md = 0
        b = 0.0
        th = 0.0
        p1 = 0.0
        p2 = 0.0
        st1 = 0
        st2 = 0
        for e in range(ne):
            ve = v + dv if e == 0 else v - dv
            md_, b_, th_, p_, st_ = trial_state(tab, ve, s_, x_, bo, to, tr, theta_a)
            if e == 0:
                md, b, th, p1, st1 = md_, b_, th_, p_, st_
            else:
                p2, st2 = p_, st_
        if op == OP_TRIAL:
            if st1 != 0:
                return mx, i, FAIL_TABLE, 1
            if not np.isfinite(p1):
                return mx, i, FAIL_NONFINITE, 1
            P[i] = p1
        elif op == OP_COMMIT:
            if st1 != 0:
                nbad += 1
            V0[i] = v
            beta[i] = b
            theta[i] = th
            mode[i] = md
            P[i] = p1
        elif op == OP_STIFFNESS:
            # One-sided only at the V_max edge of the table; a neighbour volume beyond
            # the rupture gap means the bridge is at its rupture point: report it
            # (with its index) so the caller can rupture it instead of shrinking steps.
            if (st1 != 0 and st2 != 0) or st1 == _t.STATUS_RUPTURED or st2 == _t.STATUS_RUPTURED:
                return mx, i, FAIL_TABLE, 1
            up = abs(p1 - P[i]) if st1 == 0 else 0.0
            dn = abs(P[i] - p2) if st2 == 0 else 0.0
            kk = max(up, dn) / dv
            if model == 0:
                kk *= _weight(C, sC, nb, bead_a[i], bead_b[i])
            if not np.isfinite(kk):
                return mx, i, FAIL_NONFINITE, 1
            if kk > mx:
                mx = kk
        else:   # OP_INITIAL
            if st1 != 0 or not np.isfinite(p1):
                return mx, i, (FAIL_TABLE if st1 != 0 else FAIL_NONFINITE), 1
            beta[i] = b
            P[i] = p1
    return mx, -1, FAIL_NONE, nbad


@pjit
def general_ops(op, tab, idx, use_all, V0, D, cD, S, xi, beta, theta, mode, theta_r, theta_a, P,
                model, bead_a, bead_b, nb, C, rel):
    """The general law's ``op`` (``OP_*``) on every bridge (``use_all``) or on the bridges ``idx``.

    ``idx``: int64, increasing, so the first failure in chunk order is the lowest
    failing bridge. Returns (maximum for OP_STIFFNESS, first failing bridge or
    -1, code, number of failures).
    """
    m = V0.shape[0] if use_all else idx.shape[0]
    sS = 1 if S.shape[0] > 1 else 0
    sX = 1 if xi.shape[0] > 1 else 0
    sC = 1 if C.shape[0] > 1 else 0
    nch, size = _nchunks(m)
    part = np.zeros(nch)
    bad = np.full(nch, -1, np.int64)
    code = np.zeros(nch, np.int64)
    cnt = np.zeros(nch, np.int64)
    for c in prange(nch):
        part[c], bad[c], code[c], cnt[c] = _general_chunk(
            op, tab, idx, use_all, c * size, min(m, (c + 1) * size), V0, D, cD, S, sS, xi, sX,
            beta, theta, mode, theta_r, theta_a, P, model, bead_a, bead_b, nb, C, sC, rel)
    i, cd = _first_bad(bad, code)
    return part.max(), i, cd, cnt.sum()


def _general(op, tab, V0, D, cD, S, xi, beta, theta, theta_r, theta_a, P, idx=None, mode=_NOMODE,
             model=1, bead_a=_NOINT, bead_b=_NOINT, nb=_NOINT, C=_NOF, rel=0.0):
    use_all = idx is None
    return general_ops(op, tab, _NOIDX if use_all else idx, use_all, V0, D, float(cD), S, xi, beta,
                       theta, mode, float(theta_r), float(theta_a), P, int(model), bead_a, bead_b,
                       nb, C, float(rel))


@jit
def _redo_chunks(slow, size, tab, V0, D, cD, S, xi, beta, theta, theta_r, theta_a, P):
    """General-law trial of every flagged chunk of ``size`` bridges, called from numba: (first failing
    bridge or -1, code).

    For fused kernels outside this module (``parallel.kernels``): a numba caller links its own
    copy of the solver path through this; Python callers use :func:`general_ops` over
    :func:`_redo_list` instead.
    """
    n = V0.shape[0]
    sS = 1 if S.shape[0] > 1 else 0
    sX = 1 if xi.shape[0] > 1 else 0
    noidx = np.zeros(0, np.int64)     # (module-level arrays are read-only constants in numba)
    nomode = np.zeros(1, np.int8)
    noint = np.zeros(1, np.int32)
    first = -1
    fcode = FAIL_NONE
    for c in range(slow.shape[0]):
        if slow[c] != 0:
            _, bad, code, _ = _general_chunk(OP_TRIAL, tab, noidx, True, c * size,
                                             min(n, (c + 1) * size), V0, D, cD, S, sS, xi, sX, beta,
                                             theta, nomode, theta_r, theta_a, P, 1, noint, noint,
                                             noint, np.zeros(1), 0, 0.0)
            if bad >= 0 and first < 0:
                first, fcode = bad, code
    return first, fcode


#: compile time [s, one core] of a first set-up B run (L = 20, t_end = 0.01: 112 s CPU in all, cold cache)
COMPILE_S = 100


def kernels_cold() -> bool:
    """True when the general-law kernel or a fast-law kernel is not in numba's cache yet."""
    from pendular._jit import cache_is_cold

    return cache_is_cold(general_ops, _fast_pressures, _fast_commit, _lattice_stage_trial)


def trial_pressures(tab, V0, D, cD, S, xi, beta, theta, theta_r, theta_a, P):
    """P[i] = trial pressure of bridge i at volume V0[i] + cD D[i] from its committed (beta, theta).

    General law. Returns (first failing bridge or -1, failure code). P [gamma/R0], (n,).
    """
    _, bad, code, _ = _general(OP_TRIAL, tab, V0, D, cD, S, xi, beta, theta, theta_r, theta_a, P)
    return int(bad), int(code)


def commit(tab, V0, D, cD, S, xi, beta, theta, mode, theta_r, theta_a, P):
    """Accept a step: V0 += cD D, and the return-mapped (mode, beta, theta, P) at the new volume.

    General law. Call only after :func:`trial_pressures` succeeded at the same
    volumes (the trial is deterministic, so this cannot fail); returns the number
    of failures (0).
    """
    return int(_general(OP_COMMIT, tab, V0, D, cD, S, xi, beta, theta, theta_r, theta_a, P,
                        mode=mode)[3])


def stiffness(model, tab, V0, S, xi, beta, theta, theta_r, theta_a, P0, bead_a, bead_b, nb, C, rel):
    """max_i w_i |dP/dV|_i over bridges, a bound on the spectral radius of the flux Jacobian.

    |dP/dV| is the larger of the two one-sided difference quotients at V0 (step
    rel V0), so a kink of the return mapping at the committed state (e.g. the
    steeper pinned branch of an advancing bridge) is covered; at a table edge
    only the side inside the table is used. w_i = sum of C_a n_a over the beads
    of bridge i with n_a >= 2 (network; ``BridgeNetwork.spectral_weight``) or 1
    (mean field). General law. Returns (value, first failing bridge or -1, code).
    """
    v, bad, code, _ = _general(OP_STIFFNESS, tab, V0, V0, 0.0, S, xi, beta, theta, theta_r, theta_a,
                               P0, model=model, bead_a=bead_a, bead_b=bead_b, nb=nb, C=C, rel=rel)
    return float(v), int(bad), int(code)


def initial_states(tab, V, S, xi, theta, beta_out, P_out):
    """Sliding bridges at contact angle theta [rad]: beta_out, P_out (n,); returns (bad, code)."""
    _, bad, code, _ = _general(OP_INITIAL, tab, V, V, 0.0, S, xi, beta_out, beta_out, theta, theta,
                               P_out)
    return int(bad), int(code)


@pjit
def bead_sums(a_ptr, b_ptr, b_perm, P, Sigma):
    """Sigma[a] = sum of P over the bridges on bead a (gather, fixed order). (m,)."""
    m = Sigma.shape[0]
    for a in prange(m):
        s = 0.0
        for i in range(a_ptr[a], a_ptr[a + 1]):
            s += P[i]
        for k in range(b_ptr[a], b_ptr[a + 1]):
            s += P[b_perm[k]]
        Sigma[a] = s


@pjit
def chunked_sum(x):
    """Sum of x in a fixed chunk order (deterministic)."""
    n = x.shape[0]
    nch, size = _nchunks(n)
    part = np.zeros(nch)
    for c in prange(nch):
        s = 0.0
        for i in range(c * size, min(n, (c + 1) * size)):
            s += x[i]
        part[c] = s
    tot = 0.0
    for c in range(nch):
        tot += part[c]
    return tot


@jit
def _flux(model, i, bead_a, bead_b, nb, C, sC, P, Sigma, Pbar, CNc):
    """dV_i/dt: network (model 0) C_a(Sigma_a - n_a P_i) + C_b(Sigma_b - n_b P_i); mean field (1) C<N_c>(<P> - P_i)."""
    if model == 0:
        a = bead_a[i]
        b = bead_b[i]
        p = P[i]
        return C[a * sC] * (Sigma[a] - nb[a] * p) + C[b * sC] * (Sigma[b] - nb[b] * p)
    return CNc * (Pbar - P[i])


@pjit
def rhs(model, bead_a, bead_b, nb, C, P, Sigma, Pbar, CNc, F):
    """F = dV/dt from pressures P and bead sums Sigma (or the mean <P> for the mean field). (n,).

    Returns (first bridge with a non-finite flux or -1, code).
    """
    n = P.shape[0]
    sC = 1 if C.shape[0] > 1 else 0
    nch, size = _nchunks(n)
    bad = np.full(nch, -1, np.int64)
    code = np.zeros(nch, np.int64)
    for c in prange(nch):
        for i in range(c * size, min(n, (c + 1) * size)):
            f = _flux(model, i, bead_a, bead_b, nb, C, sC, P, Sigma, Pbar, CNc)
            if not np.isfinite(f) and bad[c] < 0:
                bad[c] = i
                code[c] = FAIL_NONFINITE
            F[i] = f
    return _first_bad(bad, code)


@pjit
def stage(model, bead_a, bead_b, nb, C, P, Sigma, Pbar, CNc, Dprev, Dcur, F0, mu, nu, mut, gt, h):
    """One Runge-Kutta-Chebyshev stage on volume increments, in place in Dcur.

    Dcur <- mu Dprev + nu Dcur + h (mut F(P) + gt F0), with F(P) the flux from the
    pressures P at the previous stage (fused: no flux array is stored).
    Returns (first bridge with a non-finite increment or -1, code).
    """
    n = P.shape[0]
    sC = 1 if C.shape[0] > 1 else 0
    nch, size = _nchunks(n)
    bad = np.full(nch, -1, np.int64)
    code = np.zeros(nch, np.int64)
    for c in prange(nch):
        for i in range(c * size, min(n, (c + 1) * size)):
            f = _flux(model, i, bead_a, bead_b, nb, C, sC, P, Sigma, Pbar, CNc)
            d = mu * Dprev[i] + nu * Dcur[i] + h * (mut * f + gt * F0[i])
            if not np.isfinite(d) and bad[c] < 0:
                bad[c] = i
                code[c] = FAIL_NONFINITE
            Dcur[i] = d
    return _first_bad(bad, code)


@pjit
def rkc_error_sq(V0, D, F0, F1, h, atol, rtol):
    """Sum over bridges of (est_i / (atol + rtol max(|y_n|, |y_n+1|)))^2, RKC2 error estimate.

    est = (12 (y_n - y_n+1) + 6 h (F(y_n) + F(y_n+1))) / 15 (Sommeijer, Shampine &
    Verwer, J. Comput. Appl. Math. 88, 315 (1998)), with y_n+1 - y_n = D.
    """
    n = V0.shape[0]
    nch, size = _nchunks(n)
    part = np.zeros(nch)
    for c in prange(nch):
        s = 0.0
        for i in range(c * size, min(n, (c + 1) * size)):
            est = (-12.0 * D[i] + 6.0 * h * (F0[i] + F1[i])) / 15.0
            w = atol + rtol * max(abs(V0[i]), abs(V0[i] + D[i]))
            r = est / w
            s += r * r
        part[c] = s
    tot = 0.0
    for c in range(nch):
        tot += part[c]
    return tot


# --- the fast law (bridge/fastpath.py: S = 0 under Derjaguin scaling, one (theta_r, theta_a)) --
# Vectorised loops over all bridges, then general_ops over the general-law bridges and the
# chunks with a volume outside the fast law (so failures and their codes are the general
# law's). ``xi`` as ``fastpath.xi_arg`` gives it: a float (uniform) or an (n,) array.


@jit
def _redo_list(slow, size, n, gen):
    """Increasing union of ``gen`` and the bridges of every chunk c (of ``size``) with slow[c] != 0."""
    m = 0
    for c in range(slow.shape[0]):
        if slow[c] != 0:
            m += min(n, (c + 1) * size) - c * size
    out = np.empty(m + gen.shape[0], np.int64)
    k = 0
    g = 0
    for c in range(slow.shape[0]):
        lo = c * size
        hi = min(n, (c + 1) * size)
        while g < gen.shape[0] and gen[g] < lo:
            out[k] = gen[g]
            k += 1
            g += 1
        if slow[c] != 0:
            for i in range(lo, hi):
                out[k] = i
                k += 1
            while g < gen.shape[0] and gen[g] < hi:
                g += 1
    while g < gen.shape[0]:
        out[k] = gen[g]
        k += 1
        g += 1
    return out[:k]


@pjit
def _outside_chunks(V0, D, cD, xi, V_max, nch, size):
    """Per chunk of ``size`` bridges: number of volumes (V0 + cD D) / xi^3 the fast law cannot take."""
    n = V0.shape[0]
    slow = np.zeros(nch, np.int64)
    for c in prange(nch):
        f = 0
        for i in range(c * size, min(n, (c + 1) * size)):
            ix3, _ = unit_scale(xi, i)
            f += outside((V0[i] + cD * D[i]) * ix3, V_max)
        slow[c] = f
    return slow


#: bridges per block of the blocked fast-law loops (work arrays of a few kB, in L1)
_BLOCK = 512


@pjit
def _fast_pressures(G, Tp, inv_hu, inv_hs, V_max, V0, D, cD, xi, beta, P):
    """P[i] = fast-law trial pressure at V0[i] + cD D[i] (no range check: see fast_pressure).

    Per block: the unit-sphere volumes, :func:`fastpath.fast_pressure_block`, then the
    Derjaguin factor (the values of ``fast_pressure(...) * ix``, bit for bit)."""
    n = V0.shape[0]
    nch, size = _nchunks(n)
    for c in prange(nch):
        vb = np.empty(_BLOCK)
        wf, wi = pressure_work(_BLOCK)
        hi = min(n, (c + 1) * size)
        for b0 in range(c * size, hi, _BLOCK):
            m = min(_BLOCK, hi - b0)
            for q in range(m):
                ix3, _ = unit_scale(xi, b0 + q)
                vb[q] = (V0[b0 + q] + cD * D[b0 + q]) * ix3
            fast_pressure_block(G, Tp, inv_hu, inv_hs, V_max, m, vb, beta, b0, P, b0, wf, wi)
            for q in range(m):
                _, ix = unit_scale(xi, b0 + q)
                P[b0 + q] = P[b0 + q] * ix


def trial_pressures_fast(G, Tp, inv_hu, inv_hs, V_max, tab, V0, D, cD, S, xi, beta, theta, theta_r,
                         theta_a, P, gen=_NOIDX):
    """:func:`trial_pressures` through the fast law (its tables as ``fastpath.pressure_args``).

    ``gen``: the general-law bridges (``FastPath.gen``). Returns (first failing bridge or -1, code).

    The hot loop holds only the branch-free fast pressure (finite by construction:
    finite tables, V clamped into (0, V_max]), so LLVM vectorises it; a second,
    cheap pass counts per chunk the volumes outside the fast law's range (V <= 0,
    NaN, V > V_max), and those chunks and the general-law bridges are redone by
    the general law, which also reports the failure.
    """
    n = V0.shape[0]
    x = xi_arg(xi)
    _fast_pressures(G, Tp, inv_hu, inv_hs, V_max, V0, D, float(cD), x, beta, P)
    nch, size = _nchunks(n)
    slow = _outside_chunks(V0, D, float(cD), x, V_max, nch, size)
    if gen.shape[0] == 0 and not slow.any():
        return -1, FAIL_NONE
    idx = _redo_list(slow, size, n, gen)
    _, bad, code, _ = _general(OP_TRIAL, tab, V0, D, cD, S, xi, beta, theta, theta_r, theta_a, P,
                               idx=idx)
    return int(bad), int(code)


@pjit
def _fast_commit(G, Tp, Tt, inv_hu, inv_hs, V_max, ft_theta_r, ft_theta_a, V0, D, cD, xi, beta, theta,
                 mode, P):
    # a flat prange over all bridges is what LLVM vectorises (chunked loops with a per-chunk
    # branch ran ~1.7x slower)
    for i in prange(V0.shape[0]):
        v = V0[i] + cD * D[i]
        ix3, ix = unit_scale(xi, i)
        md, b, th, p = fast_state(G, Tp, Tt, inv_hu, inv_hs, V_max, ft_theta_r, ft_theta_a, v * ix3,
                                  beta[i])
        V0[i] = v
        beta[i] = b
        theta[i] = th
        mode[i] = md
        P[i] = p * ix


def commit_fast(G, Tp, Tt, inv_hu, inv_hs, V_max, ft_theta_r, ft_theta_a, tab, V0, D, cD, S, xi,
                beta, theta, mode, theta_r, theta_a, P, gen=_NOIDX):
    """:func:`commit` through the fast law (its tables as ``fastpath.state_args``); returns the failures.

    The general-law bridges and the chunks with a volume outside the fast law's
    range (as in :func:`trial_pressures_fast`, so both agree) are committed by the
    general law from their old state, kept aside before the vectorised
    :func:`fastpath.fast_state` loop overwrites it.
    """
    n = V0.shape[0]
    x = xi_arg(xi)
    nch, size = _nchunks(n)
    slow = _outside_chunks(V0, D, float(cD), x, V_max, nch, size)
    idx = _NOIDX if gen.shape[0] == 0 and not slow.any() else _redo_list(slow, size, n, gen)
    keep = (V0[idx], beta[idx], theta[idx]) if idx.shape[0] else None
    _fast_commit(G, Tp, Tt, inv_hu, inv_hs, V_max, ft_theta_r, ft_theta_a, V0, D, float(cD), x, beta,
                 theta, mode, P)
    if keep is None:
        return 0
    V0[idx], beta[idx], theta[idx] = keep
    return int(_general(OP_COMMIT, tab, V0, D, cD, S, xi, beta, theta, theta_r, theta_a, P, idx=idx,
                        mode=mode)[3])


@pjit
def _fast_project(G, Tp, Tt, inv_hu, inv_hs, V_max, ft_theta_r, ft_theta_a, V, xi, beta, theta, mode,
                  P):
    for i in prange(V.shape[0]):
        ix3, ix = unit_scale(xi, i)
        v = V[i] * ix3
        if mode[i] != 0 and v > 0.0 and v <= V_max:
            md, b, th, p = fast_state(G, Tp, Tt, inv_hu, inv_hs, V_max, ft_theta_r, ft_theta_a, v,
                                      0.0 if mode[i] > 0 else 10.0)
            beta[i] = b
            theta[i] = th
            mode[i] = md
            P[i] = p * ix


def project_sliding_fast(G, Tp, Tt, inv_hu, inv_hs, V_max, ft_theta_r, ft_theta_a, V, beta, theta,
                         mode, P, xi=_NOF + 1.0, gen=_NOIDX):
    """Fast-law bridges with mode +1 / -1 (and V / xi^3 in (0, V_max]) take its sliding state at V.

    beta_old = 0 / 10 rad lies beyond either bound, so :func:`fastpath.fast_state` returns
    the advancing / receding bridge itself (mode unchanged). The general-law bridges
    ``gen`` are left as they are.
    """
    keep = (beta[gen], theta[gen], mode[gen], P[gen]) if gen.shape[0] else None
    _fast_project(G, Tp, Tt, inv_hu, inv_hs, V_max, ft_theta_r, ft_theta_a, V, xi_arg(xi), beta,
                  theta, mode, P)
    if keep is not None:
        beta[gen], theta[gen], mode[gen], P[gen] = keep


@pjit
def _fast_stiffness(G, Tp, inv_hu, inv_hs, V_max, model, V0, xi, beta, bead_a, bead_b, nb, C, rel,
                    slow, size, gen):
    """Fast-law part of :func:`stiffness_fast`: (max, first failing or -1, code) over the chunks
    with slow[c] == 0, the general-law bridges ``gen`` left out."""
    n = V0.shape[0]
    sC = 1 if C.shape[0] > 1 else 0
    nch = slow.shape[0]
    part = np.zeros(nch)
    bad = np.full(nch, -1, np.int64)
    code = np.zeros(nch, np.int64)
    for c in prange(nch):
        lo = c * size
        hi = min(n, (c + 1) * size)
        if slow[c] != 0:
            continue
        g = np.searchsorted(gen, lo)
        buf = np.empty(_BLOCK)
        vb = np.empty((3, _BLOCK))
        pb = np.empty((3, _BLOCK))
        wf, wi = pressure_work(_BLOCK)
        mx = 0.0
        for b0 in range(lo, hi, _BLOCK):
            m = min(_BLOCK, hi - b0)
            for j in range(m):
                i = b0 + j
                ix3, _ = unit_scale(xi, i)
                v = V0[i]
                dv = rel * v
                vb[0, j] = (v + dv) * ix3
                vb[1, j] = (v - dv) * ix3
                vb[2, j] = v * ix3
            for e in range(3):      # V0 (1 + rel), V0 (1 - rel), V0: blocked fast pressures
                fast_pressure_block(G, Tp, inv_hu, inv_hs, V_max, m, vb[e], beta, b0, pb[e], 0,
                                    wf, wi)
            for j in range(m):
                i = b0 + j
                _, ix = unit_scale(xi, i)
                dv = rel * V0[i]
                pp = pb[0, j]
                pm = pb[1, j]
                p0 = pb[2, j]
                buf[j] = max(abs(pp - p0), abs(p0 - pm)) * ix / dv
            if model == 0:
                for j in range(m):
                    buf[j] *= _weight(C, sC, nb, bead_a[b0 + j], bead_b[b0 + j])
            while g < gen.shape[0] and gen[g] < b0 + m:
                buf[gen[g] - b0] = 0.0
                g += 1
            for j in range(m):
                k = buf[j]
                if not np.isfinite(k) and bad[c] < 0:
                    bad[c] = b0 + j
                    code[c] = FAIL_NONFINITE
                if k > mx:
                    mx = k
        part[c] = mx
    i, cd = _first_bad(bad, code)
    return part.max(), i, cd


def stiffness_fast(G, Tp, inv_hu, inv_hs, V_max, model, tab, V0, S, xi, beta, theta, theta_r,
                   theta_a, P0, bead_a, bead_b, nb, C, rel, gen=_NOIDX):
    """:func:`stiffness` through the fast law (tables as ``fastpath.pressure_args``).

    Same bound; the three trial pressures per bridge (V0 and V0 (1 +- rel), the
    centre from the same fast trial so that a table-error-sized offset of P0 is
    not divided by dV) come from the vectorised :func:`fastpath.fast_pressure`,
    written per block of bridges to a small buffer whose maximum is then taken
    (a reduction inside the loop stops LLVM from vectorising it). The general-law
    bridges and the chunks with a volume outside the fast law's range use the
    general law. Returns (value, first failing bridge or -1, code).
    """
    n = V0.shape[0]
    x = xi_arg(xi)
    nch, size = _nchunks(n)
    slow = _outside_chunks(V0, V0, float(rel), x, V_max, nch, size)   # V0 (1 + rel) <= V_max
    v, bad, code = _fast_stiffness(G, Tp, inv_hu, inv_hs, V_max, int(model), V0, x, beta, bead_a,
                                   bead_b, nb, C, float(rel), slow, size, gen)
    if gen.shape[0] == 0 and not slow.any():
        return float(v), int(bad), int(code)
    idx = _redo_list(slow, size, n, gen)
    vg, bg, cg, _ = _general(OP_STIFFNESS, tab, V0, V0, 0.0, S, xi, beta, theta, theta_r, theta_a,
                             P0, idx=idx, model=model, bead_a=bead_a, bead_b=bead_b, nb=nb, C=C,
                             rel=rel)
    if bg >= 0 and (bad < 0 or bg < bad):
        bad, code = bg, cg
    return float(max(v, vg)), int(bad), int(code)


# --- implicit cubic lattice (network.CubicLattice), uniform conductance C -------------------
# Bead c = (x L + y) L + z; bridge 3 c + k joins c to its +x/+y/+z neighbour (k = 0/1/2), so
# every bead has n_a = 6 bridges. The loops run over x planes (prange), y rows and z, which
# makes every bead-sum access a contiguous stream (no index arrays, no gathers); the
# per-plane flags play the role of the chunks above (fixed partition: thread-count
# independent results).


@jit
def _wrap_up(x, L):
    return x + 1 if x < L - 1 else 0


@jit
def _wrap_down(x, L):
    return x - 1 if x > 0 else L - 1


@jit
def _lattice_sum_row(L, P, Sigma, row, rx, ry):
    """Sigma of the L beads row..row+L-1: own +x/+y/+z bridges, then the -x (first bead rx),
    -y (ry) and -z bridges. The one row body of the serial and the rank-local bead sums."""
    for z in range(L):
        c = row + z
        zm = _wrap_down(z, L)
        Sigma[c] = ((P[3 * c] + P[3 * c + 1] + P[3 * c + 2])
                    + (P[3 * (rx + z)] + P[3 * (ry + z) + 1] + P[3 * (row + zm) + 2]))


@pjit
def lattice_bead_sums(L, P, Sigma):
    """Sigma[c] = sum of P over the 6 bridges of bead c (own +x/+y/+z, then -x, -y, -z). (L^3,)."""
    L2 = L * L
    for x in prange(L):
        xm = _wrap_down(x, L)
        for y in range(L):
            ym = _wrap_down(y, L)
            _lattice_sum_row(L, P, Sigma, x * L2 + y * L, xm * L2 + y * L, x * L2 + ym * L)


@jit
def _lattice_row(r, L):
    """First bead of z row r = x L + y, and the first beads of its +x and +y neighbour rows."""
    x = r // L
    y = r - x * L
    L2 = L * L
    return r * L, _wrap_up(x, L) * L2 + y * L, _wrap_up(y, L) * L + x * L2


@jit
def _lattice_fluxes(C, P, Sigma, row, rx, ry, z, L):
    """dV/dt of the +x/+y/+z bridges of bead row + z: C (Sigma_a - 6 P_i) + C (Sigma_b - 6 P_i)."""
    c = row + z
    i = 3 * c
    sa = Sigma[c]
    p0 = P[i]
    p1 = P[i + 1]
    p2 = P[i + 2]
    return (C * ((sa - 6.0 * p0) + (Sigma[rx + z] - 6.0 * p0)),
            C * ((sa - 6.0 * p1) + (Sigma[ry + z] - 6.0 * p1)),
            C * ((sa - 6.0 * p2) + (Sigma[row + _wrap_up(z, L)] - 6.0 * p2)))


@jit
def _lattice_rhs_row(L, C, P, Sigma, F, row, rx, ry):
    """F of the 3 L bridges of one z row (first bead ``row``, its +x / +y rows ``rx`` / ``ry``);
    returns the number of its beads with a non-finite flux. The one row body of the serial and
    the rank-local rhs."""
    bad = 0
    for z in range(L):
        i = 3 * (row + z)
        f0, f1, f2 = _lattice_fluxes(C, P, Sigma, row, rx, ry, z, L)
        F[i] = f0
        F[i + 1] = f1
        F[i + 2] = f2
        bad += 0 if np.isfinite(f0 + f1 + f2) else 1
    return bad


@pjit
def lattice_rhs(L, C, P, Sigma, F):
    """F = dV/dt = C (Sigma_a - 6 P_i) + C (Sigma_b - 6 P_i) on the lattice; returns (bad, code)."""
    L2 = L * L
    flag = np.zeros(L2, np.int64)
    for r in prange(L2):
        row, rx, ry = _lattice_row(r, L)
        flag[r] = _lattice_rhs_row(L, C, P, Sigma, F, row, rx, ry)
    for r in range(L2):
        if flag[r] != 0:
            for j in range(3 * r * L, 3 * (r + 1) * L):    # the first non-finite flux of that row
                if not np.isfinite(F[j]):
                    return j, FAIL_NONFINITE
    return -1, FAIL_NONE


@jit
def _lattice_stage_trial_row(G, Tp, inv_hu, inv_hs, V_max, L, C, V0, beta, P, Sigma, Dprev, Dcur, F0,
                             mu, nu, mut, gt, h, row, rx, ry, vb, wf, wi):
    """The RKC stage and the blocked fast trial of the 3 L bridges of one z row (first bead
    ``row``, its +x / +y rows ``rx`` / ``ry``); returns the number of new volumes outside the
    fast law. The one row body of the serial and the rank-local fused stage."""
    # first the stage update (streams), then the trial over the same bridges while they are
    # in L1, as a block (fastpath.fast_pressure_block: its split loops vectorise the square
    # roots and the sigma division). The range check of the new volumes rides on the stage
    # loop (a separate pass cost ~8 % of the stage at L = 100).
    out = 0
    for z in range(L):
        i = 3 * (row + z)
        f0, f1, f2 = _lattice_fluxes(C, P, Sigma, row, rx, ry, z, L)
        d0 = mu * Dprev[i] + nu * Dcur[i] + h * (mut * f0 + gt * F0[i])
        d1 = mu * Dprev[i + 1] + nu * Dcur[i + 1] + h * (mut * f1 + gt * F0[i + 1])
        d2 = mu * Dprev[i + 2] + nu * Dcur[i + 2] + h * (mut * f2 + gt * F0[i + 2])
        Dcur[i] = d0
        Dcur[i + 1] = d1
        Dcur[i + 2] = d2
        v0 = V0[i] + d0
        v1 = V0[i + 1] + d1
        v2 = V0[i + 2] + d2
        vb[3 * z] = v0
        vb[3 * z + 1] = v1
        vb[3 * z + 2] = v2
        out += outside(v0, V_max) + outside(v1, V_max) + outside(v2, V_max)
    fast_pressure_block(G, Tp, inv_hu, inv_hs, V_max, 3 * L, vb, beta, 3 * row, P, 3 * row, wf, wi)
    return out


@pjit
def _lattice_stage_trial(G, Tp, inv_hu, inv_hs, V_max, L, C, V0, beta, P, Sigma, Dprev, Dcur, F0, mu,
                         nu, mut, gt, h):
    """The vectorised part of :func:`lattice_stage_trial`: per z row, the number of new volumes
    outside the fast law (those rows are redone by the general law)."""
    L2 = L * L
    slow = np.zeros(L2, np.int64)
    for x in prange(L):
        # per x plane: the work arrays of the blocked trial, allocated once for its L rows
        vb = np.empty(3 * L)
        wf, wi = pressure_work(3 * L)
        for r in range(x * L, (x + 1) * L):
            row, rx, ry = _lattice_row(r, L)
            slow[r] = _lattice_stage_trial_row(G, Tp, inv_hu, inv_hs, V_max, L, C, V0, beta, P, Sigma,
                                               Dprev, Dcur, F0, mu, nu, mut, gt, h, row, rx, ry, vb,
                                               wf, wi)
    return slow


def lattice_stage_trial(G, Tp, inv_hu, inv_hs, V_max, tab, L, C, V0, beta, theta, theta_r, theta_a,
                        P, Sigma, Dprev, Dcur, F0, mu, nu, mut, gt, h):
    """RKC stage and the next trial pressures in one pass over the lattice bridges.

    Dcur <- mu Dprev + nu Dcur + h (mut F(P) + gt F0), F(P) from the pressures P and
    bead sums Sigma of the previous stage (as :func:`stage`), then P <- trial
    pressure at V0 + Dcur (as :func:`trial_pressures_fast`): one read of the bridge
    arrays instead of two. A z row with a volume outside the fast path, a
    non-finite increment included, is redone by the general path (which reports
    the failure).
    Returns (first failing bridge or -1, code).
    """
    slow = _lattice_stage_trial(G, Tp, inv_hu, inv_hs, V_max, int(L), float(C), V0, beta, P, Sigma,
                                Dprev, Dcur, F0, float(mu), float(nu), float(mut), float(gt), float(h))
    if not slow.any():
        return -1, FAIL_NONE
    idx = _redo_list(slow, 3 * L, V0.shape[0], _NOIDX)
    _, bad, code, _ = _general(OP_TRIAL, tab, V0, Dcur, 1.0, _S0, _XI1, beta, theta, theta_r, theta_a,
                               P, idx=idx)
    return int(bad), int(code)
