"""NumPy reference backend: the transport operations in plain NumPy, an independent twin of the numba backend.

No numba kernel is called. The return mapping is :func:`pendular.hysteresis.trial_state_np`
over all bridges at once (the pinned inversion by bisection on the table's NumPy
twin, :func:`pendular.bridge.tables.numpy_twins.pinned_lookup_np`), where the numba
backend runs the bracketed Newton kernel bridge by bridge; the two agree to the
inversion's round-off (~1e-13 relative in P; the stiffness, a difference quotient
with step ``rel`` V, to ~1e-13/rel). The one exception: bridges at S > 0 inside the
table's exact band (near the branch crossing theta_c(V), theta above ~60 deg) are
handed to the exact solver by the twins, as the kernels hand them (see
:mod:`pendular.bridge.tables.numpy_twins`).

Importing this module imports no numba; the first trial imports
:mod:`pendular.hysteresis` (which defines numba kernels next to its NumPy twin,
compiling none of them).

No fast path: :meth:`NumpyBackend.fast_path` returns None, so every run takes the
general path (the fast path's resampled tables differ from the general table by
~1e-7, and a twin of them would be a second copy of that code). Bead sums use
``np.bincount`` (another summation order than the numba gather: agreement to
round-off, not bitwise). :meth:`NumpyBackend.rhs_bonds` is the O(bonds) definition
dV_i/dt = sum_j C_ij (P_j - P_i) on an explicit bond list. Slow; for tests on small
networks and as the reference.
"""

from __future__ import annotations

import numpy as np

from pendular.backends.protocol import FAIL_NONE, FAIL_NONFINITE, FAIL_TABLE, FAIL_VOLUME
from pendular.bridge.tables.spec import STATUS_RUPTURED
from pendular.errors import DomainError


def _per(x, n):
    return np.broadcast_to(np.asarray(x, dtype=np.float64), (n,))


def _first(mask, code):
    idx = np.flatnonzero(mask)
    return (int(idx[0]), code) if idx.size else (-1, FAIL_NONE)


def _general_only(fast):
    if fast is not None:
        raise DomainError(f"fast = {type(fast).__name__} object: the NumPy backend has only the general path "
                          "(allowed: None, what its fast_path returns)")


class NumpyBackend:
    """Reference implementation of the transport operations (:class:`pendular.backends.protocol.Backend`)."""

    name = "numpy"

    def fast_path(self, tab, net, params):
        """None: this backend runs every bridge on the general path."""
        return None

    def _trial_all(self, tab, net, V, beta, theta, theta_r, theta_a):
        """Return-mapped (mode, beta, theta, P, status) of all bridges at volumes V (NumPy twin)."""
        from pendular.hysteresis import trial_state_np

        n = V.shape[0]
        return trial_state_np(tab, V, _per(net.S, n), _per(net.xi, n), beta, float(theta_r), float(theta_a))

    def trial_pressures(self, tab, net, V0, D, cD, beta, theta, theta_r, theta_a, P, fast=None):
        """P = trial pressure at V0 + cD D from the committed (beta, theta); returns (bad, code)."""
        _general_only(fast)
        V = V0 + cD * D
        _, _, _, p, st = self._trial_all(tab, net, V, beta, theta, theta_r, theta_a)
        # per bridge, the numba kernels' order of checks; the first failing bridge is reported
        code = np.select([~np.isfinite(V), ~(V > 0), st != 0, ~np.isfinite(p)],
                         [FAIL_NONFINITE, FAIL_VOLUME, FAIL_TABLE, FAIL_NONFINITE], FAIL_NONE)
        i, _ = _first(code != FAIL_NONE, FAIL_NONE)
        if i >= 0:
            return i, int(code[i])
        P[:] = p
        return -1, FAIL_NONE

    def commit(self, tab, net, V0, D, cD, beta, theta, mode, theta_r, theta_a, P, fast=None):
        """V0 += cD D and the return-mapped (beta, theta, mode, P) in place; returns the number of failures."""
        _general_only(fast)
        V = V0 + cD * D
        md, b, th, p, st = self._trial_all(tab, net, V, beta, theta, theta_r, theta_a)
        V0[:] = V
        mode[:] = md
        beta[:] = b
        theta[:] = th
        P[:] = p
        return int(np.count_nonzero(st))

    def bead_sums(self, net, P, Sigma):
        """Sigma (m,) = sum of P over each bead's bridges (``np.bincount``)."""
        Sigma[:] = (np.bincount(net.bead_a, P, minlength=net.n_beads)
                    + np.bincount(net.bead_b, P, minlength=net.n_beads))

    def total(self, x):
        """Sum of a (n,) array (``np.sum``: pairwise, deterministic)."""
        return float(np.sum(x))

    def _flux(self, model, net, P, Sigma, Pbar, CNc):
        if model != 0:
            return CNc * (Pbar - P)
        C = _per(net.conductance, net.n_beads)
        a, b = net.bead_a, net.bead_b
        nb = net.bridges_per_bead
        return C[a] * (Sigma[a] - nb[a] * P) + C[b] * (Sigma[b] - nb[b] * P)

    def rhs(self, model, net, P, Sigma, Pbar, CNc, F):
        """F = dV/dt (model 0 network from Sigma, 1 mean field from Pbar and CNc); returns (bad, code)."""
        F[:] = self._flux(model, net, P, Sigma, Pbar, CNc)
        return _first(~np.isfinite(F), FAIL_NONFINITE)

    def stage(self, model, net, P, Sigma, Pbar, CNc, Dprev, Dcur, F0, mu, nu, mut, gt, h):
        """Dcur <- mu Dprev + nu Dcur + h (mut F(P) + gt F0), in place; returns (bad, code)."""
        f = self._flux(model, net, P, Sigma, Pbar, CNc)
        Dcur[:] = mu * Dprev + nu * Dcur + h * (mut * f + gt * F0)
        return _first(~np.isfinite(Dcur), FAIL_NONFINITE)

    def stage_trial(self, model, tab, net, V0, beta, theta, theta_r, theta_a, P, Sigma, Pbar, CNc,
                    Dprev, Dcur, F0, mu, nu, mut, gt, h, fast=None):
        """:meth:`stage`, then P = trial pressures at V0 + Dcur; returns (bad, code)."""
        _general_only(fast)
        bad, code = self.stage(model, net, P, Sigma, Pbar, CNc, Dprev, Dcur, F0, mu, nu, mut, gt, h)
        if bad >= 0:
            return bad, code
        return self.trial_pressures(tab, net, V0, Dcur, 1.0, beta, theta, theta_r, theta_a, P)

    def stiffness(self, model, tab, net, V0, beta, theta, theta_r, theta_a, P0, rel, fast=None):
        """(max_i w_i |dP/dV|_i, first failing bridge or -1, code): one-sided differences as the numba kernel.

        |dP/dV| is the larger of the two one-sided quotients with step rel V0 (one side
        only at the V_max edge); a neighbour volume beyond rupture reports the bridge.
        w_i = ``net.spectral_weight()`` (network) or 1 (mean field).
        """
        _general_only(fast)
        dv = rel * V0
        _, _, _, pu, su = self._trial_all(tab, net, V0 + dv, beta, theta, theta_r, theta_a)
        _, _, _, pd, sd = self._trial_all(tab, net, V0 - dv, beta, theta, theta_r, theta_a)
        bad = ((su != 0) & (sd != 0)) | (su == STATUS_RUPTURED) | (sd == STATUS_RUPTURED)
        ku = np.where(su == 0, np.abs(pu - P0), 0.0)
        kd = np.where(sd == 0, np.abs(P0 - pd), 0.0)
        kq = np.maximum(ku, kd) / dv
        if model == 0:
            kq = kq * net.spectral_weight()
        code = np.where(bad, FAIL_TABLE, np.where(np.isfinite(kq), FAIL_NONE, FAIL_NONFINITE))
        i, _ = _first(code != FAIL_NONE, FAIL_NONE)
        if i >= 0:
            return 0.0, i, int(code[i])
        return float(kq.max()) if kq.size else 0.0, -1, FAIL_NONE

    def rkc_error_sq(self, V0, D, F0, F1, h, atol, rtol):
        """Sum of squared weighted RKC2 error estimates."""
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
