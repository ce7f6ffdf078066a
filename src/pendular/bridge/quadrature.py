"""Independent second method for the equal-sphere bridge: first integral + adaptive quadrature.

Given the mid-plane radius r0 and the pressure P of a bridge (from any solver),
the Young-Laplace first integral

    r cos a - P r^2 / 2 = c = r0 - P r0^2 / 2        (a: tangent angle from the z axis)

gives the meridian as z(r) = int cot a dr with
1 - cos a = (r - r0)(1 - P (r + r0)/2) / r.  The square-root singularity at the
mid-plane (a = 0) is removed by r = r0 + sigma t^2 (sigma = +1 for a neck,
-1 for a bulge), after which the integrands are smooth; scipy.integrate.quad
does the integrals and scipy.optimize.brentq finds the contact with the sphere
r^2 + (1 + S/2 - z)^2 = 1.  Nothing here shares code with the ODE shooting of
:mod:`pendular.bridge.profile`, which is what makes it a check.

Only profiles whose radius is monotone between the mid-plane and the contact
line are handled (every bridge of the validated domain; the other ones raise).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from scipy.integrate import quad
from scipy.optimize import brentq

from pendular.errors import DomainError, NoSolutionError


class QuadratureBridge(NamedTuple):
    """Bridge quantities from the first integral: V [R^3], beta, theta [rad], z_c, r_c [R] of the
    contact line, force [gamma R] from the mid-plane (2 pi c) and from the contact line
    (2 pi r_c cos a_c - pi r_c^2 P)."""

    V: float
    beta: float
    theta: float
    z_c: float
    r_c: float
    force_neck: float
    force_contact: float


def _one_minus_cos(r: float, r0: float, P: float) -> float:
    return (r - r0) * (1.0 - 0.5 * P * (r + r0)) / r


def quadrature_bridge(r0: float, P: float, S: float, *, epsrel: float = 1e-13) -> QuadratureBridge:
    """Volume, filling and contact angles of the symmetric bridge with neck/bulge radius r0 [R],
    pressure P [gamma/R] between unit spheres at gap S [R], by quadrature of the first integral."""
    if not (r0 > 0.0) or not math.isfinite(P) or not (S >= 0.0):
        raise DomainError(f"r0 = {r0!r} must be > 0, P = {P!r} finite, S = {S!r} >= 0")
    q0 = 1.0 - P * r0  # sign of d^2 r/dz^2 at the mid-plane: > 0 neck, < 0 bulge
    if q0 == 0.0:
        raise DomainError(f"P r0 = 1 (P = {P!r}, r0 = {r0!r}) is a cylinder; no turning direction")
    sigma = 1.0 if q0 > 0.0 else -1.0
    # Monotone range of r: up to the next turning point 1 - P (r + r0)/2 = 0 (r1 = 2/P - r0),
    # and r > 0.  The contact must lie inside it.
    if sigma > 0.0:
        r_end = 2.0 / P - r0 if P > 0.0 else 2.0 + r0
        r_end = min(r_end, 1.0 + 1e-12)  # the contact radius is sin(beta) <= 1
        # stop well before the tangent turns back down (cos a = -1): a contact line needs
        # a < pi/2 + (a margin for pinned bridges with theta < 0)
        if _one_minus_cos(r_end, r0, P) > 1.5:
            r_end = brentq(lambda r: _one_minus_cos(r, r0, P) - 1.5, r0, r_end, xtol=1e-15)
    else:
        r_end = max(2.0 / P - r0, 0.0)
    t_end = math.sqrt(abs(r_end - r0))

    def r_of(t: float) -> float:
        return r0 + sigma * t * t

    def cos_a(t: float) -> float:
        r = r_of(t)
        return 1.0 - _one_minus_cos(r, r0, P)

    def dz_dt(t: float) -> float:
        r = r_of(t)
        qq = sigma * (1.0 - 0.5 * P * (r + r0))  # > 0 inside the monotone range
        ca = cos_a(t)
        return 2.0 * ca * math.sqrt(r / (qq * (1.0 + ca)))

    def z_of(t: float) -> float:
        if t == 0.0:
            return 0.0
        val, _err = quad(dz_dt, 0.0, t, epsabs=0.0, epsrel=epsrel, limit=200)
        return val

    zc = 1.0 + 0.5 * S

    def gap(t: float) -> float:
        r = r_of(t)
        u = 0.5 * S - z_of(t)
        return r * r + u * (2.0 + u)

    # bracket the first crossing of the sphere on a coarse scan in t
    n_scan = 64
    t_lo = 0.0
    t_hi = None
    for k in range(1, n_scan + 1):
        t = t_end * k / n_scan * (1.0 - 1e-12)
        g = gap(t)
        if g <= 0.0:
            t_hi = t
            break
        t_lo = t
    if t_hi is not None:
        t_c = brentq(gap, t_lo, t_hi, xtol=1e-17, rtol=1e-15, maxiter=200)
    else:
        # No sign change: a contact angle theta = 0 touches the sphere tangentially (a double
        # root of the gap).  Take the point where the tangent is parallel to the sphere,
        # a + beta = pi/2 (a simple root), and require it to lie on the sphere.
        def psi(t: float) -> float:
            r = r_of(t)
            omc_t = _one_minus_cos(r, r0, P)
            a = math.atan2(sigma * math.sqrt(max(0.0, omc_t * (2.0 - omc_t))), 1.0 - omc_t)
            return a + math.atan2(r, zc - z_of(t)) - 0.5 * math.pi
        ts = [t_end * k / n_scan * (1.0 - 1e-12) for k in range(n_scan + 1)]
        vals = [psi(t) for t in ts]
        k = next((k for k in range(1, len(ts)) if (vals[k - 1] < 0.0) != (vals[k] < 0.0)), None)
        if k is None:
            raise NoSolutionError(f"the profile r0 = {r0!r}, P = {P!r} does not reach the sphere at "
                                  f"S = {S!r} while monotone in r")
        t_c = brentq(psi, ts[k - 1], ts[k], xtol=1e-17, rtol=1e-15, maxiter=200)
        tol_gap = 1e-9 * max(r_of(t_c), 1e-300) ** 2
        if abs(gap(t_c)) > tol_gap:
            raise NoSolutionError(f"the profile r0 = {r0!r}, P = {P!r} misses the sphere at S = {S!r} "
                                  f"(closest gap {gap(t_c):.3g})")
    r_c = r_of(t_c)
    z_c = z_of(t_c)
    beta = math.atan2(r_c, zc - z_c)
    # a_c from the sine, well conditioned near a = 0: sin a = sigma sqrt((1 - cos a)(1 + cos a))
    omc = _one_minus_cos(r_c, r0, P)
    a_c = math.atan2(sigma * math.sqrt(max(0.0, omc * (2.0 - omc))), 1.0 - omc)
    theta = 0.5 * math.pi - beta - a_c
    half, _err = quad(lambda t: math.pi * r_of(t) ** 2 * dz_dt(t), 0.0, t_c, epsabs=0.0,
                      epsrel=epsrel, limit=200)
    h = 2.0 * math.sin(0.5 * beta) ** 2
    cap = math.pi * h * h * (3.0 - h) / 3.0
    V = 2.0 * (half - cap)
    c = r0 - 0.5 * P * r0 * r0
    force_contact = 2.0 * math.pi * r_c * (1.0 - omc) - math.pi * r_c * r_c * P
    return QuadratureBridge(V=V, beta=beta, theta=theta, z_c=z_c, r_c=r_c,
                            force_neck=2.0 * math.pi * c, force_contact=force_contact)
