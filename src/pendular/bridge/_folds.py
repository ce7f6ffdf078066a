"""Continuation and folds: pseudo-arclength along the constant-(V, theta) sliding family, the rupture fold.

The family is followed from the S = 0 solution in (r0, P, S) (``_arc_point``,
``_follow``) up to the first zero of det d(angle, volume)/d(r0, P), which is
located along the arc (``_refine``, see :func:`_fold`); :func:`rupture_nb` is
the bridge there.  From a nearby fold point, :func:`fold_from_nb` finds the same
fold by Newton iteration on the extended system (it fills the table's S* grid
along theta).  ``_sliding_on_family`` is the robust sliding solve by the same
continuation.

Part of the solver split of :mod:`pendular.bridge.profile` (which re-exports these names).
"""

import math

import numba
import numpy as np
from numba import carray

from pendular._jit import jit
from pendular.bridge._export import Exported, compile_all, data_ptr, once
from pendular.bridge._ode import _HALF_PI, _R_N, _R_STATUS, TOL, _length_scale, shoot_x
from pendular.bridge._shooting import (
    BEYOND_RUPTURE, BAD_INPUT, NOT_CONVERGED, OK, _check_inputs, _det_rp, _event_of, _fill_out, _jac_col,
    _newton, _residuals, _sliding_mode, _sliding_s0, _typed,
)


@jit
def _solve3(M, b, x):
    """x = M^-1 b for a 3 x 3 system (Cramer's rule); returns False if M is singular."""
    det = (M[0, 0] * (M[1, 1] * M[2, 2] - M[1, 2] * M[2, 1])
           - M[0, 1] * (M[1, 0] * M[2, 2] - M[1, 2] * M[2, 0])
           + M[0, 2] * (M[1, 0] * M[2, 1] - M[1, 1] * M[2, 0]))
    if det == 0.0 or det != det:
        return False
    for k in range(3):
        acc = 0.0
        for i in range(3):
            a1 = (i + 1) % 3
            a2 = (i + 2) % 3
            c1 = (k + 1) % 3
            c2 = (k + 2) % 3
            acc += b[i] * (M[a1, c1] * M[a2, c2] - M[a1, c2] * M[a2, c1])
        x[k] = acc / det
    return True


@jit
def _jac_scaled(mode, V, Ls, res, c, J):
    """2 x 3 Jacobian of (F1, F2) with respect to the scaled unknowns (r0/c0, P/c1, S/c2)."""
    col = np.empty(2)
    for p in range(3):
        _jac_col(mode, V, Ls, res, p, col)
        J[0, p] = col[0] * c[p]
        J[1, p] = col[1] * c[p]


@jit
def _tangent(J, t):
    """Unit null vector of the 2 x 3 matrix J (cross product of its rows); False if degenerate."""
    t[0] = J[0, 1] * J[1, 2] - J[0, 2] * J[1, 1]
    t[1] = J[0, 2] * J[1, 0] - J[0, 0] * J[1, 2]
    t[2] = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    n = math.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
    if not (n > 0.0) or n != n:
        return False
    for i in range(3):
        t[i] /= n
    return True


@jit
def _arc_point(mode, V, theta, xa, ta, sigma, c, tol, Ls, res, x, t):
    """Pseudo-arclength corrector: the family point at (scaled) distance sigma from xa along ta.

    xa: [r0, P, S] (unscaled) with unit tangent ta in scaled unknowns (X / c);
    solves F1 = F2 = 0 and ta . (X - Xa)/c = sigma by Newton.  Fills x and its unit
    tangent t, oriented like ta.  Returns False on failure.
    """
    event, target = _event_of(mode, theta)
    F = np.empty(3)
    Fn = np.empty(3)
    d = np.empty(3)
    xt = np.empty(3)
    M = np.empty((3, 3))
    J = np.empty((2, 3))
    for i in range(3):
        x[i] = xa[i] + sigma * ta[i] * c[i]
    if x[0] <= 0.0:
        return False
    shoot_x(x[0], x[1], x[2], tol, Ls, V, res, event, target)
    if res[_R_STATUS] != 0:
        return False
    _residuals(mode, theta, V, Ls, res, F)
    F[2] = 0.0
    nF = max(abs(F[0]), abs(F[1]))
    converged = nF < 1e-13
    for _ in range(30):
        if converged:
            break
        _jac_scaled(mode, V, Ls, res, c, J)
        for p in range(3):
            M[0, p] = J[0, p]
            M[1, p] = J[1, p]
            M[2, p] = ta[p]
        for i in range(3):
            F[i] = -F[i]
        if not _solve3(M, F, d):
            return False
        lam = 1.0
        if abs(d[0] * c[0]) > 0.5 * x[0]:
            lam = 0.5 * x[0] / abs(d[0] * c[0])
        accepted = False
        nFn = nF
        for _ls in range(10):
            for i in range(3):
                xt[i] = x[i] + lam * d[i] * c[i]
            if xt[0] > 0.0:
                shoot_x(xt[0], xt[1], xt[2], tol, Ls, V, res, event, target)
                if res[_R_STATUS] == 0:
                    _residuals(mode, theta, V, Ls, res, Fn)
                    arc = 0.0
                    for i in range(3):
                        arc += ta[i] * (xt[i] - xa[i]) / c[i]
                    Fn[2] = arc - sigma
                    nFn = max(abs(Fn[0]), abs(Fn[1]), abs(Fn[2]))
                    if nFn < nF or (nF < 1e-9 and nFn < 1e-9):
                        accepted = True
                        break
            lam *= 0.5
        if not accepted:
            shoot_x(x[0], x[1], x[2], tol, Ls, V, res, event, target)
            converged = nF < 1e-10
            break
        small = True
        for i in range(3):
            if abs(xt[i] - x[i]) > 1e-14 * (abs(x[i]) + 1e-14 * c[i]):
                small = False
            x[i] = xt[i]
            F[i] = Fn[i]
        # At the noise floor of the integration (which can lie just above 1e-13) the
        # iterate wanders by round-off and the residual stops falling: converged too.
        stalled = nFn > 0.5 * nF
        nF = nFn
        converged = nF < 1e-13 or ((small or stalled) and nF < 1e-12)
    if not converged:
        return False
    _jac_scaled(mode, V, Ls, res, c, J)
    if not _tangent(J, t):
        return False
    dot = t[0] * ta[0] + t[1] * ta[1] + t[2] * ta[2]
    if dot < 0.0:
        for i in range(3):
            t[i] = -t[i]
    return True


_H_BIFURCATION = 1e-4  # scaled arclength below which a sign change of det with S still growing is a bifurcation


@jit
def _follow(V, theta, S_stop, tol, xa, ta, xb, c, base_x):
    """Follow the constant-(V, theta) sliding family from S = 0 by pseudo-arclength continuation.

    Stops at the first step that passes the loss of stability (the determinant
    :func:`_det_rp` changes sign: at the rupture fold, or at a bifurcation where
    the family stays smooth in S, as happens for contact angles near 90 deg) or, if
    S_stop > 0, reaches S >= S_stop.  On return xa (with tangent ta) is the last
    point before and xb the first point after the stop; c holds the scales of
    (r0, P, S); base_x the S = 0 solution.  Returns (status, kind, h): kind 1 =
    stability lost, 2 = S_stop reached; h = scaled arclength from xa to xb.
    """
    mode = _sliding_mode(theta)
    res = np.empty(_R_N)
    if not _sliding_s0(V, theta, tol, base_x, res):
        return NOT_CONVERGED, 0, 0.0
    Ls = _length_scale(base_x[0], base_x[1])
    c[0] = base_x[0]
    c[1] = abs(base_x[1]) + 1.0 / base_x[0]
    c[2] = base_x[0]
    J = np.empty((2, 3))
    _jac_scaled(mode, V, Ls, res, c, J)
    if not _tangent(J, ta):
        return NOT_CONVERGED, 0, 0.0
    if ta[2] < 0.0:
        for i in range(3):
            ta[i] = -ta[i]
    xa[:] = base_x
    xt = np.empty(3)
    tt = np.empty(3)
    h = 0.05
    for _ in range(2000):
        if not _arc_point(mode, V, theta, xa, ta, h, c, tol, Ls, res, xt, tt) or \
                tt[0] * ta[0] + tt[1] * ta[1] + tt[2] * ta[2] < 0.98 or xt[2] < 0.0:
            h *= 0.5
            if h < 1e-10:
                return NOT_CONVERGED, 0, 0.0
            continue
        dot = tt[0] * ta[0] + tt[1] * ta[1] + tt[2] * ta[2]
        if _det_rp(mode, V, Ls, res) <= 0.0:
            if tt[2] > 0.0 and h > _H_BIFURCATION:
                # The determinant changed sign while S still grows: a fold would have
                # turned S back. Either the corrector jumped onto a neighbouring branch
                # (two families pass close to each other near a crossing), or the family
                # goes through a genuine bifurcation; shorter steps tell them apart.
                h *= 0.5
                continue
            xb[:] = xt
            return OK, 1, h
        if S_stop > 0.0 and xt[2] >= S_stop:
            xb[:] = xt
            return OK, 2, h
        xa[:] = xt
        # Rescale the unknowns to the current point (r0 shrinks and P changes by orders of
        # magnitude along the family) and carry the tangent over to the new scales.
        nrm = 0.0
        for i in range(3):
            ta[i] = tt[i] * c[i]
        c[0] = xt[0]
        c[1] = abs(xt[1]) + 1.0 / xt[0]
        c[2] = xt[0] + xt[2]
        for i in range(3):
            ta[i] /= c[i]
            nrm += ta[i] * ta[i]
        nrm = math.sqrt(nrm)
        for i in range(3):
            ta[i] /= nrm
        if dot > 0.995:
            h = min(1.5 * h, 0.3)
    return NOT_CONVERGED, 0, 0.0


@_typed("int64(float64, float64, int64, float64, float64, float64[::1], float64[::1], float64, float64[::1], "
        "float64[::1], float64[::1])")
def _refine(V, theta, kind, S_t, tol, xa, ta, h, c, base_x, x):
    """Illinois root along the arc from xa: kind 1 the end of stability (det = 0), kind 2 S = S_t.

    Fills x; returns the status.
    """
    mode = _sliding_mode(theta)
    res = np.empty(_R_N)
    Ls = _length_scale(base_x[0], base_x[1])
    tt = np.empty(3)
    xt = np.empty(3)
    lo = 0.0
    hi = h
    event, target = _event_of(mode, theta)
    shoot_x(xa[0], xa[1], xa[2], tol, Ls, V, res, event, target)
    if res[_R_STATUS] != 0:
        return NOT_CONVERGED
    if kind == 1:
        flo = _det_rp(mode, V, Ls, res)
    else:
        flo = xa[2] - S_t
    if not _arc_point(mode, V, theta, xa, ta, hi, c, tol, Ls, res, xt, tt):
        return NOT_CONVERGED
    fhi = _det_rp(mode, V, Ls, res) if kind == 1 else xt[2] - S_t
    x[:] = xa
    side = 0
    for _ in range(100):
        sg = (lo * fhi - hi * flo) / (fhi - flo) if fhi != flo else 0.5 * (lo + hi)
        if not (lo < sg < hi):
            sg = 0.5 * (lo + hi)
        if not _arc_point(mode, V, theta, xa, ta, sg, c, tol, Ls, res, xt, tt):
            if kind == 2:
                return NOT_CONVERGED
            # The corrector fails only next to a singular (bifurcation) point, where the
            # determinant vanishes: treat the trial as past it.
            hi = sg
            continue
        f = _det_rp(mode, V, Ls, res) if kind == 1 else xt[2] - S_t
        if kind == 2 or f > 0.0:
            x[:] = xt  # for kind 1 keep the last point that is still stable
        if (f > 0.0) == (flo > 0.0):
            lo = sg
            flo = f
            if side == -1:
                fhi *= 0.5
            side = -1
        else:
            hi = sg
            fhi = f
            if side == 1:
                flo *= 0.5
            side = 1
        if kind == 2 and abs(f) <= 1e-14 * (1.0 + S_t):
            break
        if hi - lo <= 1e-11 * h or f == 0.0:
            break
    return OK


@jit
def _fold(V, theta, tol, fold_x, base_x):
    """Locate the rupture fold S*(V, theta) of the constant-volume sliding family.

    The family is followed from the S = 0 solution by pseudo-arclength
    continuation in (r0, P, S) (neither the neck radius nor the filling angle is
    monotone along it) until the determinant of d(F1, F2)/d(r0, P) at fixed S
    changes sign; its root is then found by safeguarded regula falsi (Illinois).
    For contact angles below about 75 deg this is the fold where S is maximal (so
    S* is accurate to the square of the error of the root); closer to 90 deg the
    symmetric family loses stability at a bifurcation instead, where it continues
    smoothly to larger S as an unstable branch.  Along a curve theta_c(V) (73.29 deg
    at V = 0.5, about 80 deg at V = 0.1, 69 deg at V = 1) the family passes through a
    crossing with a second branch, and which of the two continues the stable branch
    switches there: S*(theta) jumps (by 2e-3 at V = 0.5) and rises like
    -sqrt(theta_c - theta) below it. Near theta_c the branches are close, so a sign
    change of the determinant is accepted as the fold only where S has turned back
    (``_follow``).  fold_x = [r0, P, S*],
    base_x = the S = 0 solution.  Returns a status.
    """
    xa = np.empty(3)
    ta = np.empty(3)
    xb = np.empty(3)
    c = np.empty(3)
    st, kind, h = _follow(V, theta, -1.0, tol, xa, ta, xb, c, base_x)
    if st != OK:
        return st
    return _refine(V, theta, 1, 0.0, tol, xa, ta, h, c, base_x, fold_x)


@jit
def _sliding_on_family(V, S, theta, tol, out):
    """Robust sliding solve by continuation along the constant-(V, theta) family from S = 0."""
    mode = _sliding_mode(theta)
    out[:] = 0.0
    xa = np.empty(3)
    ta = np.empty(3)
    xb = np.empty(3)
    c = np.empty(3)
    base_x = np.empty(3)
    x = np.empty(3)
    res = np.empty(_R_N)
    if S == 0.0:
        if _sliding_s0(V, theta, tol, x, res):
            _fill_out(res, x, mode, theta, OK, out)
        else:
            out[0] = NOT_CONVERGED
        return
    st, kind, h = _follow(V, theta, S, tol, xa, ta, xb, c, base_x)
    if st != OK:
        out[0] = st
        return
    if kind == 1:
        fold_x = np.empty(3)
        st = _refine(V, theta, 1, 0.0, tol, xa, ta, h, c, base_x, fold_x)
        if st != OK:
            out[0] = st
            return
        if S > fold_x[2]:
            out[0] = BEYOND_RUPTURE
            return
        # between xa and the fold: the arclength of the fold point from xa bounds the root
        h = 0.0
        for i in range(3):
            h += ta[i] * (fold_x[i] - xa[i]) / c[i]
    st = _refine(V, theta, 2, S, tol, xa, ta, h, c, base_x, x)
    if st != OK:
        out[0] = st
        return
    Ls = _length_scale(base_x[0], base_x[1])
    x[2] = S
    xp = x.copy()
    if _newton(mode, V, theta, xp, 0, 1, tol, Ls, res, 20):
        _fill_out(res, xp, mode, theta, OK, out)
        return
    # Numerically at the fold itself: keep the family point.
    event, target = _event_of(mode, theta)
    shoot_x(x[0], x[1], S, tol, Ls, V, res, event, target)
    if res[_R_STATUS] != 0:
        out[0] = NOT_CONVERGED
        return
    _fill_out(res, x, mode, theta, OK, out)


@once
def _rupture_core(V, theta, tol):
    """The bridge at the rupture fold of the constant-volume sliding family (see :func:`rupture_nb`).

    V [R^3] > 0, theta [rad] in [0, pi/2).  Returns float64[8]
    ``[status, P, beta, theta, r_neck, force, V, S_star]``: the largest gap
    S_star [R] at which a (marginally stable) sliding bridge of volume V exists.
    """
    out = np.zeros(8)
    if not _check_inputs(V, 0.0, theta) or theta < 0.0 or theta >= _HALF_PI:
        out[0] = BAD_INPUT
        return out
    fold_x = np.empty(3)
    base_x = np.empty(3)
    st = _fold(V, theta, tol, fold_x, base_x)
    if st != OK:
        out[0] = st
        return out
    mode = _sliding_mode(theta)
    event, target = _event_of(mode, theta)
    res = np.empty(_R_N)
    shoot_x(fold_x[0], fold_x[1], fold_x[2], tol, _length_scale(base_x[0], base_x[1]), V, res, event, target)
    if res[_R_STATUS] != 0:
        out[0] = NOT_CONVERGED
        return out
    o7 = np.empty(7)
    _fill_out(res, fold_x, mode, theta, OK, o7)
    out[:7] = o7
    out[7] = fold_x[2]
    return out


@jit
def _fold_system(mode, theta, V, x, c, tol, Ls, res, G, J):
    """The extended (fold) system at x = [r0, P, S]: G = [F1, F2, D], J its (F1, F2) rows (scaled).

    D is the determinant of d(F1, F2)/d(r0, P) at fixed S, normalised by the lengths
    of its two columns (the sine of the angle between them), so it is O(1) and
    vanishes exactly where :func:`_det_rp` does.  Returns False if the shot fails.
    """
    event, target = _event_of(mode, theta)
    shoot_x(x[0], x[1], x[2], tol, Ls, V, res, event, target)
    if res[_R_STATUS] != 0:
        return False
    _residuals(mode, theta, V, Ls, res, G)
    _jac_scaled(mode, V, Ls, res, c, J)
    n0 = math.hypot(J[0, 0], J[1, 0])
    n1 = math.hypot(J[0, 1], J[1, 1])
    if not (n0 > 0.0 and n1 > 0.0):
        return False
    G[2] = (J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]) / (n0 * n1)
    return True


_FOLD_FD = 1e-7      # scaled step of the one-sided difference for the D row of the fold Jacobian
_FOLD_STEP = 0.05    # largest scaled Newton step of the fold iteration (it starts next to the root)
_FOLD_MAXIT = 20


@once
def _fold_from_core(V, theta, r0, P, S, tol):
    """The rupture fold S*(V, theta) by Newton iteration from a nearby fold point (r0, P, S).

    Solves the extended system F1 = F2 = 0, D = 0 (:func:`_fold_system`) for
    (r0, P, S), the standard way of continuing a fold point in a parameter
    (Moore & Spence, SIAM J. Numer. Anal. 17, 567 (1980)).  The D row of the
    Jacobian is differenced once at the start and kept (a chord iteration; it
    converges in 3-5 shots from the neighbouring node of a table row); the
    (F1, F2) rows are exact.  Used to fill the table's S* grid along a row in
    theta, from the fold of the previous node.  This solves for *a* point where
    the stable family ends; which one it converges to depends on the guess, so the
    caller must check that it is the one :func:`rupture_nb` finds (near the branch
    crossing theta_c(V) two such points lie close together; see ``tables``).
    Returns float64[8] as :func:`rupture_nb`; status NOT_CONVERGED when the
    iteration fails (then call :func:`rupture_nb`).
    """
    out = np.zeros(8)
    out[0] = NOT_CONVERGED
    if not _check_inputs(V, S, theta) or theta < 0.0 or theta >= _HALF_PI or not (r0 > 0.0) or P != P:
        out[0] = BAD_INPUT
        return out
    mode = _sliding_mode(theta)
    res = np.empty(_R_N)
    x = np.empty(3)
    x[0] = r0
    x[1] = P
    x[2] = S
    c = np.empty(3)
    c[0] = r0
    c[1] = abs(P) + 1.0 / r0
    c[2] = r0 + S
    Ls = _length_scale(r0, P)
    G = np.empty(3)
    Gp = np.empty(3)
    J = np.empty((2, 3))
    Jp = np.empty((2, 3))
    M = np.empty((3, 3))
    d = np.empty(3)
    xp = np.empty(3)
    rhs = np.empty(3)
    for it in range(_FOLD_MAXIT):
        if it == 0:
            for p in range(3):
                for i in range(3):
                    xp[i] = x[i]
                xp[p] += _FOLD_FD * c[p]
                if not _fold_system(mode, theta, V, xp, c, tol, Ls, res, Gp, Jp):
                    return out
                M[2, p] = Gp[2]
        if not _fold_system(mode, theta, V, x, c, tol, Ls, res, G, J):
            return out
        if it == 0:
            for p in range(3):
                M[2, p] = (M[2, p] - G[2]) / _FOLD_FD
        for p in range(3):
            M[0, p] = J[0, p]
            M[1, p] = J[1, p]
        for i in range(3):
            rhs[i] = -G[i]
        if not _solve3(M, rhs, d):
            return out
        dn = max(abs(d[0]), abs(d[1]), abs(d[2]))
        if dn != dn:
            return out
        if dn < 1e-12:
            # converged: res holds the shot at x (the remaining step is below round-off)
            o7 = np.empty(7)
            _fill_out(res, x, mode, theta, OK, o7)
            out[:7] = o7
            out[7] = x[2]
            return out
        lam = 1.0 if dn < _FOLD_STEP else _FOLD_STEP / dn
        for i in range(3):
            x[i] += lam * d[i] * c[i]
        if not (x[0] > 0.0) or x[2] < 0.0:
            return out
    return out


# The C entry points (see ``_export``): one compiled copy of each solver, whatever calls it.
def _rupture_entry(V, theta, tol, out_ptr):
    out = carray(out_ptr, 8)
    try:
        o = _rupture_core(V, theta, tol)
    except Exception:  # noqa: BLE001 - only ZeroDivisionError can be raised in nopython mode here
        return 1
    for k in range(8):
        out[k] = o[k]
    return 0


def _fold_from_entry(V, theta, r0, P, S, tol, out_ptr):
    out = carray(out_ptr, 8)
    try:
        o = _fold_from_core(V, theta, r0, P, S, tol)
    except Exception:  # noqa: BLE001
        return 1
    for k in range(8):
        out[k] = o[k]
    return 0


_RUPTURE = Exported(_rupture_entry, "int32(f8, f8, f8, CPointer(f8))", "pendular_exact_rupture_1")
_FOLD_FROM = Exported(_fold_from_entry, "int32(f8, f8, f8, f8, f8, f8, CPointer(f8))", "pendular_exact_fold_from_1")
_rupture_ext = _RUPTURE.ext
_fold_from_ext = _FOLD_FROM.ext

if numba.config.DISABLE_JIT:
    def rupture_nb(V, theta, tol=TOL):
        return _rupture_core(V, theta, tol)

    def fold_from_nb(V, theta, r0, P, S, tol=TOL):
        return _fold_from_core(V, theta, r0, P, S, tol)
else:
    @jit
    def rupture_nb(V, theta, tol=TOL):
        """The bridge at the rupture fold of the constant-volume sliding family.

        V [R^3] > 0, theta [rad] in [0, pi/2).  Returns float64[8]
        ``[status, P, beta, theta, r_neck, force, V, S_star]``: the largest gap
        S_star [R] at which a (marginally stable) sliding bridge of volume V exists.
        Calls the one compiled copy of :func:`_rupture_core` (``_export``).
        """
        out = np.empty(8)
        if _rupture_ext(V, theta, tol, data_ptr(out)) != 0:
            raise ZeroDivisionError("division by zero in the exact solver (rupture)")
        return out

    @jit
    def fold_from_nb(V, theta, r0, P, S, tol=TOL):
        """The rupture fold S*(V, theta) by Newton iteration from a nearby fold point (r0, P, S).

        See :func:`_fold_from_core`; returns float64[8] as :func:`rupture_nb`, status
        NOT_CONVERGED when the iteration fails. Calls its one compiled copy (``_export``).
        """
        out = np.empty(8)
        if _fold_from_ext(V, theta, r0, P, S, tol, data_ptr(out)) != 0:
            raise ZeroDivisionError("division by zero in the exact solver (fold)")
        return out

    compile_all([_RUPTURE, _FOLD_FROM], "the exact bridge solver")
