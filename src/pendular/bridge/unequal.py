"""Exact bridge between two spheres of unequal radii R1, R2 (beyond the model paper).

Without mirror symmetry the meridian is shot from the contact line on sphere 1 to
sphere 2.  Geometry (lengths in R0): the gap is centred at z = 0, sphere 1 of
radius R1 has its centre at z1 = -(R1 + S/2), sphere 2 at z2 = R2 + S/2.  The
meridian ODE is that of :mod:`pendular.bridge.profile` (arc length s, tangent
angle a from the z axis, da/ds = cos(a)/r - P).  It starts on sphere 1 at filling
angle beta1 with a = beta1 + theta - pi/2 (contact angle theta through the
liquid) and stops on sphere 2, where beta2 = atan2(r, z2 - z) and
theta2 = pi/2 - beta2 - a.  For a sliding bridge theta2 = theta and the volume
V = int pi r^2 dz - V_cap1 - V_cap2 are imposed on the two unknowns (beta1, P).

This is a slow reference path (scipy's DOP853 and a hybrid Powell root with
finite-difference Jacobian), meant to measure the error of the Derjaguin scaling
used by the tables (:func:`derjaguin_error`), not for hot loops.  For small
contact angles the contact on sphere 2 becomes nearly tangential, so there the
condition is imposed on the tangent-angle event as in the equal-sphere kernel.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import root

from pendular.bridge import scaling, solver
from pendular.bridge.profile import THETA_SWITCH
from pendular.errors import NoSolutionError, check_range


class UnequalBridge(NamedTuple):
    """Sliding bridge between spheres R1, R2 [R0]: V [R0^3], S [R0], P [gamma/R0], filling angles
    beta1, beta2 and contact angle theta [rad], force [gamma R0] on each sphere (equal and
    opposite; 2 pi c from the first integral), and the contact angle residual on sphere 2."""

    V: float
    S: float
    P: float
    beta1: float
    beta2: float
    theta: float
    force: float
    R1: float
    R2: float


def _cap(R: float, beta: float) -> float:
    h = 2.0 * math.sin(0.5 * beta) ** 2
    return math.pi * R ** 3 * h * h * (3.0 - h) / 3.0


def shoot_unequal(beta1: float, P: float, S: float, theta: float, R1: float, R2: float,
                  rtol: float = 1e-12, tangent_event: bool = False) -> tuple[float, float, float, float, float]:
    """Shoot from sphere 1 at filling angle beta1 with contact angle theta.

    Stops on sphere 2, or with ``tangent_event`` where a + beta2 = pi/2 - theta (the
    tangent-angle event of :func:`pendular.bridge.profile.shoot`, well conditioned when
    the contact is nearly tangential).  Returns (beta2, theta2, V, c, G): c = r cos a - P r^2/2
    (first integral), G = (r^2 + (z2 - z)^2 - R2^2) / 2 the gap to sphere 2 (0 on the sphere).
    """
    z1 = -(R1 + 0.5 * S)
    z2 = R2 + 0.5 * S
    r_start = R1 * math.sin(beta1)
    z_start = z1 + R1 * math.cos(beta1)
    a_start = beta1 + theta - 0.5 * math.pi

    def rhs(_s, y):
        r, a = y[1], y[2]
        return [math.cos(a), math.sin(a), math.cos(a) / r - P, math.pi * r * r * math.cos(a)]

    def hit(_s, y):
        u = 0.5 * S - y[0]  # distance below the bottom of sphere 2
        return y[1] * y[1] + u * (2.0 * R2 + u)

    def tangent(_s, y):
        return y[2] + math.atan2(y[1], z2 - y[0]) - (0.5 * math.pi - theta)

    def axis(_s, y):
        return y[1] - 1e-9 * r_start

    stop = tangent if tangent_event else hit
    stop.terminal = True
    stop.direction = 1 if tangent_event else -1
    axis.terminal = True
    scale = min(r_start, 1.0 / abs(P)) if P != 0.0 else r_start
    sol = solve_ivp(rhs, (0.0, 4.0 * (S + R1 + R2)), [z_start, r_start, a_start, 0.0], method="DOP853",
                    rtol=rtol, atol=[rtol * scale, rtol * scale, rtol, rtol * scale ** 3],
                    events=(stop, axis), max_step=0.25 * scale + 0.05 * S)
    if sol.status != 1 or not sol.t_events[0].size:
        raise NoSolutionError(f"the profile from beta1 = {beta1!r}, P = {P!r} does not reach sphere 2")
    z, r, a, vol = sol.y_events[0][0]
    beta2 = math.atan2(r, z2 - z)
    theta2 = 0.5 * math.pi - beta2 - a
    V = vol - _cap(R1, beta1) - _cap(R2, beta2)
    u = 0.5 * S - z
    return beta2, theta2, V, r * math.cos(a) - 0.5 * P * r * r, 0.5 * (r * r + u * (2.0 * R2 + u))


def solve_sliding_unequal(V: float, S: float, theta: float, R1: float, R2: float,
                          *, rtol: float = 1e-12) -> UnequalBridge:
    """Exact sliding bridge of volume V [R0^3] at gap S [R0] between spheres R1, R2 [R0] with the
    same contact angle theta [rad] on both.  Starts from the Derjaguin-scaled equal-sphere bridge.

    For theta below THETA_SWITCH (as in the equal-sphere kernel) the condition on sphere 2 is
    imposed on the tangent-angle event (the event point must lie on the sphere), which
    stays well conditioned down to theta = 0.
    """
    V = check_range("V", V, 0.0, math.inf, lo_open=True, hi_open=True, unit="R0^3")
    S = check_range("S", S, 0.0, math.inf, hi_open=True, unit="R0")
    theta = check_range("theta", theta, 0.0, solver.THETA_MAX, unit="rad")
    R1 = check_range("R1", R1, 0.0, math.inf, lo_open=True, hi_open=True, unit="R0")
    R2 = check_range("R2", R2, 0.0, math.inf, lo_open=True, hi_open=True, unit="R0")
    xi = scaling.derjaguin_xi(R1, R2)
    guess = scaling.solve_sliding_scaled(V, S, theta, xi)
    # the contact radius of the Derjaguin bridge, xi sin(beta0), placed on sphere 1
    b1 = math.asin(min(0.99, xi * math.sin(guess.beta) / R1))
    r_c = xi * math.sin(guess.beta)
    P_scale = abs(guess.P) + 1.0 / r_c
    tangent_event = theta < THETA_SWITCH
    L = min(r_c, 1.0 / abs(guess.P)) if guess.P != 0.0 else r_c  # length scale of the gap residual

    def F(x):
        try:
            _b2, th2, vol, _c, G = shoot_unequal(x[0] * b1, x[1] * P_scale, S, theta, R1, R2, rtol,
                                                 tangent_event)
        except NoSolutionError:
            return [1.0, 1.0]
        return [G / L if tangent_event else th2 - theta, vol / V - 1.0]

    sol = root(F, [1.0, guess.P / P_scale], method="hybr", options={"xtol": 1e-13})
    if not sol.success or max(abs(v) for v in sol.fun) > 1e-9:
        raise NoSolutionError(f"no unequal-sphere bridge found for V = {V!r}, S = {S!r}, theta = {theta!r}, "
                              f"R1 = {R1!r}, R2 = {R2!r} ({sol.message})")
    beta1 = sol.x[0] * b1
    P = sol.x[1] * P_scale
    beta2, th2, vol, c, _G = shoot_unequal(beta1, P, S, theta, R1, R2, rtol, tangent_event)
    return UnequalBridge(V=vol, S=S, P=P, beta1=beta1, beta2=beta2, theta=th2, force=2.0 * math.pi * c,
                         R1=R1, R2=R2)


def derjaguin_error(V: float, S: float, theta: float, R1: float, R2: float) -> dict:
    """Relative errors of the Derjaguin scaling against the exact unequal-sphere bridge.

    Returns a dict with P_exact, P_derjaguin, rel_P = P_derjaguin / P_exact - 1, and the
    contact radii r1, r2 of the exact bridge against xi sin(beta0) of the scaled one.
    """
    ex = solve_sliding_unequal(V, S, theta, R1, R2)
    xi = scaling.derjaguin_xi(R1, R2)
    dj = scaling.solve_sliding_scaled(V, S, theta, xi)
    r_dj = xi * math.sin(dj.beta)
    return {"P_exact": ex.P, "P_derjaguin": dj.P, "rel_P": dj.P / ex.P - 1.0,
            "r1_exact": R1 * math.sin(ex.beta1), "r2_exact": R2 * math.sin(ex.beta2), "r_derjaguin": r_dj,
            "force_exact": ex.force, "force_derjaguin": dj.force}


def derjaguin_error_table(Vs, thetas, R1: float, R2: float, S: float = 0.0) -> np.ndarray:
    """rel_P of :func:`derjaguin_error` on a grid: float64 array (len(Vs), len(thetas))."""
    out = np.empty((len(Vs), len(thetas)))
    for i, V in enumerate(Vs):
        for j, th in enumerate(thetas):
            out[i, j] = derjaguin_error(V, S, th, R1, R2)["rel_P"]
    return out
