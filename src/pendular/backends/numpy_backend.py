"""NumPy reference backend: plain, obviously correct twins of the numba kernels.

Slow (the per-bridge hysteresis trial is a Python loop over the scalar
reference kernel ``pendular.hysteresis.trial_state``, while the numba backend
uses its bracketed equivalent) and meant for tests on small networks. Bead sums use ``np.bincount``
(a different summation order from the numba gather, so results agree to
round-off, not bitwise). :meth:`NumpyBackend.rhs_bonds` is the O(bonds)
definition dV_i/dt = sum_j C_ij (P_j - P_i) on an explicit bond list.
"""

from __future__ import annotations

import numpy as np

from pendular.bridge import tables as _t
from pendular.hysteresis import trial_state as _reference_trial_state
from pendular.backends.protocol import FAIL_NONE, FAIL_NONFINITE, FAIL_TABLE, FAIL_VOLUME


def _per(x, n):
    return np.broadcast_to(x, (n,))


def _first(mask, code):
    idx = np.flatnonzero(mask)
    return (int(idx[0]), code) if idx.size else (-1, FAIL_NONE)


class NumpyBackend:
    """Reference implementation of the transport kernels (same method names as NumbaBackend)."""

    name = "numpy"

    def _trial_all(self, tab, net, V, beta, theta, theta_r, theta_a):
        n = V.shape[0]
        S = _per(net.S, n)
        xi = _per(net.xi, n)
        out = np.zeros((n, 5))
        for i in range(n):
            out[i] = _reference_trial_state(tab, float(V[i]), float(S[i]), float(xi[i]), float(beta[i]),
                                    float(theta[i]), float(theta_r), float(theta_a))
        return out

    def trial_pressures(self, tab, net, V0, D, cD, beta, theta, theta_r, theta_a, P):
        V = V0 + cD * D
        ok = V > 0
        if not ok.all():
            i = int(np.flatnonzero(~ok)[0])
            return i, (FAIL_VOLUME if V[i] == V[i] else FAIL_NONFINITE)
        out = self._trial_all(tab, net, V, beta, theta, theta_r, theta_a)
        st = out[:, 4] != 0
        fin = ~np.isfinite(out[:, 3])
        first = np.flatnonzero(st | fin)
        if first.size:
            i = int(first[0])
            return i, (FAIL_TABLE if st[i] else FAIL_NONFINITE)
        P[:] = out[:, 3]
        return -1, FAIL_NONE

    def commit(self, tab, net, V0, D, cD, beta, theta, mode, theta_r, theta_a, P):
        V = V0 + cD * D
        out = self._trial_all(tab, net, V, beta, theta, theta_r, theta_a)
        V0[:] = V
        mode[:] = out[:, 0].astype(np.int8)
        beta[:] = out[:, 1]
        theta[:] = out[:, 2]
        P[:] = out[:, 3]
        return int(np.count_nonzero(out[:, 4]))

    def bead_sums(self, net, P, Sigma):
        Sigma[:] = (np.bincount(net.bead_a, P, minlength=net.n_beads)
                    + np.bincount(net.bead_b, P, minlength=net.n_beads))

    def total(self, x):
        return float(np.sum(x))

    def _flux(self, model, net, P, Sigma, Pbar, CNc):
        if model == 1:
            return CNc * (Pbar - P)
        C = _per(net.conductance, net.n_beads)
        a, b = net.bead_a, net.bead_b
        nb = net.bridges_per_bead
        return C[a] * (Sigma[a] - nb[a] * P) + C[b] * (Sigma[b] - nb[b] * P)

    def rhs(self, model, net, P, Sigma, Pbar, CNc, F):
        F[:] = self._flux(model, net, P, Sigma, Pbar, CNc)
        return _first(~np.isfinite(F), FAIL_NONFINITE)

    def stage(self, model, net, P, Sigma, Pbar, CNc, Dprev, Dcur, F0, mu, nu, mut, gt, h):
        f = self._flux(model, net, P, Sigma, Pbar, CNc)
        Dcur[:] = mu * Dprev + nu * Dcur + h * (mut * f + gt * F0)
        return _first(~np.isfinite(Dcur), FAIL_NONFINITE)

    def stage_trial(self, model, tab, net, V0, beta, theta, theta_r, theta_a, P, Sigma, Pbar, CNc,
                    Dprev, Dcur, F0, mu, nu, mut, gt, h):
        """:meth:`stage`, then P = trial pressures at V0 + Dcur; returns (bad, code)."""
        bad, code = self.stage(model, net, P, Sigma, Pbar, CNc, Dprev, Dcur, F0, mu, nu, mut, gt, h)
        if bad >= 0:
            return bad, code
        return self.trial_pressures(tab, net, V0, Dcur, 1.0, beta, theta, theta_r, theta_a, P)

    def stiffness(self, model, tab, net, V0, beta, theta, theta_r, theta_a, P0, rel):
        dv = rel * V0
        up = self._trial_all(tab, net, V0 + dv, beta, theta, theta_r, theta_a)
        dn = self._trial_all(tab, net, V0 - dv, beta, theta, theta_r, theta_a)
        # one-sided only at the V_max edge; a neighbour beyond rupture is a bridge at its rupture point
        rupt = (up[:, 4] == _t.STATUS_RUPTURED) | (dn[:, 4] == _t.STATUS_RUPTURED)
        bad = ((up[:, 4] != 0) & (dn[:, 4] != 0)) | rupt
        if bad.any():
            return 0.0, int(np.flatnonzero(bad)[0]), FAIL_TABLE
        ku = np.where(up[:, 4] == 0, np.abs(up[:, 3] - P0), 0.0)
        kd = np.where(dn[:, 4] == 0, np.abs(P0 - dn[:, 3]), 0.0)
        kq = np.maximum(ku, kd) / dv
        if model == 0:
            kq = kq * net.spectral_weight()
        if not np.all(np.isfinite(kq)):
            return 0.0, int(np.flatnonzero(~np.isfinite(kq))[0]), FAIL_NONFINITE
        return float(kq.max()), -1, FAIL_NONE

    def rkc_error_sq(self, V0, D, F0, F1, h, atol, rtol):
        est = (-12.0 * D + 6.0 * h * (F0 + F1)) / 15.0
        w = atol + rtol * np.maximum(np.abs(V0), np.abs(V0 + D))
        return float(np.sum((est / w) ** 2))

    def rhs_bonds(self, net, P):
        """dV_i/dt = sum_j C_ij (P_j - P_i) over the explicit bond list (O(bonds), tests only)."""
        i, j, c = net.bond_list()
        F = np.zeros(net.n_bridges)
        np.add.at(F, i, c * (P[j] - P[i]))
        np.add.at(F, j, c * (P[i] - P[j]))
        return F
