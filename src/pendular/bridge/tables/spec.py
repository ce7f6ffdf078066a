"""The table's specification: grid (TableSpec, PRESETS), the table itself (BridgeTable), status codes.

Pure Python and NumPy (no numba): everything here can be imported by the NumPy
twins and the NumPy backend without compiling anything. ``TABLE_FORMAT`` is
part of the cache key (:func:`pendular.bridge.tables.cache.cache_path`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np

from pendular.errors import DomainError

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
