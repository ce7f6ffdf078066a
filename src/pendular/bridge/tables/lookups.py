"""The lookup kernels (numba): sliding, pinned and rupture lookups, scalar and over arrays.

Kernels return a status (``STATUS_*`` of :mod:`pendular.bridge.tables.spec`, 0 = ok;
values 0.0 otherwise, never NaN). Lookups at S > 0 inside the exact band go to
the exact solver (:mod:`pendular.bridge.profile`). The general-S array lookups
run in blocks of points (:func:`_sliding_block`).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba.core import types as nbtypes
from numba.extending import overload

from pendular._jit import jit, pjit
from pendular.bridge import profile as _exact
from pendular.bridge._interp import stencil, tensor_sum3, tensor_sum3_pair, weights
from pendular.bridge.tables.evaluate import (_beta_ref, _check_inputs, _dln_beta_ref_dx, _eval, _eval_values,
                                             _in_band, _needs_exact, _pscale, _sstar_eval, _sum2v, _swx_consts,
                                             _swx_w, _tmap)
from pendular.bridge.tables.spec import (_NEWTON_MAXIT, _NEWTON_TOL, _QRT_TWO_PI_INV, _R_TOL, _SQRT_TWO_PI_INV,
                                         _X_TOL, STATUS_BETA_RANGE, STATUS_NO_CONVERGENCE, STATUS_OK,
                                         STATUS_RUPTURED, STATUS_THETA_ABOVE, STATUS_THETA_BELOW, STATUS_V_RANGE)
from pendular.errors import DomainError


@jit
def _exact_status(code):
    """Table status for a status of the exact solver (profile.OK / BEYOND_RUPTURE / other)."""
    if code == _exact.OK:
        return STATUS_OK
    if code == _exact.BEYOND_RUPTURE:
        return STATUS_RUPTURED
    return STATUS_NO_CONVERGENCE


@jit
def _sliding_exact(V, S, theta):
    """(P, beta, status) of the sliding bridge from the exact solver (inside the band)."""
    o = _exact.sliding_nb(V, S, theta)
    st = _exact_status(int(o[0]))
    if st != STATUS_OK:
        return 0.0, 0.0, st
    return o[1], o[2], STATUS_OK


_FD_REL = 1e-6  # relative volume step of the exact dP/dV in the band (solver P good to ~1e-11)


@jit
def _sliding_dPdV_exact(V, S, theta):
    """(P, dP/dV, status) from the exact solver: central difference in V, one-sided where
    V - h has ruptured (S* grows with V, so V + h never has)."""
    o = _exact.sliding_nb(V, S, theta)
    st = _exact_status(int(o[0]))
    if st != STATUS_OK:
        return 0.0, 0.0, st
    h = _FD_REL * V
    op = _exact.sliding_nb(V + h, S, theta)
    om = _exact.sliding_nb(V - h, S, theta)
    if op[0] != _exact.OK:
        return 0.0, 0.0, STATUS_NO_CONVERGENCE
    if om[0] == _exact.OK:
        return o[1], (op[1] - om[1]) / (2.0 * h), STATUS_OK
    return o[1], (op[1] - o[1]) / h, STATUS_OK


@jit
def _pinned_dPdV_exact(tab, V, S, beta):
    """(theta, P~, dP~/dV at fixed S, beta, status) from the exact pinned solver."""
    th, P, st = _pinned_exact(tab, V, S, beta)
    if st != STATUS_OK:
        return 0.0, 0.0, 0.0, st
    h = _FD_REL * V
    op = _exact.pinned_nb(V + h, S, beta)
    om = _exact.pinned_nb(V - h, S, beta)
    if op[0] != _exact.OK:
        return 0.0, 0.0, 0.0, STATUS_NO_CONVERGENCE
    if om[0] == _exact.OK:
        return th, P, (op[1] - om[1]) / (2.0 * h), STATUS_OK
    return th, P, (op[1] - P) / h, STATUS_OK


@jit
def sliding_lookup(tab, V, S, theta):
    """Sliding bridge P(V,S,theta) [gamma/R] and beta(V,S,theta) [rad]: returns (P, beta, status).

    V in R^3, S in R (unit spheres), theta in rad. status != 0 -> P = beta = 0.
    """
    st = _check_inputs(tab, V, S, theta)
    if st != STATUS_OK:
        return 0.0, 0.0, st
    x = math.log(V)
    if S > 0.0 and _needs_exact(tab, x, S, theta):
        return _sliding_exact(V, S, theta)
    return _sliding_table(tab, V, x, S, theta)


@jit
def sliding_lookup_s0(tab, V, theta):
    """:func:`sliding_lookup` at S = 0 (touching spheres; never needs the exact solver).

    Without the exact branch the function stays small enough for LLVM to inline and
    vectorise the loops over bridges that call it (the lattice runs).
    """
    st = _check_inputs(tab, V, 0.0, theta)
    if st != STATUS_OK:
        return 0.0, 0.0, st
    st, pv, bv = _eval_values(tab, math.log(V), 0.0, theta)
    if st != STATUS_OK:
        return 0.0, 0.0, st
    # D = sqrt(2/pi) V^(1/2), beta_ref = (2/pi)^(1/4) V^(1/4): one V^(1/4) instead of
    # three more square roots and a division (the lattice runs live on this path)
    e = math.sqrt(math.sqrt(V))
    return pv / (_SQRT_TWO_PI_INV * e * e), _QRT_TWO_PI_INV * e * (1.0 + e * bv), STATUS_OK


@jit
def _sliding_table(tab, V, x, S, theta):
    """(P, beta, status) interpolated from the table at x = ln V; inputs already checked."""
    st, pv, bv = _eval_values(tab, x, S, theta)
    if st != STATUS_OK:
        return 0.0, 0.0, st
    e = math.sqrt(math.sqrt(V))
    if S == 0.0:
        # D = sqrt(2/pi) V^(1/2), beta_ref = (2/pi)^(1/4) V^(1/4): one V^(1/4) instead of
        # three more square roots and a division (the lattice runs live on this path)
        return pv / (_SQRT_TWO_PI_INV * e * e), _QRT_TWO_PI_INV * e * (1.0 + e * bv), STATUS_OK
    return pv / _pscale(V, S), _beta_ref(V, S) * (1.0 + e * bv), STATUS_OK


@jit
def sliding_dPdV(tab, V, S, theta):
    """Sliding bridge P and dP/dV at fixed S, theta [gamma/R^4]: returns (P, dPdV, status)."""
    st = _check_inputs(tab, V, S, theta)
    if st != STATUS_OK:
        return 0.0, 0.0, st
    x = math.log(V)
    if S > 0.0 and _needs_exact(tab, x, S, theta):
        return _sliding_dPdV_exact(V, S, theta)
    st, pv, bv, px, bx, pt, bt = _eval(tab, x, S, theta)
    if st != STATUS_OK:
        return 0.0, 0.0, st
    d = _pscale(V, S)
    # P = p_hat/D, dD/dx = (V/pi)/D
    return pv / d, (px - pv * V / (math.pi * d * d)) / (d * V), STATUS_OK


@jit
def rupture_lookup(tab, V, theta):
    """Exact rupture gap S*(V, theta) [R] of the sliding bridge: returns (S_star, status).

    Only inside the table's V range (no small-volume continuation: S*/V^(1/3) has
    no closed-form limit; Willett's 1 + theta/2 is an approximation of it).
    """
    st = _check_inputs(tab, V, 0.0, theta)
    if st != STATUS_OK:
        return 0.0, st
    x = math.log(V)
    if x < tab.x0 - _X_TOL * (1.0 + abs(tab.x0)):
        return 0.0, STATUS_V_RANGE
    if x < tab.x0:
        x = tab.x0
    if _in_band(tab, x, _tmap(tab, theta)[0]):
        o = _exact.rupture_nb(V, theta)
        st = _exact_status(int(o[0]))
        return (o[7], st) if st == STATUS_OK else (0.0, st)
    sh, _, _ = _sstar_eval(tab, x, theta)
    return sh * math.exp(x / 3.0), STATUS_OK


@jit
def _pinned_core(tab, V, S, beta, theta_guess):
    """Safeguarded Newton for c_hat(x, S, theta) = c_hat(beta): (theta, status, p, p_x, p_t, c_x, c_t)."""
    x = math.log(V)
    target = (beta / _beta_ref(V, S) - 1.0) / math.sqrt(math.sqrt(V))
    lo = tab.t0
    hi = tab.t_max
    th = theta_guess
    if not (th >= lo):
        th = lo if th < lo else 0.5 * (lo + hi)
    if th > hi:
        th = hi
    lo_ruptured = False
    hi_ruptured = False
    lo_done = False   # table edges already evaluated (each is looked at once at most)
    hi_done = False
    for _ in range(_NEWTON_MAXIT):
        if th <= tab.t0:
            lo_done = True
        if th >= tab.t_max:
            hi_done = True
        st, pv, bv, px, bx, pt, bt = _eval(tab, x, S, th)
        if st == STATUS_RUPTURED:
            # Valid contact angles are those with S*(theta) >= S: above th where S* grows
            # with theta (below the branch crossing theta_c(V)), below it where S* falls.
            if _sstar_eval(tab, x, th)[2] >= 0.0:
                lo = th
                lo_ruptured = True
            else:
                hi = th
                hi_ruptured = True
            if hi - lo < _NEWTON_TOL:
                return th, STATUS_RUPTURED, 0.0, 0.0, 0.0, 0.0, 0.0
            th = 0.5 * (lo + hi)
            continue
        g = bv - target
        if g > 0.0:
            if th >= tab.t_max:
                return th, STATUS_THETA_ABOVE, pv, px, pt, bx, bt
            lo = th
            lo_ruptured = False
        else:
            if th <= tab.t0 and g < 0.0:
                return th, STATUS_THETA_BELOW, pv, px, pt, bx, bt
            hi = th
            hi_ruptured = False
        if g == 0.0:
            return th, STATUS_OK, pv, px, pt, bx, bt
        new = th - g / bt if bt < 0.0 else np.nan
        if not (new > lo and new < hi):
            if new >= hi and hi == tab.t_max and not hi_done and not hi_ruptured:
                new = hi      # root may lie above the table: look at its edge
            elif new <= lo and lo == tab.t0 and not lo_done and not lo_ruptured:
                new = lo
            else:
                new = 0.5 * (lo + hi)
        if abs(new - th) < _NEWTON_TOL:
            if (lo_ruptured and th - lo < 4.0 * _NEWTON_TOL) or (hi_ruptured and hi - th < 4.0 * _NEWTON_TOL):
                # the bracket closed on a rupture edge: the root lies where no bridge exists
                return th, STATUS_RUPTURED, 0.0, 0.0, 0.0, 0.0, 0.0
            return th, STATUS_OK, pv, px, pt, bx, bt
        th = new
    return th, STATUS_NO_CONVERGENCE, 0.0, 0.0, 0.0, 0.0, 0.0


@jit
def _check_pinned(tab, V, S, beta):
    st = _check_inputs(tab, V, S, tab.t0)
    if st != STATUS_OK:
        return st
    if not (beta > 0.0) or not (beta < np.inf):
        return STATUS_BETA_RANGE
    return STATUS_OK


@jit
def pinned_lookup(tab, V, S, beta, theta_guess):
    """Pinned bridge theta(V,S,beta) [rad] and P~(V,S,beta) [gamma/R]: returns (theta, P, status).

    Inverts beta(V, S, theta) = beta in theta (safeguarded Newton from theta_guess).
    Status 1/2: the root lies below/above the table's theta range; theta is then
    the range edge and P its pressure (the hysteresis caller reads this as
    "receding"/"advancing"). Other statuses return theta = P = 0.
    """
    st = _check_pinned(tab, V, S, beta)
    if st != STATUS_OK:
        return 0.0, 0.0, st
    th, st, pv, _, _, _, _ = _pinned_core(tab, V, S, beta, theta_guess)
    if S > 0.0 and st == STATUS_OK and _needs_exact(tab, math.log(V), S, th):
        return _pinned_exact(tab, V, S, beta)
    if st != STATUS_OK and st != STATUS_THETA_BELOW and st != STATUS_THETA_ABOVE:
        return 0.0, 0.0, st
    return th, pv / _pscale(V, S), st


@jit
def _pinned_exact(tab, V, S, beta):
    """(theta, P, status) of the pinned bridge from the exact solver (inside the band)."""
    o = _exact.pinned_nb(V, S, beta)
    st = _exact_status(int(o[0]))
    if st != STATUS_OK:
        return 0.0, 0.0, st
    if not (tab.t0 <= o[3] <= tab.t_max):
        return 0.0, 0.0, STATUS_NO_CONVERGENCE  # the band lies well inside the theta range
    return o[3], o[1], STATUS_OK


@jit
def pinned_dPdV(tab, V, S, beta, theta_guess):
    """Pinned bridge theta, P~ and dP~/dV at fixed S, beta [gamma/R^4]: (theta, P, dPdV, status).

    dP~/dV = dP/dV|theta - dP/dtheta|V * (dbeta/dV|theta) / (dbeta/dtheta|V).
    """
    st = _check_pinned(tab, V, S, beta)
    if st != STATUS_OK:
        return 0.0, 0.0, 0.0, st
    th, st, pv, px, pt, bx, bt = _pinned_core(tab, V, S, beta, theta_guess)
    if S > 0.0 and st == STATUS_OK and _needs_exact(tab, math.log(V), S, th):
        return _pinned_dPdV_exact(tab, V, S, beta)
    if st != STATUS_OK and st != STATUS_THETA_BELOW and st != STATUS_THETA_ABOVE:
        return 0.0, 0.0, 0.0, st
    d = _pscale(V, S)
    e = math.sqrt(math.sqrt(V))
    cv = (beta / _beta_ref(V, S) - 1.0) / e
    # ln beta = ln beta_ref + ln(1 + e c) held fixed: solve for dtheta/dx
    num = _dln_beta_ref_dx(V, S) * (1.0 + e * cv) / e + 0.25 * cv + bx
    dth_dx = -num / bt if bt != 0.0 else 0.0
    return th, pv / d, (px + pt * dth_dx - pv * V / (math.pi * d * d)) / (d * V), st


def _pb_sums(tab, ix, iq, it, wx, wq, wt):
    """(p_hat, c_hat): the 64-point sums of p and b, from ``tab.pb`` when the table has it."""
    raise NotImplementedError("numba-only (overloaded below)")


@overload(_pb_sums, jit_options={"cache": True})
def _pb_sums_nb(tab, ix, iq, it, wx, wq, wt):
    if isinstance(tab.types[tab.fields.index("pb")], nbtypes.Array):
        return lambda tab, ix, iq, it, wx, wq, wt: tensor_sum3_pair(tab.pb, ix, iq, it, wx, wq, wt)
    return lambda tab, ix, iq, it, wx, wq, wt: (tensor_sum3(tab.p, ix, iq, it, wx, wq, wt),
                                                tensor_sum3(tab.b, ix, iq, it, wx, wq, wt))


@jit
def _log1p_via_log(a):
    """ln(1 + a) for a >= 0 from ``log`` (Goldberg's correction: exact for the rounding of 1 + a).

    A few ulp like math.log1p, at about half its cost here (glibc's log1p is the
    slowest call of a general-S lookup; measured 1.61 -> 1.31 s for 1e7 on one core).
    """
    u = 1.0 + a
    return a if u == 1.0 else math.log(u) * (a / (u - 1.0))


_BLOCK = 256
"""Points per block of the general-S array kernels (their scratch stays in L1)."""

_STATUS_DEFERRED = -1  # internal: a block left this point to the exact solver


@jit
def _sstar_znodes(tab):
    """exp(-x_k/3) at the x nodes x_k of the S* grid (the z weights of :func:`_swx` as V^(1/3) times these)."""
    n = tab.s.shape[0]
    zn = np.empty(n)
    for k in range(n):
        zn[k] = math.exp(-(tab.x0 + k * tab.hxs) / 3.0)
    return zn


@jit
def _sliding_deferred(V, S, theta, P, beta, status, with_beta, i):
    """The exact-solver lookup of point i that :func:`_sliding_block` deferred."""
    p, b, st = _sliding_exact(V[i], S[i], theta[i])
    P[i] = p
    if with_beta:
        beta[i] = b
    status[i] = st


@jit
def _sliding_block(tab, swc, V, S, theta, lo, hi, P, beta, status, with_beta):
    """P, beta (if ``with_beta``) and status of points lo..hi-1 into the output arrays.

    The value of :func:`sliding_lookup`, evaluated in three passes over the block
    instead of one point at a time: (1) checks, ln V, the x and theta stencils and
    T = ln(1 + S/sqrt(V)); (2) S* and q; (3) the two 64-point sums. One point's
    chain of dependent transcendentals and table reads is long (~300 cycles), so
    a loop over whole points runs latency-bound; short passes over independent
    points let the CPU overlap them (measured 1.5x). S = 0 and bad inputs are
    done in pass 1; points that need the exact solver (:func:`_needs_exact`) get status
    ``_STATUS_DEFERRED`` and are left to the caller (:func:`_sliding_deferred`, in a loop
    of its own). ``swc`` = :func:`_swx_consts` (tab.hxs).

    Same interpolant as :func:`sliding_lookup`, to round-off: the 64-point sums are
    summed in another order, and T, T* and the S* weights come from e6 = exp(-x/6), e6^3,
    ``zn`` and :func:`_log1p_via_log` instead of exp(-x/2), exp(x/3) exp(-x/2), exp((x - x_node)/3)
    and log1p (a few
    ulp in r = T/T*; q = 1 - sqrt(1 - r) magnifies that by 1/(2 sqrt(1 - r)) near the
    fold, exactly as it magnifies the round-off of S itself: measured on 1e6 random
    points, at most 2e-13 relative in P, twice what a 1-ulp change of S causes there).
    """
    nx = tab.p.shape[0]
    nq = tab.p.shape[1]
    nt = tab.p.shape[2]
    blo = tab.band_lo
    bhi = tab.band_hi
    nbd = blo.shape[0]
    x0 = tab.x0
    inv_hx = 1.0 / tab.hx
    q_layer = tab.r_exact <= 1.0
    ii = np.empty((_BLOCK, 3), dtype=np.int64)   # ix, it, iq; ix = -1: point done
    ff = np.empty((_BLOCK, 7))                   # ux, ut, uq, x, phi, T, V^(-1/6)
    nxs = tab.s.shape[0]
    nts = tab.s.shape[1]
    # Made here rather than once by the caller: passed in as an argument (or replaced by
    # rho^-k powers) it made the with_beta path 4-5x slower (LLVM; cause not found).
    zn = _sstar_znodes(tab)
    for i in range(lo, hi):
        j = i - lo
        v = V[i]
        sg = S[i]
        st = _check_inputs(tab, v, sg, theta[i])
        x = 0.0
        ph = 0.0
        exact = False
        if st == STATUS_OK and sg != 0.0:
            x = math.log(v)
            ph, _ = _tmap(tab, theta[i])
            if nbd > 0:  # _in_band, by hand with the band hoisted out of the loop
                c = min(max(int((x - x0) * inv_hx), 0), nbd - 1)
                exact = blo[c] <= ph <= bhi[c]
            if not exact and q_layer:
                exact = _needs_exact(tab, x, sg, theta[i])
        if exact:
            # left to the caller's second loop (_sliding_deferred): keeps the exact solver,
            # and everything LLVM would inline of it, out of this function
            status[i] = _STATUS_DEFERRED
            ii[j, 0] = -1
            continue
        if st != STATUS_OK or sg == 0.0:
            p, b, st = sliding_lookup_s0(tab, v, theta[i]) if st == STATUS_OK else (0.0, 0.0, st)
            P[i] = p
            if with_beta:
                beta[i] = b
            status[i] = st
            ii[j, 0] = -1
            continue
        ix, ux = stencil(x, tab.x0, tab.hx, nx)
        it, ut = stencil(ph, tab.t0, tab.ht, nt)
        e6 = math.exp(x * (-1.0 / 6.0))  # V^(-1/6): gives V^(-1/2) here, S*/sqrt(V) and z below
        ii[j, 0] = ix
        ii[j, 1] = it
        ff[j, 0] = ux
        ff[j, 1] = ut
        ff[j, 3] = x
        ff[j, 4] = ph
        ff[j, 5] = _log1p_via_log(sg * (e6 * e6 * e6))
        ff[j, 6] = e6
    for j in range(hi - lo):
        if ii[j, 0] < 0:
            continue
        e6 = ff[j, 6]
        # S* as _sstar_value, with z = exp((x - x_node)/3) = V^(1/3) exp(-x_node/3) from
        # e6 and the node table zn instead of another exp per point (measured 1.76 -> 1.0 s
        # per 1e7 on one core, with the V^(-1/2) from e6 too)
        ixs, _ = stencil(ff[j, 3], tab.x0, tab.hxs, nxs)
        its, uts = stencil(ff[j, 4], tab.t0, tab.hts, nts)
        sh = _sum2v(tab.s, ixs, _swx_w(swc, zn[ixs] / (e6 * e6)), its, weights(uts))
        # q of _eval_values; S*/sqrt(V) = s_hat V^(1/3 - 1/2)
        r = ff[j, 5] / _log1p_via_log(sh * e6)
        if r > 1.0:
            if r > 1.0 + _R_TOL:
                P[lo + j] = 0.0
                if with_beta:
                    beta[lo + j] = 0.0
                status[lo + j] = STATUS_RUPTURED
                ii[j, 0] = -1
                continue
            r = 1.0
        iq, uq = stencil(1.0 - math.sqrt(1.0 - r), 0.0, tab.hq, nq)
        ii[j, 2] = iq
        ff[j, 2] = uq
    for j in range(hi - lo):
        if ii[j, 0] < 0:
            continue
        i = lo + j
        ix = ii[j, 0]
        it = ii[j, 1]
        iq = ii[j, 2]
        wx = weights(ff[j, 0])
        wq = weights(ff[j, 2])
        wt = weights(ff[j, 1])
        v = V[i]
        sg = S[i]
        if with_beta:
            pv, bv = _pb_sums(tab, ix, iq, it, wx, wq, wt)
            beta[i] = _beta_ref(v, sg) * (1.0 + math.sqrt(math.sqrt(v)) * bv)
        else:
            pv = tensor_sum3(tab.p, ix, iq, it, wx, wq, wt)  # p alone: half the cache footprint of pb
        P[i] = pv / _pscale(v, sg)
        status[i] = STATUS_OK


@pjit
def sliding_lookup_many(tab, V, S, theta):
    """Array version of :func:`sliding_lookup` (1-D arrays of equal length n): (P, beta, status).

    Evaluated in blocks (:func:`_sliding_block`): the same interpolant as the scalar
    kernel to round-off (S = 0 and bad inputs: bit for bit). Measured for 1e7 random
    points at general S on one core: 2.8 s point by point, 1.2-1.3 s in blocks.
    """
    n = V.shape[0]
    if S.shape[0] != n or theta.shape[0] != n:
        raise DomainError("sliding_lookup_many: V, S and theta must have the same length")
    P = np.empty(n)
    beta = np.empty(n)
    status = np.empty(n, dtype=np.int64)
    swc = _swx_consts(tab.hxs)
    for k in numba.prange((n + _BLOCK - 1) // _BLOCK):
        lo = k * _BLOCK
        _sliding_block(tab, swc, V, S, theta, lo, min(n, lo + _BLOCK), P, beta, status, True)
    for i in numba.prange(n):
        if status[i] == _STATUS_DEFERRED:
            _sliding_deferred(V, S, theta, P, beta, status, True, i)
    return P, beta, status


@pjit
def sliding_P_many(tab, V, S, theta, P):
    """P(V, S, theta) only into ``P`` (n,) for 1-D V, S, theta; returns the number of bad points.

    Bad points (status != 0 of :func:`sliding_lookup`: out of range, ruptured) get
    P = 0 and are counted. Same values as :func:`sliding_lookup_many`'s P.
    """
    n = V.shape[0]
    if S.shape[0] != n or theta.shape[0] != n or P.shape[0] != n:
        raise DomainError("sliding_P_many: V, S, theta and P must have the same length")
    status = np.empty(n, dtype=np.int64)
    swc = _swx_consts(tab.hxs)
    for k in numba.prange((n + _BLOCK - 1) // _BLOCK):
        lo = k * _BLOCK
        _sliding_block(tab, swc, V, S, theta, lo, min(n, lo + _BLOCK), P, P, status, False)
    nbad = 0
    for i in numba.prange(n):
        if status[i] == _STATUS_DEFERRED:
            _sliding_deferred(V, S, theta, P, P, status, False, i)
        if status[i] != STATUS_OK:
            nbad += 1
    return nbad


@pjit
def sliding_P_s0_many(tab, V, theta, P):
    """Fast path: P(V, S=0, theta) into ``P`` (n,) for 1-D V, theta; returns the number of bad inputs.

    Bad inputs (V out of range, theta out of range) get P = 0 and are counted.
    """
    n = V.shape[0]
    nbad = 0
    for i in numba.prange(n):
        p, _, st = sliding_lookup_s0(tab, V[i], theta[i])
        P[i] = p
        if st != STATUS_OK:
            nbad += 1
    return nbad


@pjit
def sliding_dPdV_many(tab, V, S, theta):
    """Array version of :func:`sliding_dPdV`: (P, dPdV, status)."""
    n = V.shape[0]
    P = np.empty(n)
    d = np.empty(n)
    status = np.empty(n, dtype=np.int64)
    for i in numba.prange(n):
        P[i], d[i], status[i] = sliding_dPdV(tab, V[i], S[i], theta[i])
    return P, d, status


@pjit
def pinned_lookup_many(tab, V, S, beta, theta_guess):
    """Array version of :func:`pinned_lookup`: (theta, P, status)."""
    n = V.shape[0]
    th = np.empty(n)
    P = np.empty(n)
    status = np.empty(n, dtype=np.int64)
    for i in numba.prange(n):
        th[i], P[i], status[i] = pinned_lookup(tab, V[i], S[i], beta[i], theta_guess[i])
    return th, P, status


@pjit
def pinned_dPdV_many(tab, V, S, beta, theta_guess):
    """Array version of :func:`pinned_dPdV`: (theta, P, dPdV, status)."""
    n = V.shape[0]
    th = np.empty(n)
    P = np.empty(n)
    d = np.empty(n)
    status = np.empty(n, dtype=np.int64)
    for i in numba.prange(n):
        th[i], P[i], d[i], status[i] = pinned_dPdV(tab, V[i], S[i], beta[i], theta_guess[i])
    return th, P, d, status


@pjit
def rupture_lookup_many(tab, V, theta):
    """Array version of :func:`rupture_lookup`: (S_star, status)."""
    n = V.shape[0]
    s = np.empty(n)
    status = np.empty(n, dtype=np.int64)
    for i in numba.prange(n):
        s[i], status[i] = rupture_lookup(tab, V[i], theta[i])
    return s, status
