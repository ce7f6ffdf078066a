"""Grid geometry of a table: the axes, the theta map's inverse, the q <-> S map, the exact band, assembly.

Pure NumPy. :func:`_assemble` turns node values into a :class:`BridgeTable`
(derived fields ``pb``, ``band_lo``, ``band_hi``, ``r_exact`` included); the
build and the cache loader both go through it or its parts, so a loaded table
equals the built one.
"""

from __future__ import annotations

import math

import numpy as np

from pendular.bridge.tables.spec import BridgeTable, TableSpec
from pendular.errors import DomainError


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
