"""Numba kernels of the transport engine (parallel over bridges, deterministic sums).

All loops over bridges are split into a fixed number of contiguous chunks
(``_NCHUNK``) processed in ``prange``; per-chunk partial results (sums, maxima,
first failing bridge) are combined serially in chunk order. The result is then
bit-for-bit independent of the number of threads, which the bit-for-bit
restart guarantee needs.

Array shapes: ``n`` bridges, ``m`` beads. Per-bridge parameters ``S``, ``xi``
and the per-bead conductance ``C`` have length n (m) or 1 (uniform), read with a
stride of 1 or 0.

Failure codes returned with the first failing bridge index (-1 = none):
``FAIL_VOLUME`` (trial volume <= 0 or NaN), ``FAIL_TABLE`` (the hysteresis /
table kernel returned a nonzero status), ``FAIL_NONFINITE`` (a pressure or
flux that is NaN/inf).
"""

import numpy as np
from numba import prange

from pendular._jit import jit, pjit
from pendular.bridge import tables as _t
from pendular.bridge.fastpath import fast_pressure, fast_state, outside
from pendular.hysteresis import advancing_state
from pendular.hysteresis import trial_state as reference_trial_state

from pendular.backends.protocol import FAIL_NONE, FAIL_NONFINITE, FAIL_TABLE, FAIL_VOLUME

_NCHUNK = 64


# The per-bridge return mapping is pendular.hysteresis.trial_state itself (bracketed:
# one sliding lookup decides advancing, Newton only for pinned bridges); the kernels
# below inline it, so there is one implementation of the hysteresis rule.
trial_state = reference_trial_state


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
def _trial_chunk(tab, lo, hi, V0, D, cD, S, sS, xi, sX, beta, theta, theta_r, theta_a, P):
    """General-path trial of bridges lo..hi-1 into P: (first failing bridge or -1, code)."""
    for i in range(lo, hi):
        v = V0[i] + cD * D[i]
        if not np.isfinite(v):
            return i, FAIL_NONFINITE
        if not (v > 0.0):
            return i, FAIL_VOLUME
        _, _, _, p, st = trial_state(tab, v, S[i * sS], xi[i * sX], beta[i], theta[i],
                                     theta_r, theta_a)
        if st != 0:
            return i, FAIL_TABLE
        if not np.isfinite(p):
            return i, FAIL_NONFINITE
        P[i] = p
    return -1, FAIL_NONE


@pjit
def trial_pressures(tab, V0, D, cD, S, xi, beta, theta, theta_r, theta_a, P):
    """P[i] = trial pressure of bridge i at volume V0[i] + cD D[i] from its committed (beta, theta).

    Returns (first failing bridge or -1, failure code). P [gamma/R0], (n,).
    """
    n = V0.shape[0]
    sS = 1 if S.shape[0] > 1 else 0
    sX = 1 if xi.shape[0] > 1 else 0
    nch, size = _nchunks(n)
    bad = np.full(nch, -1, np.int64)
    code = np.zeros(nch, np.int64)
    for c in prange(nch):
        bad[c], code[c] = _trial_chunk(tab, c * size, min(n, (c + 1) * size), V0, D, cD, S, sS,
                                       xi, sX, beta, theta, theta_r, theta_a, P)
    return _first_bad(bad, code)


@pjit
def commit(tab, V0, D, cD, S, xi, beta, theta, mode, theta_r, theta_a, P):
    """Accept a step: V0 += cD D, and the return-mapped (mode, beta, theta, P) at the new volume.

    Call only after :func:`trial_pressures` succeeded at the same volumes (the
    trial is deterministic, so this cannot fail); returns the number of failures (0).
    """
    n = V0.shape[0]
    sS = 1 if S.shape[0] > 1 else 0
    sX = 1 if xi.shape[0] > 1 else 0
    nch, size = _nchunks(n)
    nbad = np.zeros(nch, np.int64)
    for c in prange(nch):
        for i in range(c * size, min(n, (c + 1) * size)):
            v = V0[i] + cD * D[i]
            md, b, th, p, st = trial_state(tab, v, S[i * sS], xi[i * sX], beta[i], theta[i],
                                           theta_r, theta_a)
            if st != 0:
                nbad[c] += 1
            V0[i] = v
            beta[i] = b
            theta[i] = th
            mode[i] = md
            P[i] = p
    return nbad.sum()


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


@jit
def _weight(C, sC, nb, a, b):
    """w_i = sum of C_a n_a over the two beads with n_a >= 2 (``BridgeNetwork.spectral_weight``)."""
    wa = C[a * sC] * nb[a] if nb[a] > 1 else 0.0
    wb = C[b * sC] * nb[b] if nb[b] > 1 else 0.0
    return wa + wb


@jit
def _stiffness_chunk(model, tab, lo, hi, V0, S, sS, xi, sX, beta, theta, theta_r, theta_a, P0,
                     bead_a, bead_b, nb, C, sC, rel):
    """General-path stiffness of bridges lo..hi-1: (max_i w_i |dP/dV|_i, first failing or -1, code)."""
    mx = 0.0
    for i in range(lo, hi):
        v = V0[i]
        dv = rel * v
        s_ = S[i * sS]
        x_ = xi[i * sX]
        _, _, _, pp, st1 = trial_state(tab, v + dv, s_, x_, beta[i], theta[i], theta_r, theta_a)
        _, _, _, pm, st2 = trial_state(tab, v - dv, s_, x_, beta[i], theta[i], theta_r, theta_a)
        # One-sided only at the V_max edge of the table; a neighbour volume beyond
        # the rupture gap means the bridge is at its rupture point: report it
        # (with its index) so the caller can rupture it instead of shrinking steps.
        if (st1 != 0 and st2 != 0) or st1 == _t.STATUS_RUPTURED or st2 == _t.STATUS_RUPTURED:
            return mx, i, FAIL_TABLE
        up = abs(pp - P0[i]) if st1 == 0 else 0.0
        dn = abs(P0[i] - pm) if st2 == 0 else 0.0
        k = max(up, dn) / dv
        if model == 0:
            a = bead_a[i]
            b = bead_b[i]
            k *= _weight(C, sC, nb, a, b)
        if not np.isfinite(k):
            return mx, i, FAIL_NONFINITE
        if k > mx:
            mx = k
    return mx, -1, FAIL_NONE


@pjit
def stiffness(model, tab, V0, S, xi, beta, theta, theta_r, theta_a, P0, bead_a, bead_b, nb, C, rel):
    """max_i w_i |dP/dV|_i over bridges, a bound on the spectral radius of the flux Jacobian.

    |dP/dV| is the larger of the two one-sided difference quotients at V0 (step
    rel V0), so a kink of the return mapping at the committed state (e.g. the
    steeper pinned branch of an advancing bridge) is covered; at a table edge
    only the side inside the table is used. w_i = sum of C_a n_a over the beads
    of bridge i with n_a >= 2 (network; ``BridgeNetwork.spectral_weight``) or 1
    (mean field). Returns (value, first failing bridge or -1, code).
    """
    n = V0.shape[0]
    sS = 1 if S.shape[0] > 1 else 0
    sX = 1 if xi.shape[0] > 1 else 0
    sC = 1 if C.shape[0] > 1 else 0
    nch, size = _nchunks(n)
    part = np.zeros(nch)
    bad = np.full(nch, -1, np.int64)
    code = np.zeros(nch, np.int64)
    for c in prange(nch):
        part[c], bad[c], code[c] = _stiffness_chunk(model, tab, c * size, min(n, (c + 1) * size), V0,
                                                    S, sS, xi, sX, beta, theta, theta_r, theta_a, P0,
                                                    bead_a, bead_b, nb, C, sC, rel)
    i, cd = _first_bad(bad, code)
    return part.max(), i, cd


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


@pjit
def initial_states(tab, V, S, xi, theta, beta_out, P_out):
    """Sliding bridges at contact angle theta [rad]: beta_out, P_out (n,); returns (bad, code)."""
    n = V.shape[0]
    sS = 1 if S.shape[0] > 1 else 0
    sX = 1 if xi.shape[0] > 1 else 0
    nch, size = _nchunks(n)
    bad = np.full(nch, -1, np.int64)
    code = np.zeros(nch, np.int64)
    for c in prange(nch):
        for i in range(c * size, min(n, (c + 1) * size)):
            b, p, st = advancing_state(tab, V[i], S[i * sS], xi[i * sX], theta)
            if st != 0 or not np.isfinite(p):
                bad[c] = i
                code[c] = FAIL_TABLE if st != 0 else FAIL_NONFINITE
                break
            beta_out[i] = b
            P_out[i] = p
    return _first_bad(bad, code)


# --- fast path (S = 0, xi = 1, one (theta_r, theta_a): bridge/fastpath.py) -------------------
# Same kernels as above with the per-bridge trial taken from the resampled run tables ``ft``;
# a bridge the fast path cannot handle (V outside (0, V_max]) goes through the general
# trial_state on ``tab``, so failures and their codes are those of the general path.


@jit
def _redo_chunks(slow, size, tab, V0, D, cD, S, xi, beta, theta, theta_r, theta_a, P):
    """General-path trial of every flagged chunk of ``size`` bridges: (first failing bridge or -1, code)."""
    n = V0.shape[0]
    sS = 1 if S.shape[0] > 1 else 0
    sX = 1 if xi.shape[0] > 1 else 0
    nch = slow.shape[0]
    bad = np.full(nch, -1, np.int64)
    code = np.zeros(nch, np.int64)
    for c in range(nch):
        if slow[c] != 0:
            bad[c], code[c] = _trial_chunk(tab, c * size, min(n, (c + 1) * size), V0, D, cD,
                                           S, sS, xi, sX, beta, theta, theta_r, theta_a, P)
    return _first_bad(bad, code)


@pjit
def trial_pressures_fast(G, Tp, inv_hu, inv_hs, V_max, tab, V0, D, cD, S, xi, beta, theta, theta_r,
                         theta_a, P):
    """:func:`trial_pressures` through the fast path (its tables as ``fastpath.pressure_args``).

    Returns (first failing bridge or -1, code).

    The hot loop holds only the branch-free fast pressure (finite by construction:
    finite tables, V clamped into (0, V_max]), so LLVM vectorises it; a second,
    cheap pass counts per chunk the volumes outside the fast path's range (V <= 0,
    NaN, V > V_max), and those chunks are redone by the general path, which also
    reports the failure.
    """
    n = V0.shape[0]
    nch, size = _nchunks(n)
    for c in prange(nch):
        for i in range(c * size, min(n, (c + 1) * size)):
            P[i] = fast_pressure(G, Tp, inv_hu, inv_hs, V_max, V0[i] + cD * D[i], beta[i])
    slow = _outside_chunks(V0, D, cD, V_max, nch, size)
    if not slow.any():
        return -1, FAIL_NONE
    return _redo_chunks(slow, size, tab, V0, D, cD, S, xi, beta, theta, theta_r, theta_a, P)


@pjit
def _outside_chunks(V0, D, cD, V_max, nch, size):
    """Per chunk of ``size`` bridges: number of volumes V0 + cD D the fast path cannot take."""
    n = V0.shape[0]
    slow = np.zeros(nch, np.int64)
    for c in prange(nch):
        f = 0
        for i in range(c * size, min(n, (c + 1) * size)):
            f += outside(V0[i] + cD * D[i], V_max)
        slow[c] = f
    return slow


@pjit
def commit_fast(G, Tp, Tt, inv_hu, inv_hs, V_max, ft_theta_r, ft_theta_a, tab, V0, D, cD, S, xi,
                beta, theta, mode, theta_r, theta_a, P):
    """:func:`commit` through the fast path (its tables as ``fastpath.state_args``); returns 0.

    Chunks with a volume outside the fast path's range take the general trial
    (as in :func:`trial_pressures_fast`, so both agree); the others run the
    branch-free, vectorised :func:`fastpath.fast_state`.
    """
    n = V0.shape[0]
    sS = 1 if S.shape[0] > 1 else 0
    sX = 1 if xi.shape[0] > 1 else 0
    nch, size = _nchunks(n)
    slow = _outside_chunks(V0, D, cD, V_max, nch, size)
    # the committed angles of chunks the general path must redo (rare), before the flat loop
    # below overwrites them; a flat prange over all bridges is what LLVM vectorises (chunked
    # loops with a per-chunk branch ran ~1.7x slower)
    nslow = 0
    for c in range(nch):
        nslow += 1 if slow[c] != 0 else 0
    keep_beta = np.empty(nslow * size)
    keep_theta = np.empty(nslow * size)
    m = 0
    for c in range(nch):
        if slow[c] != 0:
            for i in range(c * size, min(n, (c + 1) * size)):
                keep_beta[m * size + i - c * size] = beta[i]
                keep_theta[m * size + i - c * size] = theta[i]
            m += 1
    for i in prange(n):
        v = V0[i] + cD * D[i]
        md, b, th, p = fast_state(G, Tp, Tt, inv_hu, inv_hs, V_max, ft_theta_r, ft_theta_a, v,
                                  beta[i])
        V0[i] = v
        beta[i] = b
        theta[i] = th
        mode[i] = md
        P[i] = p
    nbad = 0
    m = 0
    for c in range(nch):
        if slow[c] != 0:
            for i in range(c * size, min(n, (c + 1) * size)):
                md, b, th, p, st = trial_state(tab, V0[i], S[i * sS], xi[i * sX],
                                               keep_beta[m * size + i - c * size],
                                               keep_theta[m * size + i - c * size], theta_r, theta_a)
                nbad += 1 if st != 0 else 0
                beta[i] = b
                theta[i] = th
                mode[i] = md
                P[i] = p
            m += 1
    return nbad


@pjit
def project_sliding_fast(G, Tp, Tt, inv_hu, inv_hs, V_max, ft_theta_r, ft_theta_a, V, beta, theta,
                         mode, P):
    """Bridges with mode +1 / -1 (and V in (0, V_max]) take the fast path's sliding state at V.

    beta_old = 0 / 10 rad lies beyond either bound, so :func:`fastpath.fast_state` returns
    the advancing / receding bridge itself (mode unchanged).
    """
    for i in prange(V.shape[0]):
        v = V[i]
        if mode[i] != 0 and v > 0.0 and v <= V_max:
            md, b, th, p = fast_state(G, Tp, Tt, inv_hu, inv_hs, V_max, ft_theta_r, ft_theta_a, v,
                                      0.0 if mode[i] > 0 else 10.0)
            beta[i] = b
            theta[i] = th
            mode[i] = md
            P[i] = p


_BLOCK = 512


@pjit
def stiffness_fast(G, Tp, inv_hu, inv_hs, V_max, model, tab, V0, S, xi, beta, theta, theta_r,
                   theta_a, P0, bead_a, bead_b, nb, C, rel):
    """:func:`stiffness` through the fast path (tables as ``fastpath.pressure_args``).

    Same bound; the three trial pressures per bridge (V0 and V0 (1 +- rel), the
    centre from the same fast trial so that a table-error-sized offset of P0 is
    not divided by dV) come from the vectorised :func:`fastpath.fast_pressure`,
    written per block of bridges to a small buffer whose maximum is then taken
    (a reduction inside the loop stops LLVM from vectorising it). Chunks with a
    volume outside the fast path's range use the general path.
    Returns (value, first failing bridge or -1, code).
    """
    n = V0.shape[0]
    sS = 1 if S.shape[0] > 1 else 0
    sX = 1 if xi.shape[0] > 1 else 0
    sC = 1 if C.shape[0] > 1 else 0
    nch, size = _nchunks(n)
    slow = _outside_chunks(V0, V0, rel, V_max, nch, size)   # V0 (1 + rel) <= V_max
    part = np.zeros(nch)
    bad = np.full(nch, -1, np.int64)
    code = np.zeros(nch, np.int64)
    for c in prange(nch):
        lo = c * size
        hi = min(n, (c + 1) * size)
        if slow[c] != 0:
            part[c], bad[c], code[c] = _stiffness_chunk(model, tab, lo, hi, V0, S, sS, xi, sX, beta,
                                                        theta, theta_r, theta_a, P0, bead_a, bead_b,
                                                        nb, C, sC, rel)
            continue
        buf = np.empty(_BLOCK)
        mx = 0.0
        for b0 in range(lo, hi, _BLOCK):
            m = min(_BLOCK, hi - b0)
            for j in range(m):
                i = b0 + j
                v = V0[i]
                dv = rel * v
                bo = beta[i]
                pp = fast_pressure(G, Tp, inv_hu, inv_hs, V_max, v + dv, bo)
                pm = fast_pressure(G, Tp, inv_hu, inv_hs, V_max, v - dv, bo)
                p0 = fast_pressure(G, Tp, inv_hu, inv_hs, V_max, v, bo)
                buf[j] = max(abs(pp - p0), abs(p0 - pm)) / dv
            if model == 0:
                for j in range(m):
                    a = bead_a[b0 + j]
                    b = bead_b[b0 + j]
                    buf[j] *= _weight(C, sC, nb, a, b)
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


@pjit
def lattice_bead_sums(L, P, Sigma):
    """Sigma[c] = sum of P over the 6 bridges of bead c (own +x/+y/+z, then -x, -y, -z). (L^3,)."""
    L2 = L * L
    for x in prange(L):
        xm = _wrap_down(x, L)
        for y in range(L):
            ym = _wrap_down(y, L)
            row = x * L2 + y * L
            rx = xm * L2 + y * L
            ry = x * L2 + ym * L
            for z in range(L):
                c = row + z
                zm = _wrap_down(z, L)
                Sigma[c] = ((P[3 * c] + P[3 * c + 1] + P[3 * c + 2])
                            + (P[3 * (rx + z)] + P[3 * (ry + z) + 1] + P[3 * (row + zm) + 2]))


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


@pjit
def lattice_rhs(L, C, P, Sigma, F):
    """F = dV/dt = C (Sigma_a - 6 P_i) + C (Sigma_b - 6 P_i) on the lattice; returns (bad, code)."""
    L2 = L * L
    flag = np.zeros(L2, np.int64)
    for r in prange(L2):
        row, rx, ry = _lattice_row(r, L)
        bad = 0
        for z in range(L):
            i = 3 * (row + z)
            f0, f1, f2 = _lattice_fluxes(C, P, Sigma, row, rx, ry, z, L)
            F[i] = f0
            F[i + 1] = f1
            F[i + 2] = f2
            bad += 0 if np.isfinite(f0 + f1 + f2) else 1
        flag[r] = bad
    for r in range(L2):
        if flag[r] != 0:
            for j in range(3 * r * L, 3 * (r + 1) * L):    # the first non-finite flux of that row
                if not np.isfinite(F[j]):
                    return j, FAIL_NONFINITE
    return -1, FAIL_NONE


@pjit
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
    L2 = L * L
    slow = np.zeros(L2, np.int64)
    for r in prange(L2):
        # one z row of beads (x, y) = divmod(r, L) and its 3 L contiguous bridges: first the
        # stage update (scalar, streams), then the trial over the same bridges while they are
        # in L1. This split vectorises the trial (AVX gathers); one loop doing both did not
        # (measured 55 vs 21 M bridges/s on one core). The range check of the new volumes
        # rides on the scalar loop (a separate pass cost ~8 % of the stage at L = 100).
        row, rx, ry = _lattice_row(r, L)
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
            out += (outside(V0[i] + d0, V_max) + outside(V0[i + 1] + d1, V_max)
                    + outside(V0[i + 2] + d2, V_max))
        slow[r] = out
        for i in range(3 * row, 3 * row + 3 * L):
            P[i] = fast_pressure(G, Tp, inv_hu, inv_hs, V_max, V0[i] + Dcur[i], beta[i])
    if not slow.any():
        return -1, FAIL_NONE
    return _redo_chunks(slow, 3 * L, tab, V0, Dcur, 1.0, np.zeros(1), np.ones(1), beta, theta,
                        theta_r, theta_a, P)
