"""Memory-roof probe of one set-up B stage (``pendular bench``: roof_bridge_steps_per_s, ratio_to_roof).

The cheapest stage that any pressure law could have on the periodic L^3 lattice: P =
-sqrt(2 pi / V) (no table, no hysteresis), the bead sums and a forward-Euler update, with
float64 arrays as a real run has. These are the kernels of the project's
``roofline_lattice.py`` (with its ``fastmath``: a measuring stick for the stage, never used
for physics), so that the bench can time the real stage and the probe in the same rounds of
one process. A separate module so that the transport kernels' numba cache does not depend
on it.
"""

import numba
import numpy as np
from numba import prange

_roof_jit = numba.njit(cache=True, nogil=True, parallel=True, fastmath=True)


@_roof_jit
def roof_pressure(V, P):
    """P = -sqrt(2 pi / V), flat (n,)."""
    for i in prange(V.size):
        P[i] = -np.sqrt(2 * np.pi / V[i])


@_roof_jit
def roof_bead_sums(P, B, L):
    """B[x, y, z] = sum of P over the 6 bridges of bead (x, y, z); P (L, L, L, 3), B (L, L, L)."""
    for x in prange(L):
        xm = (x - 1) % L
        for y in range(L):
            ym = (y - 1) % L
            for z in range(L):
                zm = (z - 1) % L
                B[x, y, z] = (P[x, y, z, 0] + P[x, y, z, 1] + P[x, y, z, 2] + P[xm, y, z, 0]
                              + P[x, ym, z, 1] + P[x, y, zm, 2])


@_roof_jit
def roof_update(V, P, B, L, dt):
    """V += dt (B_a + B_b - 12 P) on every bridge; V, P (L, L, L, 3), B (L, L, L)."""
    for x in prange(L):
        xp = (x + 1) % L
        for y in range(L):
            yp = (y + 1) % L
            for z in range(L):
                zp = (z + 1) % L
                b = B[x, y, z]
                V[x, y, z, 0] += dt * (b + B[xp, y, z] - 12 * P[x, y, z, 0])
                V[x, y, z, 1] += dt * (b + B[x, yp, z] - 12 * P[x, y, z, 1])
                V[x, y, z, 2] += dt * (b + B[x, y, zp] - 12 * P[x, y, z, 2])


def roof_step(V, P, B, L, dt):
    """One probe stage on (L, L, L, 3) arrays V, P and the (L, L, L) bead sums B."""
    roof_pressure(V.reshape(-1), P.reshape(-1))
    roof_bead_sums(P, B, L)
    roof_update(V, P, B, L, dt)


def roof_step_np(V, P, B, L, dt):
    """NumPy twin of :func:`roof_step` (the same sums; equal up to fastmath's reassociation)."""
    P[...] = -np.sqrt(2 * np.pi / V)
    B[...] = (P[..., 0] + P[..., 1] + P[..., 2] + np.roll(P[..., 0], 1, axis=0)
              + np.roll(P[..., 1], 1, axis=1) + np.roll(P[..., 2], 1, axis=2))
    V[..., 0] += dt * (B + np.roll(B, -1, axis=0) - 12 * P[..., 0])
    V[..., 1] += dt * (B + np.roll(B, -1, axis=1) - 12 * P[..., 1])
    V[..., 2] += dt * (B + np.roll(B, -1, axis=2) - 12 * P[..., 2])
