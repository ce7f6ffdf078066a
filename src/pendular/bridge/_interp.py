"""Local cubic Lagrange interpolation on uniform grids (numba kernels + NumPy twins).

On a uniform axis with nodes ``x0 + i h`` (i = 0..n-1, n >= 4) the value at ``x``
is the cubic through the four nodes ``s..s+3`` around the cell holding ``x``
(``s = i - 1`` inside, shifted inwards at the two edges). The interpolant is
continuous, reproduces cubics exactly and has an O(h^4) error; its derivative is
O(h^3) and jumps by O(h^3) at nodes. Node values are reproduced exactly.
"""

import numpy as np

from pendular._jit import jit


@jit
def stencil(x, x0, h, n):
    """Stencil start ``s`` (int) and local coordinate ``u = (x - x0)/h - s`` in [0, 3].

    Outside [x0, x0 + (n-1) h] the edge stencil is used (extrapolation); callers
    reject such points before they get here.
    """
    t = (x - x0) / h
    i = int(np.floor(t))
    s = i - 1
    if s < 0:
        s = 0
    if s > n - 4:
        s = n - 4
    return s, t - s


@jit
def weights(u):
    """Four Lagrange weights for nodes 0, 1, 2, 3 at local coordinate ``u``."""
    a = u
    b = u - 1.0
    c = u - 2.0
    d = u - 3.0
    return (-b * c * d / 6.0, a * c * d / 2.0, -a * b * d / 2.0, a * b * c / 6.0)


@jit
def dweights(u):
    """d/du of the four Lagrange weights of :func:`weights` at ``u``."""
    a = u
    b = u - 1.0
    c = u - 2.0
    d = u - 3.0
    return (-(c * d + b * d + b * c) / 6.0,
            (c * d + a * d + a * c) / 2.0,
            -(b * d + a * d + a * b) / 2.0,
            (b * c + a * c + a * b) / 6.0)


def stencil_np(x, x0, h, n):
    """NumPy twin of :func:`stencil` for arrays ``x`` (any shape)."""
    t = (np.asarray(x, dtype=np.float64) - x0) / h
    s = np.clip(np.floor(t).astype(np.int64) - 1, 0, n - 4)
    return s, t - s


def weights_np(u):
    """NumPy twin of :func:`weights`: array of shape ``u.shape + (4,)``."""
    u = np.asarray(u, dtype=np.float64)[..., None]
    nodes = np.arange(4.0)
    w = np.ones(u.shape[:-1] + (4,))
    for k in range(4):
        others = [m for m in range(4) if m != k]
        num = np.prod([u[..., 0] - nodes[m] for m in others], axis=0)
        den = np.prod([nodes[k] - nodes[m] for m in others])
        w[..., k] = num / den
    return w


def dweights_np(u):
    """NumPy twin of :func:`dweights`: array of shape ``u.shape + (4,)``."""
    u = np.asarray(u, dtype=np.float64)
    nodes = np.arange(4.0)
    w = np.zeros(u.shape + (4,))
    for k in range(4):
        others = [m for m in range(4) if m != k]
        den = np.prod([nodes[k] - nodes[m] for m in others])
        for j in others:  # product rule over the three factors
            rest = [m for m in others if m != j]
            w[..., k] += (u - nodes[rest[0]]) * (u - nodes[rest[1]]) / den
    return w
