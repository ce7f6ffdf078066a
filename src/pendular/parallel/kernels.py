"""The fused RKC stage + fast trial on a rank's owned bridges (general incidence).

The serial lattice run fuses the stage and the next trial (``numba_kernels.lattice_stage_trial``);
a rank's owned bridges are not a full periodic lattice, so they would run the two general
kernels in turn (one more pass over the arrays: measured 1.19x slower on one rank at L = 60).
This is the same fusion over blocks of owned bridges with the general flux
(``numba_kernels._flux`` on local bead indices), so every value is the serial one: the flux
and the increment are the same expressions, the pressure the same ``fast_pressure``.
"""

import numpy as np
from numba import prange

from pendular._jit import pjit
from pendular.backends import numba_kernels as k
from pendular.backends.protocol import FAIL_NONE
from pendular.bridge.fastpath import fast_pressure, outside

__all__ = ["stage_trial_fast_own"]

_BLOCK = 1024


@pjit
def stage_trial_fast_own(G, Tp, inv_hu, inv_hs, V_max, tab, bead_a, bead_b, nb, C, V0, beta, theta,
                         theta_r, theta_a, P, Sigma, Dprev, Dcur, F0, mu, nu, mut, gt, h):
    """Dcur <- mu Dprev + nu Dcur + h (mut F(P) + gt F0), then P <- fast trial at V0 + Dcur.

    Per block: the stage (scalar) then the trial of the same bridges (vectorised); a block
    with a volume outside (0, V_max] (a non-finite increment included) is redone on the
    general path, which reports the failure. Returns (first failing bridge or -1, code).
    """
    n = V0.shape[0]
    sC = 1 if C.shape[0] > 1 else 0
    nblk = (n + _BLOCK - 1) // _BLOCK
    slow = np.zeros(max(nblk, 1), np.int64)
    for c in prange(nblk):
        lo = c * _BLOCK
        hi = min(n, lo + _BLOCK)
        out = 0
        for i in range(lo, hi):
            f = k._flux(0, i, bead_a, bead_b, nb, C, sC, P, Sigma, 0.0, 0.0)
            d = mu * Dprev[i] + nu * Dcur[i] + h * (mut * f + gt * F0[i])
            Dcur[i] = d
            out += outside(V0[i] + d, V_max)
        slow[c] = out
        for i in range(lo, hi):
            P[i] = fast_pressure(G, Tp, inv_hu, inv_hs, V_max, V0[i] + Dcur[i], beta[i])
    if not slow.any():
        return -1, FAIL_NONE
    return k._redo_chunks(slow, _BLOCK, tab, V0, Dcur, 1.0, np.zeros(1), np.ones(1), beta, theta,
                          theta_r, theta_a, P)
