"""A synthetic, analytic bridge table for fast engine tests (no solver build).

It has the exact layout of :class:`pendular.bridge.tables.BridgeTable` and goes
through the real lookup and hysteresis kernels, but its content is a closed
form instead of solver output: at S = 0

    P(V, theta)    = -cos(theta) sqrt(2 pi / V)                (the exact small-volume limit)
    beta(V, theta) = (2 V / pi)^(1/4) (1 + V^(1/4) (c0 - c1 theta))

(c_hat affine in theta, decreasing as real bridges do, so pinned inversion is
exact). beta is reproduced exactly by the cubic interpolation, P up to the
interpolation error of cos(theta) on 32 nodes (~1e-7 relative), so engine
tests can compare against these formulas. Not for physics results.
"""

from __future__ import annotations

import math

import numpy as np

C0 = 0.5
C1 = 0.8


def synthetic_table(V_min=1e-10, V_max=1.0, nx=24, nq=6, ntheta=32, theta_max=math.radians(85.0)):
    """BridgeTable with the closed-form content of the module docstring (valid at S = 0 only).

    The node values are stored through the table module's own scalings
    (``pscale``, ``beta_ref``), so the content follows the table format. All
    q-planes carry the S = 0 values: use only with touching beads.
    """
    from pendular.bridge import tables as T

    fields = {f: 0.0 for f in T.BridgeTable._fields}
    x = np.linspace(math.log(V_min), math.log(V_max), nx)
    th = np.linspace(0.0, theta_max, ntheta)
    V = np.exp(x)[:, None]
    p0 = synthetic_P(V, th[None, :]) * T.pscale(V, 0.0)
    b0 = (synthetic_beta(V, th[None, :]) / T.beta_ref(V, 0.0) - 1.0) / V ** 0.25
    fields.update(
        x0=x[0], hx=(x[-1] - x[0]) / (nx - 1), hq=1.0 / (nq - 1), t0=0.0,
        ht=theta_max / (ntheta - 1), x_max=x[-1], t_max=theta_max,
        hxs=(x[-1] - x[0]) / (nx - 1), hts=theta_max / (ntheta - 1),  # S* on the same grid
        band_lo=np.zeros(0), band_hi=np.zeros(0),  # no branch crossing in the closed form
        p=np.ascontiguousarray(np.repeat(p0[:, None, :], nq, axis=1)),
        b=np.ascontiguousarray(np.repeat(b0[:, None, :], nq, axis=1)),
        s=np.ascontiguousarray(np.tile(1.0 + 0.5 * th, (nx, 1))),  # Willett's S*/V^(1/3)
        p0=np.ascontiguousarray(p0), b0=np.ascontiguousarray(b0), check_theta_max=theta_max)
    return T.BridgeTable(**fields)


def synthetic_P(V, theta):
    """Closed-form sliding pressure of :func:`synthetic_table` at S = 0 [gamma/R0]."""
    return -np.cos(theta) * np.sqrt(2.0 * np.pi / np.asarray(V))


def synthetic_beta(V, theta):
    """Closed-form filling angle of :func:`synthetic_table` at S = 0 [rad]."""
    V = np.asarray(V)
    return (2.0 * V / np.pi) ** 0.25 * (1.0 + V ** 0.25 * (C0 - C1 * theta))
