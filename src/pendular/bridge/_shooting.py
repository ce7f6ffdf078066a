"""Shooting: the residuals F1 (angle or contact) and F2 (volume) of a shot, Newton on (r0, P).

Builds on the shot of ``_ode``: the residuals of the two conditions and their
exact Jacobian, the damped Newton iteration on two of (r0, P, S), the toroidal
starting guesses, the sliding solve at contact (S = 0) and by natural
continuation in S, and the stability determinant d(F1, F2)/d(r0, P).  Small
contact angles (theta < THETA_SWITCH) stop the sliding shot on the tangent-angle
event and pinned shots stop on the ray at the filling angle, so that a nearly
tangential contact (theta -> 0) stays well conditioned.

Part of the solver split of :mod:`pendular.bridge.profile` (which re-exports these names).
"""

import math

import numba
import numpy as np

from pendular._jit import jit


def _typed(sig):
    """A cached kernel with one explicit signature: calls with constant arguments (numba types them as
    literals) convert to it instead of compiling a specialisation per constant."""
    return numba.njit(sig, cache=True, nogil=True)
from pendular.bridge._ode import (
    _HALF_PI, _R_A, _R_BETA, _R_DANG, _R_DG, _R_DV, _R_G, _R_N, _R_STATUS, _R_V, _length_scale, shoot_x,
)

# Status codes of ``out[0]``.
OK = 0
NOT_CONVERGED = 1
BEYOND_RUPTURE = 2
BAD_INPUT = 3
UNSTABLE_BRANCH = 4


@_typed("Tuple((int64, float64))(int64, float64)")
def _event_of(mode, ang):
    """Event type and target of the shot used by a solver mode (see :func:`_residuals`)."""
    if mode == 2:
        return 1, _HALF_PI - ang
    if mode == 1:
        return 2, ang
    return 0, 0.0


@_typed("void(int64, float64, float64, float64, float64[::1], float64[::1])")
def _residuals(mode, ang, V, Ls, res, F):
    """Residuals of the two conditions on a shot.

    mode 0, sliding on the sphere event: F[0] = a + beta + theta - pi/2;
    mode 1, pinned, stopping on the ray at polar angle beta_t from the sphere centre, and
    mode 2, sliding on the tangent-angle event: F[0] = G/Ls (the event point lies on the sphere).
    Modes 1 and 2 stay well conditioned when the meridian touches the sphere tangentially.
    F[1] = V/V_t - 1 always.
    """
    if mode == 0:
        F[0] = res[_R_A] + res[_R_BETA] + ang - _HALF_PI
    else:
        F[0] = res[_R_G] / Ls
    F[1] = res[_R_V] / V - 1.0


@_typed("void(int64, float64, float64, float64[::1], int64, float64[::1])")
def _jac_col(mode, V, Ls, res, p, col):
    """Column p (0 = r0, 1 = P, 2 = S) of the Jacobian of :func:`_residuals`."""
    if mode == 0:
        col[0] = res[_R_DANG + p]
    else:
        col[0] = res[_R_DG + p] / Ls
    col[1] = res[_R_DV + p] / V


@_typed("boolean(int64, float64, float64, float64[::1], int64, int64, float64, float64, float64[::1], int64)")
def _newton(mode, V, ang, x, free0, free1, tol, Ls, res, maxit):
    """Damped Newton iteration on two of the three unknowns x = [r0, P, S] (indices free0, free1).

    mode as in :func:`_residuals` (ang = theta for sliding, beta for pinned).  x is
    updated in place; res holds the shot at the final x.  Returns True on convergence.
    """
    event, target = _event_of(mode, ang)
    F = np.empty(2)
    Fn = np.empty(2)
    c0 = np.empty(2)
    c1 = np.empty(2)
    xt = np.empty(3)
    shoot_x(x[0], x[1], x[2], tol, Ls, V, res, event, target)
    for _ in range(8):
        if res[_R_STATUS] == 0:
            break
        # A starting guess whose meridian misses the event: relax the curvature towards 1/r0.
        x[1] = 0.8 * x[1] + 0.2 / x[0]
        shoot_x(x[0], x[1], x[2], tol, Ls, V, res, event, target)
    if res[_R_STATUS] != 0:
        return False
    _residuals(mode, ang, V, Ls, res, F)
    nF = max(abs(F[0]), abs(F[1]))
    nFn = nF
    for _ in range(maxit):
        if nF < 1e-13:
            return True
        _jac_col(mode, V, Ls, res, free0, c0)
        _jac_col(mode, V, Ls, res, free1, c1)
        det = c0[0] * c1[1] - c1[0] * c0[1]
        if det == 0.0 or det != det:
            return False
        d0 = -(F[0] * c1[1] - c1[0] * F[1]) / det
        d1 = -(c0[0] * F[1] - F[0] * c0[1]) / det
        # Trust region: the neck radius stays positive, P and S move by at most a scale.
        lam = 1.0
        if free0 == 0 and abs(d0) > 0.5 * x[0]:
            lam = 0.5 * x[0] / abs(d0)
        pscale = abs(x[1]) + 1.0 / x[0]
        if free1 == 1 and abs(d1) * lam > pscale:
            lam = pscale / abs(d1)
        if free0 == 1 and abs(d0) * lam > pscale:
            lam = pscale / abs(d0)
        if free1 == 2:
            sscale = 0.5 * x[0] + 0.5 * x[2]
            if abs(d1) * lam > sscale:
                lam = sscale / abs(d1)
        accepted = False
        for _ls in range(10):
            for i in range(3):
                xt[i] = x[i]
            xt[free0] = x[free0] + lam * d0
            xt[free1] = x[free1] + lam * d1
            if xt[0] > 0.0 and xt[2] >= 0.0:
                shoot_x(xt[0], xt[1], xt[2], tol, Ls, V, res, event, target)
                if res[_R_STATUS] == 0:
                    _residuals(mode, ang, V, Ls, res, Fn)
                    nFn = max(abs(Fn[0]), abs(Fn[1]))
                    if nFn < nF or (nF < 1e-9 and nFn < 1e-9):
                        accepted = True
                        break
            lam *= 0.5
        if not accepted:
            # At the noise floor of the integration no step decreases the residual: converged.
            shoot_x(x[0], x[1], x[2], tol, Ls, V, res, event, target)
            return nF < 1e-10
        small = abs(xt[free0] - x[free0]) <= 1e-14 * (abs(x[free0]) + 1e-300) and \
            abs(xt[free1] - x[free1]) <= 1e-14 * (abs(x[free1]) + 1e-300)
        for i in range(3):
            x[i] = xt[i]
        F[0] = Fn[0]
        F[1] = Fn[1]
        nF = nFn
        if small and nF < 1e-10:
            return True
    return nF < 1e-10


THETA_SWITCH = 0.35
"""Below this contact angle [rad] sliding shots stop on the tangent-angle event (see :func:`shoot`)."""


@jit
def _sliding_mode(theta):
    """Solver mode for a sliding bridge: the tangent-angle event for small theta (near-tangent contact)."""
    return 2 if theta < THETA_SWITCH else 0


# Gauss-Legendre nodes on [0, 1] for the toroidal volume (only used for starting guesses).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W


@jit
def toroidal(beta, S, theta):
    """Toroidal (circular meridian) approximation: (r_neck, P, V) for filling angle beta, gap S, angle theta.

    The meridian is a circle arc meeting the mid-plane at right angles and the
    sphere at angle theta (Fisher 1926; Lian, Thornton & Adams, J. Colloid
    Interface Sci. 161, 138 (1993)).  Used only as a starting guess; r_neck <= 0
    means the approximation has no bridge.
    """
    x = beta + theta
    d = 0.5 * S + 2.0 * math.sin(0.5 * beta) ** 2  # height of the contact line above the mid-plane
    kap = math.cos(x) / d                           # meridian curvature (signed, > 0 concave)
    rho2 = math.sin(beta) - d * math.cos(x) / (1.0 + math.sin(x))
    if not (rho2 > 0.0):
        return -1.0, 0.0, 0.0
    P = 1.0 / rho2 - kap
    vol = 0.0
    for i in range(_GL_X.size):
        z = d * _GL_X[i]
        q = z * kap
        rr = rho2 + z * z * kap / (1.0 + math.sqrt(max(0.0, 1.0 - q * q)))
        vol += _GL_W[i] * rr * rr
    vol *= math.pi * d
    hcap = 2.0 * math.sin(0.5 * beta) ** 2
    cap = math.pi * hcap * hcap * (3.0 - hcap) / 3.0
    return rho2, P, 2.0 * (vol - cap)


@jit
def _sliding_guess(V, S, theta):
    """Starting (r0, P) for a sliding bridge from the toroidal approximation (upper, stable branch)."""
    b_prev = 1.45
    r_prev, p_prev, v_prev = toroidal(b_prev, S, theta)
    if r_prev > 0.0 and v_prev <= V:
        return r_prev, p_prev
    b = b_prev
    found = False
    for _ in range(200):
        b = b_prev * 0.85
        if b < 1e-6:
            break
        r1, p1, v1 = toroidal(b, S, theta)
        if not (r1 > 0.0) or (v_prev > 0.0 and v1 > v_prev):
            break  # past the toroidal fold: keep the last point on the upper branch
        if v1 <= V:
            found = True
            break
        b_prev, r_prev, p_prev, v_prev = b, r1, p1, v1
    if not found:
        if r_prev > 0.0:
            return r_prev, p_prev
        return 0.5 * (2.0 * V / math.pi) ** 0.25, -1.0
    lo = b
    hi = b_prev
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        rm, pm, vm = toroidal(mid, S, theta)
        if rm > 0.0 and vm > V:
            hi = mid
        else:
            lo = mid
    rm, pm, vm = toroidal(hi, S, theta)
    return rm, pm


@jit
def _pinned_guess(V, S, beta):
    """Starting (r0, P) for a pinned bridge: toroidal theta with toroidal V(theta) = V."""
    lo = -0.5 * math.pi + 1e-3
    hi = math.pi - beta - 1e-3
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        rm, pm, vm = toroidal(beta, S, mid)
        if rm > 0.0 and vm < V:
            lo = mid  # volume grows with theta at fixed beta
        else:
            hi = mid
    rm, pm, vm = toroidal(beta, S, lo)
    if rm > 0.0:
        return rm, pm
    return 0.9 * math.sin(beta), -1.0


@_typed("void(float64[::1], float64[::1], int64, float64, int64, float64[::1])")
def _fill_out(res, x, mode, ang, status, out):
    """Fill out = [status, P, beta, theta, r_neck, force, V] from a converged shot."""
    r0 = x[0]
    P = x[1]
    out[0] = status
    out[1] = P
    out[2] = res[_R_BETA]
    out[3] = _HALF_PI - res[_R_A] - res[_R_BETA]
    if mode != 1:
        out[3] = ang  # imposed; the residual is below 1e-13
    else:
        out[2] = ang
    out[4] = r0
    out[5] = 2.0 * math.pi * r0 - math.pi * r0 * r0 * P
    out[6] = res[_R_V]


@jit
def _det_rp(mode, V, Ls, res):
    """Determinant of d(F1, F2)/d(r0, P) at fixed S.

    It vanishes exactly at the rupture fold and is positive along the stable
    branch (the part of the constant-(V, theta) family connected to S = 0), for
    both residual modes (checked at S = 0 over the domain in the tests).
    """
    c0 = np.empty(2)
    c1 = np.empty(2)
    _jac_col(mode, V, Ls, res, 0, c0)
    _jac_col(mode, V, Ls, res, 1, c1)
    return c0[0] * c1[1] - c1[0] * c0[1]


@jit
def _check_inputs(V, S, ang):
    return V > 0.0 and V < 1e300 and S >= 0.0 and S < 1e300 and ang == ang


@jit
def _sliding_s0(V, theta, tol, x, res):
    """Sliding bridge at contact (S = 0) from the toroidal guess; x = [r0, P, 0]; True on success."""
    r0, P = _sliding_guess(V, 0.0, theta)
    x[0] = r0
    x[1] = P
    x[2] = 0.0
    return _newton(_sliding_mode(theta), V, theta, x, 0, 1, tol, _length_scale(r0, P), res, 60)


@jit
def _sliding_by_S_steps(V, S, theta, tol, out):
    """Sliding solve by natural continuation in S from the S = 0 solution (tangent predictor).

    Cheaper than the arclength path when the target is not close to the fold; gives up
    (status NOT_CONVERGED) when the steps become tiny, i.e. near the fold.
    """
    mode = _sliding_mode(theta)
    res = np.empty(_R_N)
    x = np.empty(3)
    out[:] = 0.0
    out[0] = NOT_CONVERGED
    if not _sliding_s0(V, theta, tol, x, res):
        return
    Ls = _length_scale(x[0], x[1])
    c0 = np.empty(2)
    c1 = np.empty(2)
    c2 = np.empty(2)
    xt = np.empty(3)
    dS = S
    for _ in range(60):
        if x[2] >= S:
            break
        _jac_col(mode, V, Ls, res, 0, c0)
        _jac_col(mode, V, Ls, res, 1, c1)
        _jac_col(mode, V, Ls, res, 2, c2)
        det = c0[0] * c1[1] - c1[0] * c0[1]
        if not (det > 0.0):
            return
        dr = -(c2[0] * c1[1] - c1[0] * c2[1]) / det
        dp = -(c0[0] * c2[1] - c2[0] * c0[1]) / det
        ok = False
        while not ok:
            step = min(dS, S - x[2])
            xt[0] = x[0] + dr * step
            xt[1] = x[1] + dp * step
            xt[2] = x[2] + step
            if xt[2] >= S * (1.0 - 1e-15):
                xt[2] = S
            if xt[0] > 0.0 and _newton(mode, V, theta, xt, 0, 1, tol, Ls, res, 12) and \
                    _det_rp(mode, V, Ls, res) > 0.0:
                ok = True
            else:
                dS *= 0.25
                if dS < 1e-3 * S:
                    return
        x[:] = xt
    if x[2] == S:
        _fill_out(res, x, mode, theta, OK, out)
