"""Exact capillary bridge between two equal spheres: the public Python API.

Units: lengths in the sphere radius R, volumes R^3, pressure gamma/R
(P = p_liquid - p_vapour, negative for concave bridges), force gamma R
(positive = attractive), angles in radians.  The numerics (arc-length shooting
with an 8th-order Dormand-Prince integrator and exact Jacobians) live in
:mod:`pendular.bridge.profile`; this module validates input, turns kernel status
codes into exceptions and returns frozen dataclasses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pendular.bridge import profile as _pr
from pendular.errors import DomainError, NoSolutionError, check_angle, check_range

THETA_MAX = math.radians(89.0)
"""Largest contact angle [rad] accepted by the sliding solver (the kernel works up to pi/2)."""

THETA_ROUNDOFF = 1e-9
"""Pinned contact angles down to -THETA_ROUNDOFF [rad] count as theta = 0 within solver accuracy."""

BETA_MAX = math.radians(85.0)
#: Smallest filling angle taken [rad]: a bridge pinned below it holds V ~ (pi/2) beta^4 ~ 1e-24 R^3,
#: far below the table (V_min = 1e-10); subnormal angles made the shooting divide by zero.
BETA_MIN = 1e-6
"""Largest filling angle [rad] accepted (and returned) by the solvers."""

__all__ = [
    "BETA_MAX", "THETA_MAX", "BridgeSolution", "solve_sliding", "solve_pinned",
    "rupture_gap_exact", "rupture_gap_willett", "rupture_bridge", "profile",
]


@dataclass(frozen=True)
class BridgeSolution:
    """One axisymmetric, mirror-symmetric capillary bridge between two unit spheres.

    V [R^3] total volume, S [R] surface gap, P [gamma/R] capillary pressure,
    beta [rad] filling angle, theta [rad] contact angle (through the liquid),
    r_neck [R] mid-plane radius (a neck or a bulge), force [gamma R] total capillary
    force on one sphere, 2 pi r_neck - pi r_neck^2 P (positive = attractive),
    mode "sliding" (theta imposed) or "pinned" (beta imposed).
    """

    V: float
    S: float
    P: float
    beta: float
    theta: float
    r_neck: float
    force: float
    mode: str


def _check_V_S(V: float, S: float) -> tuple[float, float]:
    V = check_range("V", V, 0.0, math.inf, lo_open=True, hi_open=True, unit="R^3")
    S = check_range("S", S, 0.0, math.inf, hi_open=True, unit="R")
    return V, S


def _solution(out: np.ndarray, S: float, mode: str) -> BridgeSolution:
    status, P, beta, theta, r0, force, V = (float(v) for v in out)
    return BridgeSolution(V=V, S=S, P=P, beta=beta, theta=theta, r_neck=r0, force=force, mode=mode)


def solve_sliding(V: float, S: float, theta: float, *, tol: float = _pr.TOL) -> BridgeSolution:
    """Bridge with a sliding contact line: volume V [R^3], gap S [R], contact angle theta [rad].

    Returns the stable solution (the branch connected to S = 0).  Raises
    DomainError for V <= 0, S < 0 or theta outside [0, THETA_MAX], and
    NoSolutionError beyond the rupture gap or where the filling angle would
    exceed BETA_MAX.
    """
    V, S = _check_V_S(V, S)
    theta = check_angle("theta", theta, 0.0, THETA_MAX)
    out = _pr.sliding_nb(V, S, theta, -1.0, 0.0, tol)
    status = int(out[0])
    if status == _pr.BEYOND_RUPTURE:
        st, S_star = _pr.rupture_gap_nb(V, theta, tol)
        extra = f" (exact rupture gap S* = {S_star:.8g} R)" if st == 0 else ""
        raise NoSolutionError(
            f"S = {S!r} R is beyond the rupture gap of a sliding bridge with V = {V!r} R^3, "
            f"theta = {theta!r} rad: allowed range [0, S*]{extra}")
    if status != 0:
        raise NoSolutionError(
            f"no sliding bridge found for V = {V!r} R^3, S = {S!r} R, theta = {theta!r} rad "
            f"(solver status {status})")
    sol = _solution(out, S, "sliding")
    if sol.beta > BETA_MAX:
        raise NoSolutionError(
            f"V = {V!r} R^3 gives a filling angle beta = {sol.beta:.6g} rad outside the allowed "
            f"range (0, {BETA_MAX:g}] rad")
    return sol


def solve_pinned(V: float, S: float, beta: float, *, tol: float = _pr.TOL) -> BridgeSolution:
    """Bridge with a pinned contact line: volume V [R^3], gap S [R], filling angle beta [rad].

    The contact angle theta follows from V.  Raises DomainError for bad input and
    NoSolutionError when no bridge with theta in [0, pi) exists (volume too small
    for that contact line, or the bridge has ruptured).
    """
    V, S = _check_V_S(V, S)
    beta = check_angle("beta", beta, 0.0, BETA_MAX)
    if not beta >= BETA_MIN:
        raise DomainError(f"beta = {beta!r} rad is outside the allowed range [{BETA_MIN:g}, {BETA_MAX:.6g}] rad")
    out = _pr.pinned_nb(V, S, beta, -1.0, 0.0, tol)
    status = int(out[0])
    if status != 0:
        raise NoSolutionError(
            f"no pinned bridge found for V = {V!r} R^3, S = {S!r} R, beta = {beta!r} rad "
            f"(solver status {status}; the bridge may have ruptured)")
    sol = _solution(out, S, "pinned")
    # theta = 0 is a legitimate (tangential) contact; allow the solver's round-off below it
    if not (-THETA_ROUNDOFF <= sol.theta < math.pi):
        raise NoSolutionError(
            f"a pinned bridge with V = {V!r} R^3, S = {S!r} R, beta = {beta!r} rad would need the "
            f"contact angle theta = {sol.theta:.6g} rad, outside the allowed range [0, pi)")
    return sol


def rupture_gap_exact(V: float, theta: float, *, tol: float = _pr.TOL) -> float:
    """Exact rupture gap S* [R] of a sliding bridge of volume V [R^3] and contact angle theta [rad].

    S* is where the stable constant-volume bridge ceases to exist (the fold of
    the family for theta below about 75 deg; closer to 90 deg the symmetric
    family loses stability at a bifurcation).  Only axisymmetric, mirror-symmetric
    bridges are considered.
    """
    return rupture_bridge(V, theta, tol=tol)[0]


def rupture_bridge(V: float, theta: float, *, tol: float = _pr.TOL) -> tuple[float, BridgeSolution]:
    """(S*, the marginally stable bridge at S*) for volume V [R^3] and contact angle theta [rad]."""
    V = check_range("V", V, 0.0, math.inf, lo_open=True, hi_open=True, unit="R^3")
    theta = check_angle("theta", theta, 0.0, THETA_MAX)
    out = _pr.rupture_nb(V, theta, tol)
    if int(out[0]) != 0:
        raise NoSolutionError(
            f"rupture gap not found for V = {V!r} R^3, theta = {theta!r} rad (solver status {int(out[0])})")
    S_star = float(out[7])
    return S_star, _solution(out[:7], S_star, "sliding")


def rupture_gap_willett(V: float, theta: float) -> float:
    """Willett's approximate rupture gap S0* = (1 + theta/2) V^(1/3) [R], theta in radians.

    Willett, Adams, Johnson & Seville, Langmuir 16, 9396 (2000), eq. 10; used by
    the model paper (sec. "Capillary bridges").
    """
    from pendular.bridge.scaling import willett_gap  # the formula's one place (scaling imports this module)

    V = check_range("V", V, 0.0, math.inf, lo_open=True, hi_open=True, unit="R^3")
    theta = check_angle("theta", theta, 0.0, math.pi / 2)
    return float(willett_gap(V, theta))


def profile(sol: BridgeSolution, n: int = 200, *, tol: float = _pr.TOL) -> tuple[np.ndarray, np.ndarray]:
    """Meridian of a solved bridge for plotting: (z, r) float64 arrays of length n + 1 [R].

    z runs from the lower contact line to the upper one (mid-plane z = 0, sphere
    centres at z = +-(1 + S/2)).
    """
    if n < 2:
        raise DomainError(f"n = {n!r} is outside the allowed range [2, inf)")
    half = max(1, n // 2)
    z, r = _pr.profile_points_nb(sol.r_neck, sol.P, sol.S, half, tol)
    if z.size == 0:
        raise NoSolutionError(f"could not integrate the profile of {sol!r}")
    z_full = np.concatenate([-z[::-1], z[1:]])
    r_full = np.concatenate([r[::-1], r[1:]])
    if z_full.size != n + 1:  # odd n: resample onto n + 1 points along z
        zz = np.linspace(z_full[0], z_full[-1], n + 1)
        r_full = np.interp(zz, z_full, r_full)
        z_full = zz
    return z_full, r_full
