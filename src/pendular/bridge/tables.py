"""The bridge manifold table: build from the exact solver, cache on disk, compiled lookups.

One table holds the sliding-contact-line manifold of the equal-sphere bridge
(unit radius) on a regular grid and gives all four functions the dynamics needs,
consistently: P(V,S,theta), beta(V,S,theta) directly, and theta(V,S,beta),
P~(V,S,beta) by inverting beta in theta.

Axes (uniform in these coordinates; all maps analytic, so a lookup finds its cell in O(1)):
  x = ln V                  in [ln V_min, ln V_max]
  q = 1 - sqrt(1 - T/T*)    in [0, 1],   T = ln(1 + S/sqrt(V)),  T* = T(S*(V, theta))
  phi(theta)                in [theta_min, theta_max]   (radians),
      t = (theta - theta_min)/W = (1 - m) v + m v^2,   W = theta_max - theta_min,
      phi = theta_min + W (1 + (y + a y^3)/(1 + a))/2,  y = 2 v - 1,
      m = ``theta_quad``, a = ``theta_stretch`` (``_tmap``)
t is a polynomial of v (no singularity added where theta is smooth; the cubic's
inverse v(phi) is analytic, its nearest complex singularity at y = +-i/sqrt(3a)). The
quadratic makes the theta nodes 1/(1 - m) times denser at theta_min than uniform:
close to rupture the pressure has structure on a scale of a few degrees at
theta -> 0. The cubic makes them denser at both ends by 1 + 3a relative to the
middle (the end of the symmetric family at large theta). a = m = 0 is the uniform
theta axis.
``q = 0`` is S = 0 exactly and ``q = 1`` the exact rupture gap S*. The square root
removes the fold singularity at rupture (S* - S ~ (branch parameter)^2); the
logarithm of S/sqrt(V) resolves the small-volume boundary layer S ~ sqrt(V)
where a small bridge's pressure changes from -cos(theta) sqrt(2 pi/V) to
-2 cos(theta)/S (with q linear in S the layer would be q ~ V^(1/6), i.e. 0.02
at V = 1e-10, and need hundreds of nodes).

Stored (smooth, finite and O(1) as V -> 0) on (nx, nq, ntheta):
  p_hat = P D,  D = sqrt(S^2 + 2V/pi)   (-> -2 cos(theta): the thin-gap small bridge
                has P = -2 cos(theta)/(S + r^2) = -2 cos(theta)/D; p_hat then has no
                boundary layer in S, only corrections)
  c_hat = (beta/beta_ref - 1) / V^(1/4),  beta_ref^2 = sqrt(S^2 + 2V/pi) - S
beta_ref is the theta-free leading order of a small bridge (thin-gap volume
V = pi r^2 S + pi r^4/2 at contact radius r = beta); the contact angle enters
beta only at relative order V^(1/4). Storing the correction c_hat keeps that
theta dependence, on which the pinned inversion theta(V, S, beta) lives, at
full relative accuracy (interpolating beta itself would bury it under the
interpolation error of the theta-free part at small V); and on (nx, ntheta)
s_hat = S*/V^(1/3). Interpolation is local tensor-product cubic Lagrange
(O(h^4)); along x, s_hat is a cubic in V^(1/3) instead of ln V (``_swx``);
S = 0 uses a 2-D fast path. s_hat lives on its own grid, ``TableSpec.s_refine``
(default 3) times finer in x and phi: near the fold an S* error d costs ~sqrt(d)
in P, so S* must be good to ~1e-7 for P to be good to 1e-4 up to S*.

The exact band. Along a curve theta_c(V) (84 deg at V = 0.02, 80 deg at 0.1,
73 deg at 0.5, 69 deg at 1) the stable branch of the constant-volume family
passes through a crossing with a second branch, and which one continues it
switches there: S*(V, theta) jumps, and below theta_c rises like
-sqrt(theta_c - theta) (``profile._fold``). P at fixed q is then discontinuous in
theta and no smooth interpolant reaches 1e-4 within a few cells of it. Lookups
at S > 0 whose (V, theta) lies within ``TableSpec.band_margin_deg`` of theta_c
(``_in_band``; about 2 % of the default domain) call the exact solver instead
(``profile.sliding_nb`` / ``pinned_nb`` / ``rupture_nb``, ~0.1-2 ms each; dP/dV
by a central difference of three exact solves).
The array lookups at general S (``sliding_lookup_many``, ``sliding_P_many``) run in
blocks of points (``_sliding_block``): the same interpolant, to round-off.

Building. The S* grid (36 100 folds for the default) is filled row by row in theta:
each node's fold by Newton iteration on the extended fold system from the two
previous nodes (``profile.fold_from_nb``, 3-5 shots instead of the ~50 of a
continuation from S = 0), with full solves (``profile.rupture_nb``) wherever that
iteration fails or moves S* away from the extrapolation, around each row's S*
peak (the branch crossing, where two folds lie close together), and at the last
node of every row as a check (``_fold_grid``). The q lines are then solved along q
from S = 0, each warm-started from the previous node.
Below V_min at S = 0 the small-volume asymptotics of touching spheres
P sqrt(V) -> -cos(theta) sqrt(2 pi), beta V^(-1/4) -> (2/pi)^(1/4)
are continued as p_hat = -2 cos(theta) + c1 V^(1/4) + c2 V^(1/2) (and c_hat
linear in V^(1/4), the same two-term series for beta), with the coefficients
fixed by the table's value and slope at V_min (continuous, with a continuous
derivative).

Measured accuracy and its limits: docs/DESIGN.md ("The bridge manifold table")
and ``table_info``.

Kernels return a status (int, 0 = ok, see ``STATUS_*``); the Python wrappers
``sliding``, ``pinned``, ``rupture_gap``, ``sliding_dPdV_array`` raise
:class:`~pendular.errors.DomainError` / :class:`~pendular.errors.NoSolutionError`.
Derjaguin scaling for unequal radii is the caller's job (see docs/DESIGN.md).
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import os
import time
import types
import warnings
from pathlib import Path
from typing import NamedTuple

import numba
import numpy as np
from numba.core import types as nbtypes
from numba.extending import overload

from pendular._jit import jit, pjit
from pendular.bridge import profile as _exact
from pendular.bridge._interp import (dweights, dweights_np, stencil, stencil_np, tensor_sum3, tensor_sum3_np,
                                     tensor_sum3_pair, weights, weights_np)
from pendular.errors import DomainError, NoSolutionError

TABLE_FORMAT = "pendular-bridge-table-10"
"""Version of the table layout; part of the cache key."""

STATUS_OK = 0
STATUS_THETA_BELOW = 1   # pinned: root theta < theta_min; theta_min (and P there) returned
STATUS_THETA_ABOVE = 2   # pinned: root theta > theta_max; theta_max (and P there) returned
STATUS_V_RANGE = 3       # V <= 0, not finite, V > V_max, or V < V_min with S > 0
STATUS_S_RANGE = 4       # S < 0 or not finite
STATUS_RUPTURED = 5      # S > S*(V, theta): no bridge
STATUS_THETA_RANGE = 6   # sliding/rupture: theta outside the table's range
STATUS_BETA_RANGE = 7    # pinned: beta <= 0 or not finite
STATUS_NO_CONVERGENCE = 8

STATUS_TEXT = {
    STATUS_OK: "ok",
    STATUS_THETA_BELOW: "pinned contact angle below the table's theta range",
    STATUS_THETA_ABOVE: "pinned contact angle above the table's theta range",
    STATUS_V_RANGE: "volume outside the table's range",
    STATUS_S_RANGE: "gap negative or not finite",
    STATUS_RUPTURED: "gap beyond the rupture gap S*(V, theta)",
    STATUS_THETA_RANGE: "contact angle outside the table's theta range",
    STATUS_BETA_RANGE: "filling angle not positive or not finite",
    STATUS_NO_CONVERGENCE: "pinned inversion did not converge",
}

_P_INF = 2.0                               # P D -> -2 cos(theta), i.e. P -> -cos(theta) sqrt(2 pi/V)
_TWO_PI_INV = 2.0 / math.pi
_SQRT_TWO_PI_INV = math.sqrt(2.0 / math.pi)
_QRT_TWO_PI_INV = math.sqrt(math.sqrt(2.0 / math.pi))
_X_TOL = 1e-12                             # relative slack on the x range (round-off of ln/exp)
_R_TOL = 1e-12                             # S/S* slack (in T/T*) at the rupture gap itself
_NEWTON_TOL = 1e-13                        # rad
_NEWTON_MAXIT = 100


class BridgeTable(NamedTuple):
    """Sliding-bridge manifold on a regular (x = ln V, q, phi(theta)) grid; numba-typable.

    Arrays are float64, C-contiguous: ``p``, ``b`` of shape (nx, nq, ntheta) hold
    p_hat = P sqrt(S^2 + 2V/pi) and c_hat (module docstring); ``s`` (nx, ntheta)
    holds S*/V^(1/3); ``p0``, ``b0`` (nx, ntheta) are the S = 0 planes (copies for
    the fast path). ``ht`` is the node step in phi; ``tk`` = a of the theta map
    (0: uniform theta). ``s`` lives on its own grid, ``s_refine`` times finer in x and
    phi than ``p`` (steps ``hxs``, ``hts``; every ``s_refine``-th node is a node of ``p``).
    ``band_lo``, ``band_hi`` (nx - 1,): per x cell, the phi interval around the branch
    crossing theta_c(V) where lookups at S > 0 go to the exact solver (``_in_band``);
    empty (lo > hi) where S* has no interior maximum in theta. The other trailing floats are build
    metadata (see :func:`table_info`). ``pb`` (nx, nq, ntheta, 2) is p and b
    interleaved, for the general-S array lookups (one cache line holds both tables'
    stencil rows); derived from p, b by :func:`_assemble` / :func:`load_table`, never
    stored on disk. A table made by hand may leave it None (or any non-array): those
    lookups then read p and b (same values).
    """

    x0: float
    hx: float
    hq: float
    t0: float
    ht: float
    x_max: float
    t_max: float
    p: np.ndarray
    b: np.ndarray
    s: np.ndarray
    p0: np.ndarray
    b0: np.ndarray
    build_time_s: float
    check_theta_max: float
    n_check: float
    err_P_max: float
    err_P_rms: float
    err_P0_max: float
    err_beta_max: float
    err_beta_rms: float
    err_theta_max: float
    err_theta_rms: float
    err_Sstar_max: float
    err_Sstar_rms: float
    tk: float = 0.0
    tm: float = 0.0
    hxs: float = 0.0
    hts: float = 0.0
    band_frac: float = 0.0
    r_exact: float = 2.0
    band_lo: np.ndarray = np.zeros(0)
    band_hi: np.ndarray = np.zeros(0)
    pb: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class TableSpec:
    """Grid of a bridge table. Volumes in R^3, angles in radians.

    ``theta_stretch`` = a of the theta map (module docstring; 0 = uniform).
    ``band_margin_deg``: half-width [deg of the mapped theta] of the exact band beyond
    the branch crossing theta_c(V) (``_crossing_band``). ``q_exact`` < 1: lookups with
    q > q_exact (the last (1 - q_exact)^2 of T/T*, next to the fold) and beyond the
    tabulated S* also go to the exact solver (the fine preset's 1e-6 needs it there:
    an S* error d costs ~sqrt(d) in P at the fold).
    ``s_refine``: the S* field is tabulated that many times finer in x and theta than
    P and beta. It is 2-D, so this is cheap, and near the fold an S* error d costs
    about sqrt(d) in P (module docstring); its interpolation error falls like
    s_refine^-4.
    ``check_theta_max`` bounds the theta range over which the interpolation error
    is measured (the documented accuracy domain); ``n_check`` random off-grid
    points (seeded by ``seed``) are compared with the exact solver.
    """

    V_min: float = 1e-10
    V_max: float = 1.0
    nx: int = 64
    nq: int = 32
    ntheta: int = 64
    theta_min: float = 0.0
    theta_max: float = math.radians(85.0)
    theta_stretch: float = 0.3
    theta_quad: float = 0.5
    check_theta_max: float = math.radians(80.0)
    n_check: int = 2000
    seed: int = 20261214
    s_refine: int = 3
    band_margin_deg: float = 6.75
    q_exact: float = 1.0

    def __post_init__(self):
        if not (0.0 <= self.band_margin_deg <= 30.0):
            raise DomainError(f"TableSpec band_margin_deg = {self.band_margin_deg!r} is outside the allowed range [0, 30]")
        if not (0.5 <= self.q_exact <= 1.0):
            raise DomainError(f"TableSpec q_exact = {self.q_exact!r} is outside the allowed range [0.5, 1]")
        if not (isinstance(self.s_refine, int) and 1 <= self.s_refine <= 8):
            raise DomainError(f"TableSpec s_refine = {self.s_refine!r} is outside the allowed range: an integer in [1, 8]")
        if not (0.0 < self.V_min < self.V_max):
            raise DomainError(f"TableSpec V_min = {self.V_min!r}, V_max = {self.V_max!r}: need 0 < V_min < V_max")
        for name in ("nx", "nq", "ntheta"):
            if int(getattr(self, name)) < 4:
                raise DomainError(f"TableSpec {name} = {getattr(self, name)!r} is outside the allowed range [4, inf)")
        if not (0.0 <= self.theta_stretch <= 10.0):
            raise DomainError(f"TableSpec theta_stretch = {self.theta_stretch!r} is outside the allowed range [0, 10]")
        if not (0.0 <= self.theta_quad < 1.0):
            raise DomainError(f"TableSpec theta_quad = {self.theta_quad!r} is outside the allowed range [0, 1)")
        if not (self.theta_min < self.theta_max):
            raise DomainError(f"TableSpec theta_min = {self.theta_min!r} must be < theta_max = {self.theta_max!r}")


PRESETS: dict[str, TableSpec] = {
    "default": TableSpec(),
    "fine": TableSpec(nx=192, nq=96, ntheta=192, n_check=3000, s_refine=2, q_exact=0.999),
}
"""Named grids. The errors they reach are measured at build time (``table_info``)."""


class SolverFns(NamedTuple):
    """The exact solver core used to build a table (numba dispatchers + a version string).

    ``sliding(V, S, theta, r0_guess, P_guess) -> out[7]`` with out = [status, P, beta,
    theta, r_neck, force, V] (r0_guess <= 0 means "none"), and
    ``rupture(V, theta) -> out[8]``, the bridge at the rupture fold with S* in out[7]
    (pendular.bridge.profile.rupture_nb); the q = 1 nodes are taken from it.
    Optional ``fold_from(V, theta, r0, P, S) -> out[8]``: the same fold by Newton
    iteration from a nearby fold point (profile.fold_from_nb). With it the S* grid
    is filled by continuation along theta (``_fold_grid``), several times faster;
    without it every node is a full ``rupture`` solve.
    """

    sliding: object
    rupture: object
    version: str
    fold_from: object = None


# --------------------------------------------------------------------------- kernels

# The stencil sums are unrolled by hand: indexing a weight tuple with a loop
# variable makes numba spill it to memory, which costs several times the arithmetic.

@jit
def _r2(a, i, k, w):
    return w[0] * a[i, k] + w[1] * a[i, k + 1] + w[2] * a[i, k + 2] + w[3] * a[i, k + 3]


@jit
def _r3(a, i, j, k, w):
    return w[0] * a[i, j, k] + w[1] * a[i, j, k + 1] + w[2] * a[i, j, k + 2] + w[3] * a[i, j, k + 3]


@jit
def _d4(w, r0, r1, r2, r3):
    return w[0] * r0 + w[1] * r1 + w[2] * r2 + w[3] * r3


@jit
def _sum2(a, ix, wx, dwx, it, wt, dwt):
    """Value, d/du_x, d/du_t, d2/du_x du_t of the 2-D stencil sum over ``a[ix:ix+4, it:it+4]``."""
    r0 = _r2(a, ix, it, wt)
    r1 = _r2(a, ix + 1, it, wt)
    r2 = _r2(a, ix + 2, it, wt)
    r3 = _r2(a, ix + 3, it, wt)
    s0 = _r2(a, ix, it, dwt)
    s1 = _r2(a, ix + 1, it, dwt)
    s2 = _r2(a, ix + 2, it, dwt)
    s3 = _r2(a, ix + 3, it, dwt)
    return (_d4(wx, r0, r1, r2, r3), _d4(dwx, r0, r1, r2, r3),
            _d4(wx, s0, s1, s2, s3), _d4(dwx, s0, s1, s2, s3))


@jit
def _sum2v(a, ix, wx, it, wt):
    """Value of the 2-D stencil sum (fast path, no derivatives)."""
    return _d4(wx, _r2(a, ix, it, wt), _r2(a, ix + 1, it, wt), _r2(a, ix + 2, it, wt), _r2(a, ix + 3, it, wt))


@jit
def _plane(a, i, iq, wq, dwq, it, wt, dwt):
    """Sums over (q, theta) at x-node i: (value, d/du_q, d/du_t)."""
    r0 = _r3(a, i, iq, it, wt)
    r1 = _r3(a, i, iq + 1, it, wt)
    r2 = _r3(a, i, iq + 2, it, wt)
    r3 = _r3(a, i, iq + 3, it, wt)
    s0 = _r3(a, i, iq, it, dwt)
    s1 = _r3(a, i, iq + 1, it, dwt)
    s2 = _r3(a, i, iq + 2, it, dwt)
    s3 = _r3(a, i, iq + 3, it, dwt)
    return _d4(wq, r0, r1, r2, r3), _d4(dwq, r0, r1, r2, r3), _d4(wq, s0, s1, s2, s3)


@jit
def _plane_v(a, i, iq, wq, it, wt):
    return _d4(wq, _r3(a, i, iq, it, wt), _r3(a, i, iq + 1, it, wt), _r3(a, i, iq + 2, it, wt),
               _r3(a, i, iq + 3, it, wt))


@jit
def _sum3v(a, ix, wx, iq, wq, it, wt):
    """Value of the 3-D stencil sum (no derivatives)."""
    return _d4(wx, _plane_v(a, ix, iq, wq, it, wt), _plane_v(a, ix + 1, iq, wq, it, wt),
               _plane_v(a, ix + 2, iq, wq, it, wt), _plane_v(a, ix + 3, iq, wq, it, wt))


@jit
def _sum3(a, ix, wx, dwx, iq, wq, dwq, it, wt, dwt):
    """Value and the three partial derivatives (in local units) of the 3-D stencil sum."""
    v0, q0, t0 = _plane(a, ix, iq, wq, dwq, it, wt, dwt)
    v1, q1, t1 = _plane(a, ix + 1, iq, wq, dwq, it, wt, dwt)
    v2, q2, t2 = _plane(a, ix + 2, iq, wq, dwq, it, wt, dwt)
    v3, q3, t3 = _plane(a, ix + 3, iq, wq, dwq, it, wt, dwt)
    return (_d4(wx, v0, v1, v2, v3), _d4(dwx, v0, v1, v2, v3),
            _d4(wx, q0, q1, q2, q3), _d4(wx, t0, t1, t2, t3))


@jit
def _tmap(tab, theta):
    """Mapped theta coordinate phi(theta) [rad] (nodes uniform in phi) and dphi/dtheta.

    t = (theta - t0)/W = (1 - m) v + m v^2 (W = t_max - t0, m = ``tab.tm``), solved for
    v in closed form, then phi = t0 + W (1 + (y + a y^3)/(1 + a))/2, y = 2 v - 1
    (a = ``tab.tk``). t is a polynomial of v, so the quadratic adds no singularity to a
    function smooth in theta (v(phi), the cubic's inverse, is analytic with its
    nearest complex singularity at y = +-i/sqrt(3a)). The quadratic makes the nodes 1/(1 - m)
    times denser at theta = t0 than at 1/(1 + m) at t_max: close to rupture P(theta)
    has structure on a scale of a few degrees above theta = 0 (P - P(0) ~ theta^k
    with k drifting from 2 at 0.25 deg to 1.65 at 8 deg). The cubic puts the nodes
    closer together at both ends by 1 + 3a relative to the middle (the end of the
    symmetric family at large theta varies fastest). a = m = 0 is the uniform axis phi = theta. Only a square
    root and polynomials, no transcendental function: the S = 0 loops stay
    vectorisable (an exp here cost 40 % of their throughput).
    """
    w = tab.t_max - tab.t0
    t = (theta - tab.t0) / w
    m = tab.tm
    r = 1.0 - m
    d = math.sqrt(r * r + 4.0 * m * t)
    # root of m v^2 + r v - t = 0; (d - r)/(2m) cancels at small t, but only to an absolute
    # error ~ 1e-16 in v (what the stencil sees), and 0.5/m is loop-invariant (hoisted),
    # where the cancellation-free 2 t/(r + d) puts a division on every lookup
    v = (d - r) * (0.5 / m) if m > 0.0 else t
    y = 2.0 * v - 1.0
    c = 1.0 / (1.0 + tab.tk)
    return (tab.t0 + 0.5 * w * (1.0 + (y + tab.tk * y * y * y) * c),
            (1.0 + 3.0 * tab.tk * y * y) * c / d)


@jit
def _swx_consts(hx):
    """Loop invariants of :func:`_swx` for x-step ``hx``: (c = hx/3, rho, rho^2, rho^3, 1/den_0..3)."""
    c = hx / 3.0
    r1 = math.exp(c)
    r2 = r1 * r1
    r3 = r2 * r1
    d0 = 1.0 / ((1.0 - r1) * (1.0 - r2) * (1.0 - r3))
    d1 = 1.0 / ((r1 - 1.0) * (r1 - r2) * (r1 - r3))
    d2 = 1.0 / ((r2 - 1.0) * (r2 - r1) * (r2 - r3))
    d3 = 1.0 / ((r3 - 1.0) * (r3 - r1) * (r3 - r2))
    return c, r1, r2, r3, d0, d1, d2, d3


@jit
def _swx_w(k, z):
    """The four weights of :func:`_swx` at z = exp(c ux), from the constants ``k`` of :func:`_swx_consts`."""
    _, r1, r2, r3, d0, d1, d2, d3 = k
    a0 = z - 1.0
    a1 = z - r1
    a2 = z - r2
    a3 = z - r3
    return (a1 * a2 * a3 * d0, a0 * a2 * a3 * d1, a0 * a1 * a3 * d2, a0 * a1 * a2 * d3)


@jit
def _swx(hx, ux):
    """x-weights of the S* field: cubic Lagrange in z = V^(1/3) on the stencil's 4 x-nodes.

    ``ux`` is the local coordinate of :func:`stencil` (x = ln V, step ``hx``); returns
    the four weights and their d/du. s_hat = S*/V^(1/3) is close to a low-order
    polynomial in V^(1/3) (the small-bridge expansion), not in ln V: in z its
    interpolation error is 10 - 70 times smaller at V > 1e-2, and near the fold an
    error d in S* costs ~sqrt(d) in P. Nodes are z = rho^k (k = 0..3, rho = e^(hx/3))
    relative to the first; the denominators are loop-invariant (:func:`_swx_consts`).
    """
    k = _swx_consts(hx)
    c = k[0]
    z = math.exp(c * ux)
    a0 = z - 1.0
    a1 = z - k[1]
    a2 = z - k[2]
    a3 = z - k[3]
    d0, d1, d2, d3 = k[4], k[5], k[6], k[7]
    zu = c * z  # dz/du
    return (_swx_w(k, z),
            ((a2 * a3 + a1 * a3 + a1 * a2) * zu * d0, (a2 * a3 + a0 * a3 + a0 * a2) * zu * d1,
             (a1 * a3 + a0 * a3 + a0 * a1) * zu * d2, (a1 * a2 + a0 * a2 + a0 * a1) * zu * d3))


@jit
def _check_inputs(tab, V, S, theta):
    """Status of (V, S, theta) before any lookup; NaN fails every comparison."""
    if not (V > 0.0) or not (V < np.inf):
        return STATUS_V_RANGE
    if not (S >= 0.0) or not (S < np.inf):
        return STATUS_S_RANGE
    if not (theta >= tab.t0) or not (theta <= tab.t_max):
        return STATUS_THETA_RANGE
    x = math.log(V)
    slack = _X_TOL * (1.0 + abs(tab.x_max))
    if x > tab.x_max + slack:
        return STATUS_V_RANGE
    if x < tab.x0 - slack and S != 0.0:
        return STATUS_V_RANGE
    return STATUS_OK


@jit
def _s0_eval(tab, x, theta):
    """S = 0: (p_hat, c_hat, dp/dx, dc/dx, dp/dtheta, dc/dtheta), small-V continuation below x0."""
    nx = tab.p0.shape[0]
    nt = tab.p0.shape[1]
    ph, ph_t = _tmap(tab, theta)
    it, ut = stencil(ph, tab.t0, tab.ht, nt)
    wt = weights(ut)
    dwt = dweights(ut)
    xe = x if x > tab.x0 else tab.x0
    ix, ux = stencil(xe, tab.x0, tab.hx, nx)
    wx = weights(ux)
    dwx = dweights(ux)
    pv, px, pt, pxt = _sum2(tab.p0, ix, wx, dwx, it, wt, dwt)
    bv, bx, bt, bxt = _sum2(tab.b0, ix, wx, dwx, it, wt, dwt)
    px /= tab.hx
    bx /= tab.hx
    pt *= ph_t / tab.ht
    bt *= ph_t / tab.ht
    if x >= tab.x0:
        return pv, bv, px, bx, pt, bt
    pxt *= ph_t / (tab.hx * tab.ht)
    bxt *= ph_t / (tab.hx * tab.ht)
    # y = y_inf + c1 e + c2 e^2 with e = (V/V_min)^(1/4): value and slope matched at V_min.
    e = math.exp(0.25 * (x - tab.x0))
    c = math.cos(theta)
    sn = math.sin(theta)
    p_inf = -c * _P_INF
    p_inf_t = sn * _P_INF
    dp = pv - p_inf
    c2p = 4.0 * px - dp
    c1p = 2.0 * dp - 4.0 * px
    dp_t = pt - p_inf_t
    c2p_t = 4.0 * pxt - dp_t
    c1p_t = 2.0 * dp_t - 4.0 * pxt
    e2 = e * e
    # beta = beta_ref (1 + V^(1/4) c_hat): the same two-term series means c_hat linear in e
    return (p_inf + c1p * e + c2p * e2, bv + 4.0 * bx * (e - 1.0),
            0.25 * c1p * e + 0.5 * c2p * e2, bx * e,
            p_inf_t + c1p_t * e + c2p_t * e2, bt + 4.0 * bxt * (e - 1.0))


@jit
def _sstar_eval(tab, x, theta):
    """(s_hat, ds_hat/dx, ds_hat/dtheta) with s_hat = S*/V^(1/3); x inside the table."""
    nx = tab.s.shape[0]
    nt = tab.s.shape[1]
    ix, ux = stencil(x, tab.x0, tab.hxs, nx)
    ph, ph_t = _tmap(tab, theta)
    it, ut = stencil(ph, tab.t0, tab.hts, nt)
    wsx, dwsx = _swx(tab.hxs, ux)
    v, vx, vt, _ = _sum2(tab.s, ix, wsx, dwsx, it, weights(ut), dweights(ut))
    return v, vx / tab.hxs, vt * ph_t / tab.hts


@jit
def _sstar_value(tab, x, ph):
    """s_hat = S*/V^(1/3) only, at x inside the table and mapped theta coordinate ph (its own
    stencils: S* lives on a finer grid than p, b)."""
    swc = _swx_consts(tab.hxs)
    ix, ux = stencil(x, tab.x0, tab.hxs, tab.s.shape[0])
    it, ut = stencil(ph, tab.t0, tab.hts, tab.s.shape[1])
    return _sum2v(tab.s, ix, _swx_w(swc, math.exp(swc[0] * ux)), it, weights(ut))


@jit
def _eval(tab, x, S, theta):
    """General point: (status, p_hat, c_hat, dp/dx, dc/dx, dp/dtheta, dc/dtheta), derivatives at fixed S."""
    if S == 0.0:
        pv, bv, px, bx, pt, bt = _s0_eval(tab, x, theta)
        return STATUS_OK, pv, bv, px, bx, pt, bt
    sh, sh_x, sh_t = _sstar_eval(tab, x, theta)
    # q(S; x, theta) and its derivatives, module docstring for the mapping.
    ex = math.exp(-0.5 * x)
    sig = S * ex
    T = math.log1p(sig)
    T_x = -0.5 * sig / (1.0 + sig)
    sig_s = sh * math.exp(x / 3.0) * ex
    T_s = math.log1p(sig_s)
    T_s_x = sig_s * (sh_x / sh - 1.0 / 6.0) / (1.0 + sig_s)
    T_s_t = sig_s * (sh_t / sh) / (1.0 + sig_s)
    r = T / T_s
    if r > 1.0:
        # S == S* evaluates to r = 1 + O(eps) from round-off: accept that much
        if r > 1.0 + _R_TOL:
            return STATUS_RUPTURED, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        r = 1.0
    w = math.sqrt(1.0 - r)
    q = 1.0 - w
    wd = w if w > 1e-12 else 1e-12  # dq/dS is infinite at the fold itself; keep it finite
    q_x = (T_x - r * T_s_x) / T_s / (2.0 * wd)
    q_t = -r * T_s_t / T_s / (2.0 * wd)
    nx = tab.p.shape[0]
    nq = tab.p.shape[1]
    nt = tab.p.shape[2]
    ix, ux = stencil(x, tab.x0, tab.hx, nx)
    iq, uq = stencil(q, 0.0, tab.hq, nq)
    ph, ph_t = _tmap(tab, theta)
    it, ut = stencil(ph, tab.t0, tab.ht, nt)
    wx = weights(ux)
    dwx = dweights(ux)
    wq = weights(uq)
    dwq = dweights(uq)
    wt = weights(ut)
    dwt = dweights(ut)
    pv, px, pq, pt = _sum3(tab.p, ix, wx, dwx, iq, wq, dwq, it, wt, dwt)
    bv, bx, bq, bt = _sum3(tab.b, ix, wx, dwx, iq, wq, dwq, it, wt, dwt)
    px /= tab.hx
    bx /= tab.hx
    pq /= tab.hq
    bq /= tab.hq
    pt *= ph_t / tab.ht
    bt *= ph_t / tab.ht
    return STATUS_OK, pv, bv, px + pq * q_x, bx + bq * q_x, pt + pq * q_t, bt + bq * q_t


@jit
def _eval_values(tab, x, S, theta):
    """(status, p_hat, c_hat) only; the S = 0 inside-table case is the 16-point fast path."""
    if S == 0.0 and x >= tab.x0:
        nx = tab.p0.shape[0]
        nt = tab.p0.shape[1]
        ix, ux = stencil(x, tab.x0, tab.hx, nx)
        ph, _ = _tmap(tab, theta)
        it, ut = stencil(ph, tab.t0, tab.ht, nt)
        wx = weights(ux)
        wt = weights(ut)
        return STATUS_OK, _sum2v(tab.p0, ix, wx, it, wt), _sum2v(tab.b0, ix, wx, it, wt)
    if S == 0.0:
        st, pv, bv, _, _, _, _ = _eval(tab, x, S, theta)  # small-volume continuation
        return st, pv, bv
    # general S without derivatives (the same interpolant as _eval, a third of the work)
    nx = tab.p.shape[0]
    nq = tab.p.shape[1]
    nt = tab.p.shape[2]
    ix, ux = stencil(x, tab.x0, tab.hx, nx)
    ph, _ = _tmap(tab, theta)
    it, ut = stencil(ph, tab.t0, tab.ht, nt)
    wx = weights(ux)
    wt = weights(ut)
    sh = _sstar_value(tab, x, ph)
    ex = math.exp(-0.5 * x)
    r = math.log1p(S * ex) / math.log1p(sh * math.exp(x / 3.0) * ex)
    if r > 1.0:
        if r > 1.0 + _R_TOL:
            return STATUS_RUPTURED, 0.0, 0.0
        r = 1.0
    q = 1.0 - math.sqrt(1.0 - r)
    iq, uq = stencil(q, 0.0, tab.hq, nq)
    wq = weights(uq)
    return STATUS_OK, _sum3v(tab.p, ix, wx, iq, wq, it, wt), _sum3v(tab.b, ix, wx, iq, wq, it, wt)


@jit
def _beta_ref(V, S):
    """theta-free small-bridge filling angle [rad]: r^2 = sqrt(S^2 + 2V/pi) - S (cancellation-free form)."""
    a = _TWO_PI_INV * V
    return math.sqrt(a / (math.sqrt(S * S + a) + S))


@jit
def _pscale(V, S):
    """D = sqrt(S^2 + 2V/pi) [R]: -2 cos(theta)/D is the thin-gap small-bridge pressure."""
    return math.sqrt(S * S + _TWO_PI_INV * V)


@jit
def _dln_beta_ref_dx(V, S):
    """d ln(beta_ref)/d ln V at fixed S (1/4 at S = 0)."""
    a = _TWO_PI_INV * V
    d = math.sqrt(S * S + a)
    r2 = a / (d + S)
    return 0.5 * (1.0 - 0.5 * r2 / d)


@jit
def _in_band(tab, x, ph):
    """Whether (x = ln V, phi = mapped theta) lies in the exact band around the branch crossing.

    Along theta_c(V) the rupture gap S*(V, theta) jumps (the stable branch switches
    between two branches that cross there, see ``profile._fold``), so P at fixed q
    is discontinuous in theta and no smooth interpolant reaches the table's
    accuracy within a few cells of it. The band is where any interpolation stencil
    touches the crossing, widened by ``TableSpec.band_margin_deg`` (``_crossing_band``).
    """
    n = tab.band_lo.shape[0]
    if n == 0:
        return False
    c = int((x - tab.x0) / tab.hx)
    if c < 0:
        c = 0
    if c > n - 1:
        c = n - 1
    return tab.band_lo[c] <= ph <= tab.band_hi[c]


@jit
def _needs_exact(tab, x, S, theta):
    """Whether a lookup at S > 0 goes to the exact solver: inside the band around the branch
    crossing, or (tables with ``q_exact`` < 1) within the fold layer q > q_exact, or beyond
    the tabulated S* (so that the exact solver decides rupture there as well)."""
    if not (S > 0.0):
        return False
    ph = _tmap(tab, theta)[0]
    if _in_band(tab, x, ph):
        return True
    if tab.r_exact > 1.0:
        return False
    xe = x if x > tab.x0 else tab.x0
    ex = math.exp(-0.5 * xe)
    r = math.log1p(S * ex) / math.log1p(_sstar_value(tab, xe, ph) * math.exp(xe / 3.0) * ex)
    return r > tab.r_exact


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


# --------------------------------------------------------------------------- NumPy twins

def tmap_np(tab, theta):
    """NumPy twin of the mapped theta coordinate phi(theta) [rad] (see ``_tmap``)."""
    theta = np.asarray(theta, dtype=np.float64)
    w = tab.t_max - tab.t0
    t = (theta - tab.t0) / w
    r = 1.0 - tab.tm
    v = 2.0 * t / (r + np.sqrt(r * r + 4.0 * tab.tm * t))
    y = 2.0 * v - 1.0
    return tab.t0 + 0.5 * w * (1.0 + (y + tab.tk * y ** 3) / (1.0 + tab.tk))


def theta_of_phi(phi, theta_min, theta_max, a, m=0.0):
    """Inverse of the theta map: theta [rad] at mapped coordinate(s) ``phi`` (a = m = 0: identity).

    Solves the monotone cubic y + a y^3 = (1 + a) z by Newton from y = z (build time
    only), then t = (1 - m) v + m v^2 with v = (1 + y)/2.
    """
    phi = np.asarray(phi, dtype=np.float64)
    w = theta_max - theta_min
    z = 2.0 * (phi - theta_min) / w - 1.0
    y = z.copy()
    for _ in range(60):
        dy = (y + a * y ** 3 - (1.0 + a) * z) / (1.0 + 3.0 * a * y * y)
        y = y - dy
        if np.all(np.abs(dy) < 1e-16):
            break
    v = 0.5 * (1.0 + y)
    return theta_min + w * ((1.0 - m) * v + m * v * v)


def _swx_np(tab, ix, x):
    """NumPy twin of :func:`_swx` (weights only) on the S* grid, plain Lagrange on the nodes' V^(1/3)."""
    xn = tab.x0 + tab.hxs * (ix[..., None] + np.arange(4.0))
    zn = np.exp(xn / 3.0)
    z = np.exp(np.asarray(x, dtype=np.float64) / 3.0)[..., None]
    w = np.ones(zn.shape)
    for j in range(4):
        for k in range(4):
            if k != j:
                w[..., j] *= (z[..., 0] - zn[..., k]) / (zn[..., j] - zn[..., k])
    return w


def _gather2(a, ix, wx, it, wt):
    """sum_ik wx[..., i] wt[..., k] a[ix + i, it + k] for arrays of points."""
    out = np.zeros(ix.shape)
    for i in range(4):
        for k in range(4):
            out += wx[..., i] * wt[..., k] * a[ix + i, it + k]
    return out


def _status_np(tab, V, S, theta):
    V, S, theta = (np.asarray(a, dtype=np.float64) for a in (V, S, theta))
    st = np.zeros(V.shape, dtype=np.int64)
    with np.errstate(invalid="ignore", divide="ignore"):
        x = np.log(np.where(V > 0, V, 1.0))
    slack = _X_TOL * (1.0 + abs(tab.x_max))
    bad_v = ~(V > 0) | ~np.isfinite(V) | (x > tab.x_max + slack) | ((x < tab.x0 - slack) & (S != 0))
    st[~((theta >= tab.t0) & (theta <= tab.t_max))] = STATUS_THETA_RANGE
    st[~((S >= 0) & np.isfinite(S))] = STATUS_S_RANGE
    st[bad_v] = STATUS_V_RANGE
    return st, x


def _values_np(tab, x, S, theta):
    """NumPy twin of the table evaluation: (status, p_hat, c_hat) for valid-input arrays."""
    st = np.zeros(x.shape, dtype=np.int64)
    p = np.zeros(x.shape)
    b = np.zeros(x.shape)
    nx, nq, nt = tab.p.shape
    zero = S == 0
    # S = 0 plane, with the small-volume continuation below x0
    if zero.any():
        xz, tz = x[zero], theta[zero]
        xe = np.maximum(xz, tab.x0)
        ix, ux = stencil_np(xe, tab.x0, tab.hx, nx)
        it, ut = stencil_np(tmap_np(tab, tz), tab.t0, tab.ht, nt)
        wx, dwx = weights_np(ux), dweights_np(ux) / tab.hx
        wt = weights_np(ut)
        pz = _gather2(tab.p0, ix, wx, it, wt)
        bz = _gather2(tab.b0, ix, wx, it, wt)
        pzx = _gather2(tab.p0, ix, dwx, it, wt)
        bzx = _gather2(tab.b0, ix, dwx, it, wt)
        below = xz < tab.x0
        e = np.exp(0.25 * (xz - tab.x0))
        p_inf = -np.cos(tz) * _P_INF
        d = pz - p_inf
        cont = p_inf + (2 * d - 4 * pzx) * e + (4 * pzx - d) * e * e
        pz[below] = cont[below]
        cont = bz + 4 * bzx * (e - 1)
        bz[below] = cont[below]
        p[zero], b[zero] = pz, bz
    nz = ~zero
    if nz.any():
        xs, ss, ts = x[nz], S[nz], theta[nz]
        ix, ux = stencil_np(xs, tab.x0, tab.hx, nx)
        it, ut = stencil_np(tmap_np(tab, ts), tab.t0, tab.ht, nt)
        wx, wt = weights_np(ux), weights_np(ut)
        sstar = _sstar_np(tab, xs, ts)
        rv = np.sqrt(np.exp(xs))
        r = np.log1p(ss / rv) / np.log1p(sstar / rv)
        ok = r <= 1.0 + _R_TOL
        r = np.minimum(r, 1.0)
        q = 1.0 - np.sqrt(np.where(ok, 1.0 - r, 0.0))
        iq, uq = stencil_np(q, 0.0, tab.hq, nq)
        wq = weights_np(uq)
        pn = tensor_sum3_np(tab.p, ix, wx, iq, wq, it, wt)
        bn = tensor_sum3_np(tab.b, ix, wx, iq, wq, it, wt)
        stn = np.where(ok, STATUS_OK, STATUS_RUPTURED)
        p[nz], b[nz], st[nz] = np.where(ok, pn, 0.0), np.where(ok, bn, 0.0), stn
    return st, p, b


def pscale(V, S):
    """NumPy twin of the pressure scale D = sqrt(S^2 + 2V/pi) [R]."""
    V, S = np.asarray(V, dtype=np.float64), np.asarray(S, dtype=np.float64)
    return np.sqrt(S * S + 2 * V / np.pi)


def beta_ref(V, S):
    """theta-free leading-order filling angle [rad] of a small bridge (arrays); see module docstring."""
    V, S = np.asarray(V, dtype=np.float64), np.asarray(S, dtype=np.float64)
    a = 2 * V / np.pi
    return np.sqrt(a / (np.sqrt(S * S + a) + S))


def _in_band_np(tab, x, theta):
    """NumPy twin of :func:`_in_band` (theta in rad, not mapped)."""
    n = tab.band_lo.shape[0]
    if n == 0:
        return np.zeros(np.shape(x), dtype=bool)
    c = np.clip(((np.asarray(x) - tab.x0) / tab.hx).astype(np.int64), 0, n - 1)
    ph = tmap_np(tab, theta)
    return (tab.band_lo[c] <= ph) & (ph <= tab.band_hi[c])


def _needs_exact_np(tab, x, S, theta):
    """NumPy twin of :func:`_needs_exact` (arrays; x inside the table's range where S > 0)."""
    x, S, theta = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (x, S, theta)))
    out = (S > 0) & _in_band_np(tab, x, theta)
    if tab.r_exact <= 1.0:
        rest = (S > 0) & ~out
        xe = np.maximum(x[rest], tab.x0)
        rv = np.exp(0.5 * xe)
        r = np.log1p(S[rest] / rv) / np.log1p(_sstar_np(tab, xe, theta[rest]) / rv)
        out[rest] = r > tab.r_exact
    return out


def _exact_status_np(code):
    return {_exact.OK: STATUS_OK, _exact.BEYOND_RUPTURE: STATUS_RUPTURED}.get(int(code), STATUS_NO_CONVERGENCE)


def sliding_lookup_np(tab, V, S, theta):
    """NumPy twin of :func:`sliding_lookup` over broadcast arrays: (P, beta, status)."""
    V, S, theta = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (V, S, theta)))
    st, x = _status_np(tab, V, S, theta)
    good = st == STATUS_OK
    band = np.zeros(V.shape, dtype=bool)
    band[good] = _needs_exact_np(tab, x[good], S[good], theta[good])
    good &= ~band
    P = np.zeros(V.shape)
    beta = np.zeros(V.shape)
    s2, p, b = _values_np(tab, x[good], S[good], theta[good])
    st[good] = s2
    okk = s2 == STATUS_OK
    Vg = V[good]
    P[good] = np.where(okk, p / pscale(Vg, S[good]), 0.0)
    beta[good] = np.where(okk, beta_ref(Vg, S[good]) * (1 + Vg ** 0.25 * b), 0.0)
    for i in zip(*np.nonzero(band)):  # the exact solver, point by point
        o = _exact.sliding_nb(V[i], S[i], theta[i])
        st[i] = _exact_status_np(o[0])
        if st[i] == STATUS_OK:
            P[i], beta[i] = o[1], o[2]
    return P, beta, st


def rupture_lookup_np(tab, V, theta):
    """NumPy twin of :func:`rupture_lookup`: (S_star, status)."""
    V, theta = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (V, theta)))
    st, x = _status_np(tab, V, np.zeros(V.shape), theta)
    st[(st == STATUS_OK) & (x < tab.x0 - _X_TOL * (1.0 + abs(tab.x0)))] = STATUS_V_RANGE
    good = st == STATUS_OK
    xg = np.clip(x[good], tab.x0, tab.x_max)
    out = np.zeros(V.shape)
    out[good] = _sstar_np(tab, xg, theta[good])
    band = np.zeros(V.shape, dtype=bool)
    band[good] = _in_band_np(tab, xg, theta[good])
    for i in zip(*np.nonzero(band)):
        o = _exact.rupture_nb(V[i], theta[i])
        st[i] = _exact_status_np(o[0])
        out[i] = o[7] if st[i] == STATUS_OK else 0.0
    return out, st


def _sstar_np(tab, x, theta):
    """NumPy twin of the S* field: S* [R] at x = ln V (inside the table) and theta [rad]."""
    nx, nt = tab.s.shape
    ix, _ = stencil_np(x, tab.x0, tab.hxs, nx)
    it, ut = stencil_np(tmap_np(tab, theta), tab.t0, tab.hts, nt)
    return _gather2(tab.s, ix, _swx_np(tab, ix, x), it, weights_np(ut)) * np.exp(x / 3.0)


def pinned_lookup_np(tab, V, S, beta, nbisect=64):
    """NumPy twin of :func:`pinned_lookup` by plain bisection in theta (an independent method).

    Returns (theta, P, status) with the same status convention as the kernel.
    """
    V, S, beta = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (V, S, beta)))
    st, x = _status_np(tab, V, S, np.full(V.shape, tab.t0))
    st[(st == STATUS_OK) & ~((beta > 0) & np.isfinite(beta))] = STATUS_BETA_RANGE
    good = st == STATUS_OK
    xg, Sg = x[good], S[good]
    mg = pscale(V[good], Sg)
    target = (beta[good] / beta_ref(V[good], Sg) - 1) / V[good] ** 0.25

    def g(th):
        s, _, b = _values_np(tab, xg, Sg, th)
        # a ruptured point counts as "root above" where S* grows with theta, "root below"
        # where it falls (above the branch crossing); the slope by a central difference
        h = 1e-7
        up = _sstar_np(tab, xg, np.minimum(th + h, tab.t_max)) >= _sstar_np(tab, xg, np.maximum(th - h, tab.t0))
        return s, np.where(s == STATUS_OK, b - target, np.where(up, np.inf, -np.inf))

    lo = np.full(xg.shape, tab.t0)
    hi = np.full(xg.shape, tab.t_max)
    _, g_lo = g(lo)
    _, g_hi = g(hi)
    for _ in range(nbisect):
        mid = 0.5 * (lo + hi)
        _, gm = g(mid)
        up = gm > 0
        lo = np.where(up, mid, lo)
        hi = np.where(up, hi, mid)
    th = 0.5 * (lo + hi)
    sg = np.full(xg.shape, STATUS_OK)
    sg[g_lo < 0] = STATUS_THETA_BELOW
    th[g_lo < 0] = tab.t0
    sg[g_hi > 0] = STATUS_THETA_ABOVE
    th[g_hi > 0] = tab.t_max
    s_lo, _ = g(lo)
    s_hi, _ = g(hi)
    # bracket closed on a rupture edge: no root where a bridge exists
    sg[((s_lo == STATUS_RUPTURED) | (s_hi == STATUS_RUPTURED)) & (sg == STATUS_OK)] = STATUS_RUPTURED
    _, p, _ = _values_np(tab, xg, Sg, th)
    theta = np.zeros(V.shape)
    P = np.zeros(V.shape)
    keep = sg != STATUS_RUPTURED
    theta[good] = np.where(keep, th, 0.0)
    P[good] = np.where(keep, p / mg, 0.0)
    st[good] = sg
    band = np.zeros(V.shape, dtype=bool)
    band[good] = (sg == STATUS_OK) & _needs_exact_np(tab, xg, Sg, th)
    for i in zip(*np.nonzero(band)):
        o = _exact.pinned_nb(V[i], S[i], beta[i])
        st[i] = _exact_status_np(o[0])
        if st[i] == STATUS_OK and not (tab.t0 <= o[3] <= tab.t_max):
            st[i] = STATUS_NO_CONVERGENCE
        theta[i], P[i] = (o[3], o[1]) if st[i] == STATUS_OK else (0.0, 0.0)
    return theta, P, st


# --------------------------------------------------------------------------- Python wrappers

def _raise_for(status, names_values, tab):
    """Raise the error for the first non-zero status of an array lookup."""
    bad = np.flatnonzero(np.asarray(status).ravel())
    if bad.size == 0:
        return
    i = bad[0]
    s = int(np.asarray(status).ravel()[i])
    vals = ", ".join(f"{n} = {np.asarray(v).ravel()[i]!r}" for n, v in names_values)
    ranges = (f"table range V in [{math.exp(tab.x0):.3g}, {math.exp(tab.x_max):.3g}] "
              f"(below V_min only at S = 0), theta in [{tab.t0:.6g}, {tab.t_max:.6g}] rad, S in [0, S*(V, theta)]")
    msg = f"{STATUS_TEXT.get(s, 'status ' + str(s))} at {vals} ({bad.size} bad of {np.size(status)}); {ranges}"
    if s in (STATUS_RUPTURED, STATUS_NO_CONVERGENCE):
        raise NoSolutionError(msg)
    raise DomainError(msg)


def _flat(*arrays):
    b = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in arrays))
    return b[0].shape, [np.ascontiguousarray(a).ravel() for a in b]


def sliding(tab: BridgeTable, V, S, theta):
    """P [gamma/R] and beta [rad] of sliding bridges (broadcast arrays); raises on bad input."""
    shape, (v, s, t) = _flat(V, S, theta)
    P, beta, st = sliding_lookup_many(tab, v, s, t)
    _raise_for(st, (("V", v), ("S", s), ("theta", t)), tab)
    return P.reshape(shape), beta.reshape(shape)


def sliding_dPdV_array(tab: BridgeTable, V, S, theta):
    """P [gamma/R] and dP/dV at fixed S, theta [gamma/R^4] of sliding bridges; raises on bad input."""
    shape, (v, s, t) = _flat(V, S, theta)
    P, d, st = sliding_dPdV_many(tab, v, s, t)
    _raise_for(st, (("V", v), ("S", s), ("theta", t)), tab)
    return P.reshape(shape), d.reshape(shape)


def pinned(tab: BridgeTable, V, S, beta, theta_guess=None, *, allow_outside=False):
    """theta [rad] and P~ [gamma/R] of pinned bridges (broadcast arrays).

    Raises when the contact angle falls outside the table's theta range unless
    ``allow_outside`` (then theta is clamped to the edge; use the kernels' status
    to tell). Other bad input always raises.
    """
    if theta_guess is None:
        theta_guess = 0.5 * (tab.t0 + tab.t_max)
    shape, (v, s, b, g) = _flat(V, S, beta, theta_guess)
    th, P, st = pinned_lookup_many(tab, v, s, b, g)
    if allow_outside:
        st = np.where((st == STATUS_THETA_BELOW) | (st == STATUS_THETA_ABOVE), 0, st)
    _raise_for(st, (("V", v), ("S", s), ("beta", b)), tab)
    return th.reshape(shape), P.reshape(shape)


def rupture_gap(tab: BridgeTable, V, theta):
    """Exact rupture gap S*(V, theta) [R] from the table (broadcast arrays); raises on bad input."""
    shape, (v, t) = _flat(V, theta)
    s, st = rupture_lookup_many(tab, v, t)
    _raise_for(st, (("V", v), ("theta", t)), tab)
    return s.reshape(shape)


# --------------------------------------------------------------------------- build

def _axes(spec: TableSpec):
    x = np.linspace(math.log(spec.V_min), math.log(spec.V_max), spec.nx)
    q = np.linspace(0.0, 1.0, spec.nq)
    t = theta_of_phi(np.linspace(spec.theta_min, spec.theta_max, spec.ntheta), spec.theta_min, spec.theta_max,
                     spec.theta_stretch, spec.theta_quad)
    t[0], t[-1] = spec.theta_min, spec.theta_max  # exact edges (no round-off of the inversion)
    return x, q, t


def _sstar_axes(spec: TableSpec):
    """x and theta nodes of the S* grid: ``s_refine`` times finer, through every node of ``_axes``."""
    x, _, t = _axes(spec)
    k = spec.s_refine
    xs = np.linspace(x[0], x[-1], (spec.nx - 1) * k + 1)
    ts = theta_of_phi(np.linspace(spec.theta_min, spec.theta_max, (spec.ntheta - 1) * k + 1), spec.theta_min,
                      spec.theta_max, spec.theta_stretch, spec.theta_quad)
    xs[::k], ts[::k] = x, t  # the coarse nodes exactly (their folds end the q lines)
    return xs, ts


def gap_from_q(q, V, sstar):
    """Gap S [R] at table coordinate q for volume V and rupture gap S* (inverse of the q mapping)."""
    rv = np.sqrt(V)
    T = np.log1p(sstar / rv) * (1.0 - (1.0 - q) ** 2)
    return rv * np.expm1(T)


# Build kernels. Their bodies call the solver through the module globals _b_sliding,
# _b_rupture and _b_fold_from. For the default solver they are compiled once and cached on
# disk like every other kernel (a rebuild does not recompile them); for another solver
# (tests, experiments) the same bodies are rebound to its functions and compiled uncached.
_b_sliding = _exact.sliding_nb
_b_rupture = _exact.rupture_nb
_b_fold_from = _exact.fold_from_nb


def _rupture_grid_body(V, theta):
    n = V.shape[0]
    res = np.empty((n, 8))
    for i in numba.prange(n):
        o = _b_rupture(V[i], theta[i])
        for k in range(8):
            res[i, k] = o[k]
    return res


def _sliding_lines_body(V, theta, S):
    # one line in q per row, warm-started from its previous node
    nl, nq = S.shape
    res = np.empty((nl, nq, 7))
    for l in numba.prange(nl):
        r0 = -1.0
        pg = 0.0
        for j in range(nq):
            out = _b_sliding(V[l], S[l, j], theta[l], r0, pg)
            if out[0] != 0.0 and j > 0:
                out = _b_sliding(V[l], S[l, j], theta[l], -1.0, 0.0)
            for k in range(7):
                res[l, j, k] = out[k]
            if out[0] == 0.0:
                r0 = out[4]
                pg = out[1]
    return res


def _fold_rows_body(V, theta):
    # S* along each row (fixed V) by continuation in theta: Newton on the fold system
    # from the linear extrapolation of the two previous nodes, accepted only where S*
    # stays close to that extrapolation; else a full solve (flagged in `full`).
    nr = V.shape[0]
    nt = theta.shape[0]
    res = np.empty((nr, nt, 8))
    full = np.zeros((nr, nt), dtype=np.int8)
    for i in numba.prange(nr):
        for j in range(nt):
            ok = False
            if j >= 1:
                w = 0.0
                if j >= 2:
                    w = (theta[j] - theta[j - 1]) / (theta[j - 1] - theta[j - 2])
                r0 = res[i, j - 1, 4]
                pg = res[i, j - 1, 1]
                sg = res[i, j - 1, 7]
                if j >= 2:
                    r0 += w * (r0 - res[i, j - 2, 4])
                    pg += w * (pg - res[i, j - 2, 1])
                    sg += w * (sg - res[i, j - 2, 7])
                if r0 > 0.0 and sg > 0.0:
                    o = _b_fold_from(V[i], theta[j], r0, pg, sg)
                    ok = o[0] == 0.0 and o[7] > 0.0
                    for k in range(8):
                        ok = ok and math.isfinite(o[k])
                    if ok and j >= 2:
                        step = abs(res[i, j - 1, 7] - res[i, j - 2, 7]) * w
                        ok = abs(o[7] - sg) <= _FOLD_DEVIATION * step + 1e-12 * sg
            if not ok:
                o = _b_rupture(V[i], theta[j])
                full[i, j] = 1
            for k in range(8):
                res[i, j, k] = o[k]
    return res, full


_BUILD_BODIES = (_rupture_grid_body, _sliding_lines_body, _fold_rows_body)
_default_build_kernels = None  # compiled (from the disk cache) on the first build


def _make_build_kernels(solver: SolverFns):
    """(rupture_grid, sliding_lines, fold_rows) around ``solver``; fold_rows is None without
    ``solver.fold_from``. Cached on disk for the default solver, compiled afresh for others."""
    global _default_build_kernels
    if (solver.sliding, solver.rupture, solver.fold_from) == (_b_sliding, _b_rupture, _b_fold_from):
        if _default_build_kernels is None:
            _default_build_kernels = tuple(numba.njit(parallel=True, nogil=True, cache=True)(f) for f in _BUILD_BODIES)
        return _default_build_kernels
    env = dict(_rupture_grid_body.__globals__, _b_sliding=solver.sliding, _b_rupture=solver.rupture,
               _b_fold_from=solver.fold_from)
    kernels = [numba.njit(parallel=True, nogil=True)(types.FunctionType(f.__code__, env, f.__name__))
               for f in _BUILD_BODIES]
    if solver.fold_from is None:
        kernels[2] = None
    return tuple(kernels)


_FOLD_DEVIATION = 0.25  # largest change of S* from its linear extrapolation, in units of the last step
_FOLD_WINDOW = 6        # S* nodes on each side of a row's interior peak recomputed by full solves
_FOLD_AGREE = 1e-9      # relative S* agreement of continuation and full solve that ends the window


def _fold_grid(V, theta, kernels, on_rows=None):
    """Rupture folds on the grid V x theta: float64 (nV, ntheta, 8), rows of :func:`rupture_nb`.

    With a continuation kernel, every row is filled in theta from the previous
    nodes, and then checked. The continuation follows the fold that it starts
    on, and near the branch crossing theta_c(V) it can step onto the fold of the
    other branch (the two lie within ~1e-3 of each other). So on every row
    whose S* peaks inside the theta range (the crossing), the ``_FOLD_WINDOW``
    nodes on each side of the peak are recomputed by full solves, and the window
    is widened while a full solve at its edge disagrees with the continuation
    there (by more than ``_FOLD_AGREE``). The last node of every row is always
    recomputed and compared, and a row that fails that check is recomputed
    whole. Result: the same S* as full solves everywhere (to ~1e-12, tested).
    """
    rupture_grid, _, fold_rows = kernels
    nv, nt = V.size, theta.size
    if fold_rows is None:
        out = np.empty((nv, nt, 8))
        for i in range(nv):
            out[i] = rupture_grid(np.full(nt, V[i]), theta)
            if on_rows is not None:
                on_rows(1)
        return out
    chunk = max(1, min(16, nv))
    parts = []
    for i0 in range(0, nv, chunk):
        parts.append(fold_rows(V[i0:i0 + chunk], theta))
        if on_rows is not None:
            on_rows(min(chunk, nv - i0))
    out = np.concatenate([p[0] for p in parts])
    full = np.concatenate([p[1] for p in parts]).astype(bool)

    def solve(nodes):
        # full solves at (row, column) pairs, in one parallel call; returns them
        nodes = [(i, j) for i, j in nodes if not full[i, j]]
        if not nodes:
            return {}
        ii, jj = np.array(nodes).T
        res = rupture_grid(V[ii], theta[jj])
        return {(i, j): res[n] for n, (i, j) in enumerate(nodes)}

    def agrees(cont, exact):
        return exact[0] == 0 and abs(cont[7] - exact[7]) <= _FOLD_AGREE * exact[7]

    def replace(found):
        for (i, j), r in found.items():
            out[i, j] = r
            full[i, j] = True

    # last node of every row
    found = solve([(i, nt - 1) for i in range(nv)])
    bad_rows = [i for (i, j), r in found.items() if not agrees(out[i, j], r)]
    replace(found)
    if bad_rows:
        replace(solve([(i, j) for i in bad_rows for j in range(nt)]))
    # windows around interior peaks, widened until the continuation agrees at both edges
    peak = np.argmax(out[:, :, 7], axis=1)
    lo = {i: max(int(peak[i]) - _FOLD_WINDOW, 0) for i in range(nv) if 0 < peak[i] < nt - 1}
    hi = {i: min(int(peak[i]) + _FOLD_WINDOW, nt - 1) for i in lo}
    todo = [(i, j) for i in lo for j in range(lo[i], hi[i] + 1)]
    while todo:
        cont = {node: out[node].copy() for node in todo}
        found = solve(todo)
        replace(found)
        todo = []
        for i in list(lo):
            for edge, step, bound in ((lo, -1, 0), (hi, 1, nt - 1)):
                j = edge[i]
                if (i, j) in found and not agrees(cont[(i, j)], found[(i, j)]) and j != bound:
                    # the continuation was on another fold at this edge: widen the window
                    new = [min(max(j + step * m, 0), nt - 1) for m in range(1, _FOLD_WINDOW + 1)]
                    edge[i] = new[-1]
                    todo.extend((i, jn) for jn in new)
        todo = sorted(set(todo))
    return out


def _default_solver() -> SolverFns:
    from pendular.bridge import profile  # imported lazily: the solver is only needed to build
    import pendular

    version = getattr(profile, "SOLVER_VERSION", pendular.__version__)
    return SolverFns(profile.sliding_nb, profile.rupture_nb, str(version), profile.fold_from_nb)


def _fail(what, V, S, theta, status):
    raise NoSolutionError(f"exact solver failed while building the table ({what}) at V = {V!r}, "
                          f"S = {S!r}, theta = {theta!r} rad (status {status})")


def build_table(spec: TableSpec | str = "default", progress: bool = True, *,
                solver: SolverFns | None = None) -> BridgeTable:
    """Fill a table from the exact solver on the grid of ``spec`` and measure its error.

    Wall time on 2 cores: see ``table_info(tab)["build_time_s"]``. ``solver``
    defaults to :mod:`pendular.bridge.profile`. Raises NoSolutionError if the
    solver fails at any node (no NaN is ever stored).
    """
    spec = PRESETS[spec] if isinstance(spec, str) else spec
    solver = solver or _default_solver()
    t_start = time.perf_counter()
    kernels = _make_build_kernels(solver)
    rupture_grid, sliding_lines, _ = kernels
    x, q, t = _axes(spec)
    xs, ts = _sstar_axes(spec)
    k = spec.s_refine
    V = np.exp(x)
    Vs = np.exp(xs)
    sstar = np.empty((xs.size, ts.size))
    p = np.empty((spec.nx, spec.nq, spec.ntheta))
    b = np.empty_like(p)
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=xs.size + spec.nx, desc="bridge table", unit="V")
    try:
        # the rupture folds on the fine S* grid
        folds = _fold_grid(Vs, ts, kernels, on_rows=bar.update if bar is not None else None)
        bad = (folds[:, :, 0] != 0) | ~np.all(np.isfinite(folds), axis=2) | ~(folds[:, :, 7] > 0)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            _fail("rupture gap", Vs[i], np.nan, ts[j], folds[i, j, 0])
        sstar[:] = folds[:, :, 7]
        for i in range(spec.nx):
            # then the q lines of each volume, ending at the fold bridges of the coarse nodes
            fold = folds[i * k, ::k]
            S = gap_from_q(q[None, :], V[i], fold[:, 7][:, None])
            S[:, 0] = 0.0
            S[:, -1] = fold[:, 7]
            # q = 1 is the fold itself (singular Jacobian there): take the fold bridge
            res = np.empty((spec.ntheta, spec.nq, 7))
            res[:, :-1] = sliding_lines(np.full(spec.ntheta, V[i]), t, np.ascontiguousarray(S[:, :-1]))
            res[:, -1] = fold[:, :7]
            bad = (res[:, :, 0] != 0) | ~np.all(np.isfinite(res[:, :, 1:3]), axis=2)
            if bad.any():
                m, j = np.argwhere(bad)[0]
                _fail("sliding bridge", V[i], S[m, j], t[m], res[m, j, 0])
            p[i] = (res[:, :, 1] * pscale(V[i], S)).T
            b[i] = ((res[:, :, 2] / beta_ref(V[i], S) - 1.0) / V[i] ** 0.25).T
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    tab = _assemble(spec, p, b, sstar / np.cbrt(Vs)[:, None], build_time_s=0.0)
    errors = measure_errors(tab, spec, solver, kernels=kernels)
    build_time = time.perf_counter() - t_start
    return tab._replace(build_time_s=build_time, **errors)


def _interleave(p, b) -> np.ndarray:
    """``BridgeTable.pb``: p and b of shape (nx, nq, ntheta) as one C array (nx, nq, ntheta, 2)."""
    return np.ascontiguousarray(np.stack([np.asarray(p, dtype=np.float64), np.asarray(b, dtype=np.float64)], axis=-1))


def _assemble(spec: TableSpec, p, b, s, build_time_s, **meta) -> BridgeTable:
    x, q, t = _axes(spec)
    shapes = {"p": ((spec.nx, spec.nq, spec.ntheta), np.shape(p)), "b": ((spec.nx, spec.nq, spec.ntheta), np.shape(b)),
              "s": (tuple(a.size for a in _sstar_axes(spec)), np.shape(s))}
    for name, (want, got) in shapes.items():
        if tuple(got) != want:
            raise DomainError(f"table array {name} has shape {tuple(got)}, the spec needs {want}")
    fields = dict(
        x0=float(x[0]), hx=float(x[1] - x[0]), hq=float(q[1] - q[0]), t0=float(t[0]),
        ht=float((spec.theta_max - spec.theta_min) / (spec.ntheta - 1)),
        hxs=float(x[1] - x[0]) / spec.s_refine,
        hts=float((spec.theta_max - spec.theta_min) / (spec.ntheta - 1)) / spec.s_refine,
        tk=float(spec.theta_stretch), tm=float(spec.theta_quad),
        x_max=float(x[-1]), t_max=float(t[-1]),
        p=np.ascontiguousarray(p, dtype=np.float64), b=np.ascontiguousarray(b, dtype=np.float64),
        s=np.ascontiguousarray(s, dtype=np.float64),
        p0=np.ascontiguousarray(p[:, 0, :], dtype=np.float64), b0=np.ascontiguousarray(b[:, 0, :], dtype=np.float64),
        pb=_interleave(p, b), build_time_s=float(build_time_s), check_theta_max=float(spec.check_theta_max), n_check=0.0,
        err_P_max=np.nan, err_P_rms=np.nan, err_P0_max=np.nan, err_beta_max=np.nan, err_beta_rms=np.nan,
        err_theta_max=np.nan, err_theta_rms=np.nan, err_Sstar_max=np.nan, err_Sstar_rms=np.nan,
    )
    fields["band_lo"], fields["band_hi"] = _crossing_band(fields["s"], spec)
    fields["r_exact"] = 1.0 - (1.0 - spec.q_exact) ** 2 if spec.q_exact < 1.0 else 2.0
    fields.update(meta)
    return BridgeTable(**fields)


def _crossing_band(s, spec: TableSpec):
    """Per x cell of ``p``, the phi interval [lo, hi] of lookups that use the exact solver.

    s: S*/V^(1/3) on the S* grid. Where S*(theta) at a node volume peaks inside the
    theta range, the peak is the branch crossing theta_c(V) (S* jumps there; below
    it rises like -sqrt(theta_c - theta)): measured 84.4 deg at V = 0.019, 80.2 deg
    at 0.1, 73.1 deg at 0.52, 68.9 deg at 1. Node volumes without an interior
    peak count as theta_c = theta_max if a neighbour has one (the curve leaves
    the table there). A cell's interval spans theta_c of the four nodes of its x
    stencil, widened by ``spec.band_margin_deg`` (in phi) on both sides: the theta
    stencil reaches two cells, and S* falls like a square root towards theta_c,
    which spoils its interpolation several degrees below (the margin is checked in
    the tests).
    """
    k = spec.s_refine
    nts = s.shape[1]
    ht = (spec.theta_max - spec.theta_min) / (spec.ntheta - 1)
    rows = s[::k]
    j = np.argmax(rows, axis=1)
    has = j < nts - 1
    phic = spec.theta_min + j * (ht / k)
    lo = np.full(spec.nx - 1, 10.0)  # empty: lo > hi (phi lies in [0, pi/2])
    hi = np.full(spec.nx - 1, -10.0)
    for c in range(spec.nx - 1):
        nodes = np.arange(max(c - 1, 0), min(c + 3, spec.nx))
        if not has[nodes].any():
            continue
        pc = np.where(has[nodes], phic[nodes], spec.theta_max)
        lo[c] = pc.min() - math.radians(spec.band_margin_deg)
        hi[c] = pc.max() + math.radians(spec.band_margin_deg)
    return lo, hi


def sample_points(tab: BridgeTable, n: int, seed: int, theta_max: float, solver: SolverFns, *, kernels=None):
    """Seeded random off-grid points over the table domain with exact solver values.

    A quarter of the points have S = 0 (the plane the lattice runs use); the rest
    have S uniform in q in [0, 1). Returns dict of arrays V, S, theta, P, beta, Sstar.
    """
    rng = np.random.default_rng(seed)
    x = rng.uniform(tab.x0, tab.x_max, n)
    th = rng.uniform(tab.t0, min(theta_max, tab.t_max), n)
    q = rng.uniform(0.0, 1.0, n)
    q[: n // 4] = 0.0
    V = np.exp(x)
    # compiling the parallel build kernels costs seconds: reuse the build's own
    rupture_grid, sliding_lines, _ = kernels or _make_build_kernels(solver)
    fold = rupture_grid(V, th)
    if np.any(fold[:, 0] != 0):
        i = int(np.flatnonzero(fold[:, 0])[0])
        _fail("rupture gap at a check point", V[i], np.nan, th[i], fold[i, 0])
    sstar = fold[:, 7]
    # q up to 1 under the smaller of the exact and the tabulated S*, so a point is
    # never beyond the table's (slightly different) rupture gap
    s_tab, _ = rupture_lookup_many(tab, V, th)
    S = gap_from_q(q, V, np.minimum(sstar, s_tab))
    S[q == 0] = 0.0
    res = sliding_lines(V, th, S[:, None].copy())[:, 0, :]
    ok = res[:, 0] == 0
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        _fail("sliding bridge at a check point", V[i], S[i], th[i], res[i, 0])
    return dict(V=V, S=S, theta=th, P=res[:, 1], beta=res[:, 2], Sstar=sstar)


def measure_errors(tab: BridgeTable, spec: TableSpec, solver: SolverFns, *, kernels=None) -> dict:
    """Interpolation errors vs the exact solver at ``spec.n_check`` random off-grid points.

    Relative errors in P (to max(|P|, 1/D), D = sqrt(S^2 + 2V/pi), as P crosses zero), beta, S*;
    absolute error [rad] in theta recovered from
    the exact beta by the pinned inversion. Returns the err_* fields of BridgeTable.
    """
    pts = sample_points(tab, spec.n_check, spec.seed, spec.check_theta_max, solver, kernels=kernels)
    V, S, th = pts["V"], pts["S"], pts["theta"]
    P, beta, st = sliding_lookup_many(tab, V, S, th)
    sl, _ = rupture_lookup_many(tab, V, th)
    thp, _, stp = pinned_lookup_many(tab, V, S, pts["beta"], th)
    if np.any(st != 0):
        raise NoSolutionError(f"table lookup failed at {np.count_nonzero(st)} check points (status {np.unique(st)})")
    # P crosses zero (bulging bridges at large V, theta): relative to |P| or, where
    # that is smaller, to the bridge's pressure scale 1/D, D = sqrt(S^2 + 2V/pi)
    eP = np.abs(P - pts["P"]) / np.maximum(np.abs(pts["P"]), 1.0 / pscale(V, S))
    eb = np.abs(beta / pts["beta"] - 1.0)
    es = np.abs(sl / pts["Sstar"] - 1.0)
    okp = stp == 0  # exact beta may invert to just outside the range at the theta edges
    et = np.abs(thp - th)[okp]
    zero = S == 0

    def rms(a):
        return float(np.sqrt(np.mean(a * a))) if a.size else float("nan")

    band = _needs_exact_np(tab, np.log(V), S, th)
    return dict(n_check=float(V.size), band_frac=float(band.mean()), err_P_max=float(eP.max()), err_P_rms=rms(eP),
                err_P0_max=float(eP[zero].max()) if zero.any() else float("nan"),
                err_beta_max=float(eb.max()), err_beta_rms=rms(eb),
                err_theta_max=float(et.max()) if et.size else float("nan"), err_theta_rms=rms(et),
                err_Sstar_max=float(es.max()), err_Sstar_rms=rms(es))


# --------------------------------------------------------------------------- cache

def cache_dir() -> Path:
    """Folder of cached tables: $PENDULAR_CACHE_DIR/tables, else platformdirs' user cache."""
    root = os.environ.get("PENDULAR_CACHE_DIR")
    if not root:
        import platformdirs
        root = platformdirs.user_cache_dir("pendular")
    return Path(root) / "tables"


def cache_path(spec: TableSpec, solver_version: str) -> Path:
    """File of the table for ``spec`` built by solver ``solver_version``."""
    key = json.dumps({"spec": dataclasses.asdict(spec), "format": TABLE_FORMAT, "solver": solver_version},
                     sort_keys=True)
    h = hashlib.sha256(key.encode()).hexdigest()[:16]
    return cache_dir() / f"bridge_table_{h}.npz"


_FLOAT_FIELDS = [f for f in BridgeTable._fields if f not in ("p", "b", "s", "p0", "b0", "band_lo", "band_hi", "pb")]

_STALE_TMP_S = 3600.0
"""Temporary files of a cache write older than this [s] are left over from a killed process."""


class TableCacheWarning(UserWarning):
    """A cached table was unusable (and is rebuilt) or could not be written (the table is used uncached)."""


class TableCacheError(DomainError):
    """A table file is not a usable table (damaged, truncated, empty, foreign); one line naming it."""


def _checksum(p, b, s, floats) -> str:
    """sha256 over the shapes and float64 bytes of the stored arrays (the integrity check of a cache file)."""
    h = hashlib.sha256()
    for a in (p, b, s, floats):
        a = np.ascontiguousarray(a, dtype=np.float64)
        h.update(repr(a.shape).encode())
        h.update(memoryview(a).cast("B"))
    return h.hexdigest()


def save_table(tab: BridgeTable, path: Path, spec: TableSpec, solver_version: str) -> None:
    """Write ``tab`` to ``path`` atomically (:func:`pendular.io.atomic.atomic_write`) with a sha256 checksum.

    Raises :class:`~pendular.errors.OutputError` (one line naming the path) when
    the folder cannot be made or the file cannot be written; an older file is then kept.
    """
    from pendular.io.atomic import atomic_write, describe_os_error
    from pendular.errors import OutputError

    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(describe_os_error(exc, path.parent, "creating")) from None
    floats = np.array([getattr(tab, k) for k in _FLOAT_FIELDS], dtype=np.float64)
    digest = _checksum(tab.p, tab.b, tab.s, floats)

    def _write(f) -> None:
        np.savez(f, p=tab.p, b=tab.b, s=tab.s, floats=floats,
                 float_names=np.array(_FLOAT_FIELDS), format=np.array(TABLE_FORMAT),
                 spec=np.array(json.dumps(dataclasses.asdict(spec))), solver=np.array(solver_version),
                 sha256=np.array(digest))

    atomic_write(path, _write)


def load_table(path: Path, spec: TableSpec | None = None) -> BridgeTable:
    """Read a table written by :func:`save_table` and verify it.

    Raises :class:`TableCacheError` (a DomainError, one line naming the file) on a
    foreign format, an empty, truncated or damaged file, a checksum mismatch,
    non-finite values, or arrays whose shapes do not fit the stored spec (or
    ``spec``, where given). Files of this format written before checksums were
    stored are verified by finiteness and shape only.
    """
    path = Path(path)
    try:
        if path.stat().st_size == 0:
            raise TableCacheError(f"table file {str(path)!r} is empty")
        with np.load(path, allow_pickle=False) as z:
            if not hasattr(z, "files"):
                raise TableCacheError(f"table file {str(path)!r} is not an .npz archive")
            fmt = str(z["format"])
            if fmt != TABLE_FORMAT:
                raise TableCacheError(f"table file {str(path)!r} has format {fmt[:60]!r}, expected {TABLE_FORMAT!r}")
            names = [str(n) for n in z["float_names"]]
            if names != _FLOAT_FIELDS:
                raise TableCacheError(f"table file {str(path)!r} has fields {names}, expected {_FLOAT_FIELDS}")
            raw_floats = z["floats"]
            p, b, s = (z[k] for k in ("p", "b", "s"))
            stored_spec = TableSpec(**json.loads(str(z["spec"])))
            digest = str(z["sha256"]) if "sha256" in z.files else None
    except TableCacheError:
        raise
    except Exception as exc:  # BadZipFile, CRC and zlib errors, EOF, a missing member, a bad spec
        text = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise TableCacheError(f"table file {str(path)!r} cannot be read ({type(exc).__name__}: {text})") from None
    for name, a in (("p", p), ("b", b), ("s", s), ("floats", raw_floats)):
        if a.dtype != np.float64:
            raise TableCacheError(f"table file {str(path)!r}: array {name} has dtype {a.dtype}, expected float64")
    if digest is not None and _checksum(p, b, s, raw_floats) != digest:
        raise TableCacheError(f"table file {str(path)!r} is corrupt (sha256 checksum mismatch)")
    for name, a in (("p", p), ("b", b), ("s", s)):
        if not np.all(np.isfinite(a)):
            raise TableCacheError(f"table file {str(path)!r} is corrupt (array {name} is not finite)")
    for want in (stored_spec,) if spec is None else (stored_spec, spec):
        shapes = {"p": (want.nx, want.nq, want.ntheta), "b": (want.nx, want.nq, want.ntheta),
                  "s": tuple(a.size for a in _sstar_axes(want))}
        for name, a in (("p", p), ("b", b), ("s", s)):
            if a.shape != shapes[name]:
                raise TableCacheError(f"table file {str(path)!r}: array {name} has shape {a.shape}, "
                                      f"its spec needs {shapes[name]}")
    if spec is not None and stored_spec != spec:
        raise TableCacheError(f"table file {str(path)!r} holds a table of another spec")
    p, b, s = (np.ascontiguousarray(a, dtype=np.float64) for a in (p, b, s))
    floats = dict(zip(names, (float(v) for v in raw_floats)))
    lo, hi = _crossing_band(s, stored_spec)
    return BridgeTable(p=p, b=b, s=s, p0=np.ascontiguousarray(p[:, 0, :]), b0=np.ascontiguousarray(b[:, 0, :]),
                       band_lo=lo, band_hi=hi, pb=_interleave(p, b), **floats)


@contextlib.contextmanager
def _cache_lock(path: Path):
    """Hold an exclusive flock on ``PATH.lock`` (next to the cache file) while a table is built.

    A second process building the same table waits here and then loads the
    first one's file. The lock file is removed on release; a waiter that then
    holds the lock of a removed file retries on the new one (same inode
    check), so removal never lets two builders in. Where no lock can be taken
    (no fcntl, read-only folder) the build goes on unlocked.
    """
    try:
        import fcntl
    except ImportError:  # not POSIX
        yield
        return
    lock = path.with_name(path.name + ".lock")
    fd = None
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
            fcntl.flock(fd, fcntl.LOCK_EX)
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(lock))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
            fd = None
    except OSError:
        if fd is not None:
            os.close(fd)
        fd = None
    except BaseException:
        if fd is not None:
            os.close(fd)
        raise
    try:
        yield
    finally:
        if fd is not None:
            try:
                os.unlink(lock)
            except OSError:
                pass
            os.close(fd)


def _remove_stale_tmp(folder: Path, max_age_s: float = _STALE_TMP_S) -> None:
    """Delete temporary files of table writes that a killed process left behind (older than ``max_age_s``)."""
    now = time.time()
    try:
        # .NAME.XXXXXX.tmp from atomic_write; NAMEXXXXXX.tmp.npz from the writer before it
        candidates = [*folder.glob(".bridge_table_*.tmp"), *folder.glob("bridge_table_*.tmp.npz")]
    except OSError:
        return
    for f in candidates:
        try:
            if now - f.stat().st_mtime > max_age_s:
                f.unlink()
        except OSError:
            pass


def _try_load(path: Path, spec: TableSpec) -> tuple[BridgeTable | None, str | None]:
    """(table, None) from a good cache file; (None, None) if there is none; (None, why) if it is unusable."""
    if not path.exists():
        return None, None
    try:
        return load_table(path, spec), None
    except TableCacheError as exc:
        return None, str(exc)


def _warn(msg: str) -> None:
    warnings.warn(msg, TableCacheWarning, stacklevel=3)


def get_table(spec: TableSpec | str | None = None, *, progress: bool = True,
              solver: SolverFns | None = None, rebuild: bool = False, log=None) -> BridgeTable:
    """Load the cached table for ``spec`` (a TableSpec or preset name; default "default") or build and cache it.

    The cache file is verified on load (checksum, finiteness, shapes): a damaged,
    truncated or empty one is reported in one line and rebuilt. Builds of the
    same table by several processes are serialised by a lock file next to the
    cache file, so the work is done once and the others load its result. A cache
    that cannot be written (full disk, read-only folder) is reported and the
    built table is returned uncached. Reports go to ``log(msg)`` if given, else
    they are :class:`TableCacheWarning` warnings.
    """
    from pendular.errors import OutputError

    spec = PRESETS["default"] if spec is None else spec
    if isinstance(spec, str):
        if spec not in PRESETS:
            raise DomainError(f"table preset {spec!r} is not one of {sorted(PRESETS)}")
        spec = PRESETS[spec]
    say = log or _warn
    solver = solver or _default_solver()
    path = cache_path(spec, solver.version)
    if not rebuild:
        tab, _ = _try_load(path, spec)
        if tab is not None:
            return tab
    with _cache_lock(path):
        if not rebuild:
            tab, problem = _try_load(path, spec)  # again: another process may have built it meanwhile
            if tab is not None:
                return tab
            if problem:
                say(f"{problem}; rebuilding it")
        _remove_stale_tmp(path.parent)
        tab = build_table(spec, progress=progress, solver=solver)
        try:
            save_table(tab, path, spec, solver.version)
        except OutputError as exc:
            say(f"table not cached: {exc}")
    return tab


def table_info(tab: BridgeTable) -> dict:
    """Grid, domain, build time and measured interpolation errors of a table (plain dict)."""
    nx, nq, nt = tab.p.shape
    return {
        "grid": {"nx": nx, "nq": nq, "ntheta": nt, "hx": tab.hx, "htheta_deg": math.degrees(tab.ht),
                 "theta_stretch": tab.tk, "theta_quad": tab.tm,
                 "Sstar_grid": list(tab.s.shape)},
        "domain": {"V_min": math.exp(tab.x0), "V_max": math.exp(tab.x_max),
                   "theta_min_deg": math.degrees(tab.t0), "theta_max_deg": math.degrees(tab.t_max),
                   "S": "0 .. S*(V, theta) (exact rupture gap)",
                   "small_volume": "V < V_min at S = 0 via matched asymptotics",
                   "exact_band": "S > 0 within a few cells of the branch crossing theta_c(V): exact solver"},
        "memory_MB": (tab.p.nbytes + tab.b.nbytes + tab.s.nbytes + tab.p0.nbytes + tab.b0.nbytes
                      + (tab.pb.nbytes if isinstance(tab.pb, np.ndarray) else 0)) / 1e6,
        "build_time_s": tab.build_time_s,
        "errors": {
            "n_points": int(tab.n_check), "theta_max_deg": math.degrees(tab.check_theta_max),
            "fraction_by_exact_solver": tab.band_frac,
            "P_rel_max": tab.err_P_max, "P_rel_rms": tab.err_P_rms, "P_rel_max_S0": tab.err_P0_max,
            "beta_rel_max": tab.err_beta_max, "beta_rel_rms": tab.err_beta_rms,
            "theta_abs_max_rad": tab.err_theta_max, "theta_abs_rms_rad": tab.err_theta_rms,
            "Sstar_rel_max": tab.err_Sstar_max, "Sstar_rel_rms": tab.err_Sstar_rms,
        },
    }
