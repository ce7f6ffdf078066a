"""Numba core of the exact Young-Laplace solver: arc-length shooting between two equal spheres.

The public entry points and constants of the solver; the kernels live in three
modules along its seams, and every name other modules use is re-exported here:

* ``_ode``: the meridian ODE in arc length (geometry, variables and scales in
  its docstring), one DOP853 step with its error estimate, and :func:`shoot`,
  the integration from the mid-plane to the contact event with the exact
  Jacobian of (theta, beta, V) with respect to (r0, P, S);
* ``_shooting``: the residuals F1 (angle or contact) and F2 (volume) of a shot,
  damped Newton on (r0, P), the toroidal starting guesses, the sliding solve
  at S = 0 and by natural continuation in S;
* ``_folds``: pseudo-arclength continuation of the constant-(V, theta) sliding
  family and its rupture fold (:func:`rupture_nb`, :func:`fold_from_nb`).

The shot and the four public solvers (:func:`sliding_nb`, :func:`pinned_nb`,
:func:`rupture_nb`, :func:`fold_from_nb`) are compiled once each, as C entry points
that every other kernel calls by symbol (``_export``): the table build, the lookups
and the transport laws no longer carry a copy of the solver, and they pick up a
changed solver without recompiling. Inside the solver, numba's disk cache
invalidates a kernel only when its own file changes, and the kernels here and in
``_folds`` link those of ``_shooting``: after editing one of these modules delete
``bridge/__pycache__/*.nb[ic]``.

Solvers on top of the shot (damped Newton iterations with this exact Jacobian):
sliding (V, S, theta -> r0, P), pinned (V, S, beta -> r0, P), and the
rupture gap S*(V, theta): the end of the stable constant-volume sliding family,
followed from S = 0 by pseudo-arclength continuation in (r0, P, S) up to the
first zero of det d(angle, volume)/d(r0, P) (the fold; see :func:`_fold`);
and, from a nearby fold point, the same fold by Newton iteration on the extended
system (:func:`fold_from_nb`, which fills the table's S* grid along theta).
Small contact angles (theta < THETA_SWITCH) stop the sliding shot on the
tangent-angle event and pinned shots stop on the ray at the filling angle, so
that a nearly tangential contact (theta -> 0) stays well conditioned.

Kernels return a float64 array ``out = [status, P, beta, theta, r_neck, force, V]``
(see docs/DESIGN.md, "Exact solver core"); status 0 is success and then every
entry is finite.
"""

import math

import numba
import numpy as np
from numba import carray

from pendular._jit import jit
from pendular.bridge._export import Exported, compile_all, data_ptr, once

# The solver's kernels and constants, re-exported: callers use ``profile.<name>``.
from pendular.bridge._ode import (  # noqa: F401
    TOL, _A_MAX, _HALF_PI, _MAX_STEPS, _NY, _R_A, _R_BETA, _R_DANG, _R_DBETA, _R_DG, _R_DRIFT, _R_DV, _R_G,
    _R_N, _R_NEV, _R_NSTEP, _R_R, _R_S, _R_STATUS, _R_V, _R_Z, _err_norm, _event_fn, _length_scale, _rhs,
    _step, shoot, shoot_reference, shoot_x,
)
from pendular.bridge._shooting import (  # noqa: F401
    BAD_INPUT, BEYOND_RUPTURE, NOT_CONVERGED, OK, THETA_SWITCH, UNSTABLE_BRANCH, _check_inputs, _det_rp,
    _event_of, _fill_out, _jac_col, _newton, _pinned_guess, _residuals, _sliding_by_S_steps, _sliding_guess,
    _sliding_mode, _sliding_s0, toroidal,
)
from pendular.bridge._folds import (  # noqa: F401
    _FOLD_FD, _FOLD_MAXIT, _FOLD_STEP, _H_BIFURCATION, _arc_point, _fold, _fold_system, _follow, _jac_scaled,
    _refine, _sliding_on_family, _solve3, _tangent, fold_from_nb, rupture_nb,
)

SOLVER_VERSION = "4"
"""Changes whenever a change in the solver (this module, ``_ode``, ``_shooting``, ``_folds``) can
change its output (table cache key)."""


@once
def _sliding_core(V, S, theta, r0_guess, P_guess, tol):
    """Sliding-contact-line bridge of volume V at gap S with contact angle theta (see :func:`sliding_nb`).

    V [R^3] > 0, S [R] >= 0, theta [rad] in [0, pi/2).  Optional warm start from
    a neighbouring solution (r0_guess [R], P_guess [gamma/R]); r0_guess <= 0
    means cold start from the toroidal approximation.  Returns float64[7]
    ``[status, P, beta, theta, r_neck, force, V]``; status 0 ok, 2 beyond the
    rupture gap, 1 not converged, 3 bad input.  Only the stable branch (the one
    connected to S = 0) is returned.
    """
    out = np.zeros(7)
    if not _check_inputs(V, S, theta) or theta < 0.0 or theta >= _HALF_PI:
        out[0] = BAD_INPUT
        return out
    mode = _sliding_mode(theta)
    res = np.empty(_R_N)
    x = np.empty(3)
    if r0_guess > 0.0:
        x[0] = r0_guess
        x[1] = P_guess
    else:
        x[0], x[1] = _sliding_guess(V, S, theta)
    x[2] = S
    Ls = _length_scale(x[0], x[1])
    if _newton(mode, V, theta, x, 0, 1, tol, Ls, res, 15) and \
            _det_rp(mode, V, Ls, res) > 0.0:
        _fill_out(res, x, mode, theta, OK, out)
        return out
    if S > 0.0:
        _sliding_by_S_steps(V, S, theta, tol, out)
        if out[0] == OK:
            return out
    _sliding_on_family(V, S, theta, tol, out)
    return out


def _sliding_entry(V, S, theta, r0_guess, P_guess, tol, out_ptr):
    """C entry point of :func:`_sliding_core` (see ``_export``): 0 ok, 1 it raised."""
    out = carray(out_ptr, 7)
    try:
        o = _sliding_core(V, S, theta, r0_guess, P_guess, tol)
    except Exception:  # noqa: BLE001 - only ZeroDivisionError can be raised in nopython mode here
        return 1
    for k in range(7):
        out[k] = o[k]
    return 0


_SLIDING = Exported(_sliding_entry, "int32(f8, f8, f8, f8, f8, f8, CPointer(f8))", "pendular_exact_sliding_1")
_sliding_ext = _SLIDING.ext

if numba.config.DISABLE_JIT:
    def sliding_nb(V, S, theta, r0_guess=-1.0, P_guess=0.0, tol=TOL):
        return _sliding_core(V, S, theta, r0_guess, P_guess, tol)
else:
    @jit
    def sliding_nb(V, S, theta, r0_guess=-1.0, P_guess=0.0, tol=TOL):
        """Sliding-contact-line bridge of volume V at gap S with contact angle theta.

        V [R^3] > 0, S [R] >= 0, theta [rad] in [0, pi/2).  Optional warm start from
        a neighbouring solution (r0_guess [R], P_guess [gamma/R]); r0_guess <= 0
        means cold start from the toroidal approximation.  Returns float64[7]
        ``[status, P, beta, theta, r_neck, force, V]``; status 0 ok, 2 beyond the
        rupture gap, 1 not converged, 3 bad input.  Only the stable branch (the one
        connected to S = 0) is returned. Every caller, compiled or not, runs the one
        compiled copy of the solver (``_export``).
        """
        out = np.empty(7)
        if _sliding_ext(V, S, theta, r0_guess, P_guess, tol, data_ptr(out)) != 0:
            raise ZeroDivisionError("division by zero in the exact solver (sliding)")
        return out

    compile_all([_SLIDING], "the exact bridge solver")


@once
def _pinned_core(V, S, beta, r0_guess, P_guess, tol):
    """Pinned-contact-line bridge of volume V at gap S with filling angle beta (see :func:`pinned_nb`).

    V [R^3] > 0, S [R] >= 0, beta [rad] in (0, pi/2).  Warm start as in
    :func:`sliding_nb`.  Returns ``[status, P, beta, theta, r_neck, force, V]``;
    theta may lie outside [0, pi/2) (the caller decides what is physical).
    """
    out = np.zeros(7)
    if not _check_inputs(V, S, beta) or beta <= 0.0 or beta >= _HALF_PI:
        out[0] = BAD_INPUT
        return out
    res = np.empty(_R_N)
    x = np.empty(3)
    if r0_guess > 0.0:
        x[0] = r0_guess
        x[1] = P_guess
    else:
        x[0], x[1] = _pinned_guess(V, S, beta)
    x[2] = S
    if _newton(1, V, beta, x, 0, 1, tol, _length_scale(x[0], x[1]), res, 20):
        _fill_out(res, x, 1, beta, OK, out)
        # Where two pinned bridges exist, return the one on the stable sliding family (a
        # sliding-stable bridge is also stable when pinned, and it is the one reached from a
        # sliding state at fixed beta): check it against the sliding solver at its theta.
        th = out[3]
        if not (0.0 <= th < _HALF_PI) or r0_guess > 0.0:
            return out
        o = sliding_nb(V, S, th, x[0], x[1], tol)
        if o[0] == OK and abs(o[2] - beta) < 1e-9 * (1.0 + beta):
            return out
        keep = out.copy()
        _pinned_from_sliding(V, S, beta, tol, out)
        if out[0] != OK:
            out[:] = keep
        return out
    _pinned_from_sliding(V, S, beta, tol, out)
    return out


@jit
def _pinned_from_sliding(V, S, beta, tol, out):
    """Pinned bridge as the stable sliding bridge whose filling angle is beta (fills out)."""
    res = np.empty(_R_N)
    x = np.empty(3)
    out[:] = 0.0
    # Fallback: the pinned bridge is the sliding bridge whose filling angle is beta; find
    # its contact angle on the stable sliding family (beta decreases with theta at fixed V, S).
    th_lo = -1.0
    th_hi = -1.0
    f_lo = 0.0
    f_hi = 0.0
    prev_ok = False
    th_prev = 0.0
    f_prev = 0.0
    # scan from large to small theta: the sliding rupture gap grows with theta, so once a
    # sliding bridge stops existing at this S it does not come back at smaller theta
    for k in range(19):
        th = max(89.0 - k * 5.0, 0.0) * math.pi / 180.0
        o = sliding_nb(V, S, th, -1.0, 0.0, tol)
        if o[0] != OK:
            if prev_ok:
                # beyond rupture below th_prev: bisect the existence edge for the sign change
                t_fail = th
                t_ok = th_prev
                for _ in range(40):
                    tm = 0.5 * (t_fail + t_ok)
                    om = sliding_nb(V, S, tm, -1.0, 0.0, tol)
                    if om[0] != OK:
                        t_fail = tm
                        continue
                    fm = om[2] - beta
                    if (fm > 0.0) != (f_prev > 0.0):
                        th_lo, f_lo, th_hi, f_hi = tm, fm, t_ok, f_prev
                        break
                    t_ok = tm
                    f_prev = fm
                    if t_ok - t_fail < 1e-12:
                        break
                break
            continue
        f = o[2] - beta
        if prev_ok and (f > 0.0) != (f_prev > 0.0):
            th_lo, f_lo, th_hi, f_hi = th_prev, f_prev, th, f
            break
        prev_ok = True
        th_prev = th
        f_prev = f
    if th_lo < 0.0:
        out[0] = NOT_CONVERGED
        return
    side = 0
    r0g = -1.0
    pg = 0.0
    o = np.zeros(7)
    for _ in range(60):
        th = (th_lo * f_hi - th_hi * f_lo) / (f_hi - f_lo)
        o = sliding_nb(V, S, th, r0g, pg, tol)
        if o[0] != OK:
            out[0] = NOT_CONVERGED
            return
        r0g = o[4]
        pg = o[1]
        f = o[2] - beta
        if (f > 0.0) == (f_lo > 0.0):
            th_lo = th
            f_lo = f
            if side == -1:
                f_hi *= 0.5
            side = -1
        else:
            th_hi = th
            f_hi = f
            if side == 1:
                f_lo *= 0.5
            side = 1
        if abs(f) < 1e-13 or abs(th_hi - th_lo) < 1e-14:
            break
    x[0] = o[4]
    x[1] = o[1]
    x[2] = S
    if _newton(1, V, beta, x, 0, 1, tol, _length_scale(x[0], x[1]), res, 20):
        _fill_out(res, x, 1, beta, OK, out)
        return
    out[0] = NOT_CONVERGED


def _pinned_entry(V, S, beta, r0_guess, P_guess, tol, out_ptr):
    """C entry point of :func:`_pinned_core` (see ``_export``): 0 ok, 1 it raised."""
    out = carray(out_ptr, 7)
    try:
        o = _pinned_core(V, S, beta, r0_guess, P_guess, tol)
    except Exception:  # noqa: BLE001
        return 1
    for k in range(7):
        out[k] = o[k]
    return 0


_PINNED = Exported(_pinned_entry, "int32(f8, f8, f8, f8, f8, f8, CPointer(f8))", "pendular_exact_pinned_1")
_pinned_ext = _PINNED.ext

if numba.config.DISABLE_JIT:
    def pinned_nb(V, S, beta, r0_guess=-1.0, P_guess=0.0, tol=TOL):
        return _pinned_core(V, S, beta, r0_guess, P_guess, tol)
else:
    @jit
    def pinned_nb(V, S, beta, r0_guess=-1.0, P_guess=0.0, tol=TOL):
        """Pinned-contact-line bridge of volume V at gap S with filling angle beta (theta follows).

        V [R^3] > 0, S [R] >= 0, beta [rad] in (0, pi/2).  Warm start as in
        :func:`sliding_nb`.  Returns ``[status, P, beta, theta, r_neck, force, V]``;
        theta may lie outside [0, pi/2) (the caller decides what is physical).
        Runs the one compiled copy of the solver (``_export``).
        """
        out = np.empty(7)
        if _pinned_ext(V, S, beta, r0_guess, P_guess, tol, data_ptr(out)) != 0:
            raise ZeroDivisionError("division by zero in the exact solver (pinned)")
        return out

    compile_all([_PINNED], "the exact bridge solver")


@jit
def rupture_gap_nb(V, theta, tol=TOL):
    """Exact rupture gap S* [R] of a sliding bridge of volume V [R^3] and contact angle theta [rad].

    Returns (status, S_star); status 0 ok.
    """
    o = rupture_nb(V, theta, tol)
    return int(o[0]), o[7]


@jit
def shot_detail_nb(r0, P, S, tol=TOL):
    """Raw shot result (float64[17], layout in the module's _R_* constants) for tests and diagnostics."""
    res = np.empty(_R_N)
    shoot_x(r0, P, S, tol, _length_scale(r0, P), max(r0 ** 3, 1e-300), res, 0, 0.0)
    return res


@jit
def profile_points_nb(r0, P, S, n, tol=TOL):
    """Meridian points of the half profile, n + 1 equally spaced in arc length from mid-plane to contact.

    Returns (z, r) float64[n + 1] arrays [R]; both empty if the shot fails.
    """
    res = np.empty(_R_N)
    shoot_x(r0, P, S, tol, _length_scale(r0, P), max(r0 ** 3, 1e-300), res, 0, 0.0)
    if res[_R_STATUS] != 0:
        return np.empty(0), np.empty(0)
    zs = np.empty(n + 1)
    rs = np.empty(n + 1)
    stot = res[_R_S]
    y = np.zeros(_NY)
    y[1] = r0
    y[5] = 1.0
    ynew = np.empty(_NY)
    ytmp = np.empty(_NY)
    k0 = np.empty(_NY)
    K = np.empty((12, _NY))
    zs[0] = 0.0
    rs[0] = r0
    # Fixed sub-steps between output points; 8th order makes this accurate far beyond plotting needs.
    sub = 4
    h = stot / (n * sub)
    for i in range(n):
        for _ in range(sub):
            _rhs(y, P, k0)
            _step(y, k0, h, P, K, ytmp, ynew)
            y[:] = ynew
        zs[i + 1] = y[0]
        rs[i + 1] = y[1]
    return zs, rs
