"""Derjaguin scaling of the equal-sphere bridge to beads of unequal radii.

Model paper, sec. "Capillary bridges" (after Willett et al., Langmuir 16, 9396
(2000)): with the Derjaguin radius R_c = 2 R1 R2 / (R1 + R2) and xi = R_c / R0,

    P(V, S, theta)   = P0(V / xi^3, S / xi, theta) / xi
    P~(V, S, beta)   = P~0(V / xi^3, S / xi, beta) / xi
    S*(V, theta)     = xi S0*(V / xi^3, theta)

where the subscript 0 denotes the bridge between two unit spheres.  Angles are
unchanged; lengths (neck radius) scale with xi, the force (gamma x length) with xi.
All lengths here are in units of R0.

Two numba kernels (callable from other kernels) hold the parts used in the hot
loops: :func:`unit_spheres_nb`, the map (V, S) -> (V / xi^3, S / xi) and 1 / xi
(the hysteresis kernels), and :func:`willett_gap_nb`, Willett's rupture gap with
this scaling (the agitation's liquid events; its unit-sphere form is
:func:`pendular.bridge.solver.rupture_gap_willett`).
"""

from __future__ import annotations

import numpy as np

from typing import TYPE_CHECKING

from pendular._jit import jit
from pendular.errors import check_range

if TYPE_CHECKING:
    from pendular.bridge.solver import BridgeSolution

# The exact solver (pendular.bridge.profile / solver) is imported by the functions that solve,
# not here: the hysteresis kernels import this module for unit_spheres_nb, and importing the
# solver loads (or, on a cold cache, compiles) its entry points, which a NumPy-backend run or
# a run on the fast laws alone never needs.


def _solver():
    from pendular.bridge import solver

    return solver


def _tol(tol: float | None) -> float:
    from pendular.bridge import profile

    return profile.TOL if tol is None else tol

__all__ = [
    "derjaguin_xi", "scale_solution", "solve_sliding_scaled", "solve_pinned_scaled",
    "rupture_gap_exact_scaled", "rupture_gap_willett_scaled", "unit_spheres_nb", "willett_gap",
    "willett_gap_nb",
]


#: Bead radii [R0] the scaling accepts. Beyond them V / xi^3 and S / xi under- or
#: overflow double precision (xi = 1e-300 made xi^3 = 0: a ZeroDivisionError).
R_MIN, R_MAX = 1e-6, 1e6


@jit
def unit_spheres_nb(V, S, xi):
    """Derjaguin map to unit spheres: (V0, S0, inv) = (V / xi^3, S / xi, 1 / xi); then P = P0 inv.

    Written with one division (inv^3 V, not V / xi^3) as in the hysteresis kernels that use it.
    """
    inv = 1.0 / xi
    return V * inv * inv * inv, S * inv, inv


def _willett_gap(V, theta, xi):
    # The one place of the formula: the body of the kernel and of the NumPy version. xi^3 is
    # written as products, which is what numba makes of xi ** 3 (NumPy would call pow), so
    # both give the same bits.
    return xi * (1.0 + 0.5 * theta) * (V / (xi * xi * xi)) ** (1.0 / 3.0)


willett_gap_nb = jit(_willett_gap)
"""willett_gap_nb(V, theta, xi): Derjaguin-scaled Willett rupture gap [R0] (numba kernel, scalars).

xi S0*(V / xi^3, theta) with S0* = (1 + theta/2) V^(1/3) (Willett, Adams, Johnson &
Seville, Langmuir 16, 9396 (2000), eq. 10; theta in radians); xi cancels for this
formula, up to rounding.  No input checks.
"""


def willett_gap(V, theta, xi=1.0):
    """NumPy version of :func:`willett_gap_nb` (arrays broadcast; bit-identical to the kernel)."""
    return _willett_gap(np.asarray(V, float), theta, np.asarray(xi, float))


def derjaguin_xi(R1: float, R2: float) -> float:
    """xi = R_c / R0 = 2 R1 R2 / (R1 + R2) for bead radii R1, R2 [R0] in [R_MIN, R_MAX]."""
    R1 = check_range("R1", R1, R_MIN, R_MAX, unit="R0")
    R2 = check_range("R2", R2, R_MIN, R_MAX, unit="R0")
    return 2.0 * R1 * R2 / (R1 + R2)


def _xi(xi: float) -> float:
    # xi of radii in [R_MIN, R_MAX] lies in [R_MIN, 2 R_MAX)
    return check_range("xi", xi, R_MIN, 2.0 * R_MAX)


def scale_solution(sol0: BridgeSolution, xi: float) -> BridgeSolution:
    """Map a unit-sphere solution to spheres of radius xi [R0]: V xi^3, S xi, P / xi, r xi, force xi."""
    xi = _xi(xi)
    from pendular.bridge.solver import BridgeSolution

    return BridgeSolution(V=sol0.V * xi ** 3, S=sol0.S * xi, P=sol0.P / xi, beta=sol0.beta,
                          theta=sol0.theta, r_neck=sol0.r_neck * xi, force=sol0.force * xi,
                          mode=sol0.mode)


def solve_sliding_scaled(V: float, S: float, theta: float, xi: float, *, tol: float | None = None) -> BridgeSolution:
    """Sliding bridge of volume V [R0^3] at gap S [R0] between beads with Derjaguin factor xi."""
    xi = _xi(xi)
    return scale_solution(_solver().solve_sliding(V / xi ** 3, S / xi, theta, tol=_tol(tol)), xi)


def solve_pinned_scaled(V: float, S: float, beta: float, xi: float, *, tol: float | None = None) -> BridgeSolution:
    """Pinned bridge of volume V [R0^3] at gap S [R0] and filling angle beta, Derjaguin factor xi."""
    xi = _xi(xi)
    return scale_solution(_solver().solve_pinned(V / xi ** 3, S / xi, beta, tol=_tol(tol)), xi)


def rupture_gap_exact_scaled(V: float, theta: float, xi: float, *, tol: float | None = None) -> float:
    """S* = xi S0*(V / xi^3, theta) [R0] with the exact unit-sphere rupture gap S0*."""
    xi = _xi(xi)
    return xi * _solver().rupture_gap_exact(V / xi ** 3, theta, tol=_tol(tol))


def rupture_gap_willett_scaled(V: float, theta: float, xi: float) -> float:
    """S* = xi S0*(V / xi^3, theta) [R0] with Willett's S0* = (1 + theta/2) V^(1/3)."""
    xi = _xi(xi)
    return xi * _solver().rupture_gap_willett(V / xi ** 3, theta)
