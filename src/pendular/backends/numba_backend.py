"""Numba (CPU, multithreaded) backend: thin typed wrappers around :mod:`numba_kernels`."""

from __future__ import annotations

from pendular.backends import numba_kernels as k


class NumbaBackend:
    """Transport kernels compiled with numba (``prange`` over bridges/beads).

    Same method names and semantics as :class:`~pendular.backends.numpy_backend.NumpyBackend`.
    Shapes: n bridges, m beads; all arrays float64 unless stated.
    """

    name = "numba"

    def __init__(self, fast_path: bool = True):
        self.use_fast_path = bool(fast_path)

    def fast_path(self, tab, net, params):
        """Per-run fast trial tables (:mod:`pendular.bridge.fastpath`) or None where not eligible.

        Eligible: every bridge at S = 0, xi = 1 and theta_r, theta_a inside the table
        (set-up B); built in ~0.05 s (plus compilation once). ``fast_path=False`` at
        construction always gives None (the general path, e.g. as a reference).
        """
        from pendular.bridge import fastpath

        if not self.use_fast_path or not fastpath.eligible(net, params.theta_r, params.theta_a, tab):
            return None
        return fastpath.build_fast_path(tab, float(params.theta_r), float(params.theta_a))

    def trial_pressures(self, tab, net, V0, D, cD, beta, theta, theta_r, theta_a, P, fast=None):
        """P (n,) = trial pressure at V0 + cD D from committed (beta, theta); returns (bad, code).

        ``fast``: a :class:`~pendular.bridge.fastpath.FastPath` for these angles (or None).
        """
        if fast is not None:
            return k.trial_pressures_fast(fast, tab, V0, D, float(cD), net.S, net.xi, beta, theta,
                                          float(theta_r), float(theta_a), P)
        return k.trial_pressures(tab, V0, D, float(cD), net.S, net.xi, beta, theta,
                                 float(theta_r), float(theta_a), P)

    def commit(self, tab, net, V0, D, cD, beta, theta, mode, theta_r, theta_a, P, fast=None):
        """V0 += cD D and return-mapped (beta, theta, mode, P) in place; returns failure count."""
        if fast is not None:
            return int(k.commit_fast(fast, tab, V0, D, float(cD), net.S, net.xi, beta, theta, mode,
                                     float(theta_r), float(theta_a), P))
        return int(k.commit(tab, V0, D, float(cD), net.S, net.xi, beta, theta, mode,
                            float(theta_r), float(theta_a), P))

    def bead_sums(self, net, P, Sigma):
        """Sigma (m,) = sum of P over each bead's bridges."""
        k.bead_sums(net.a_ptr, net.b_ptr, net.b_perm, P, Sigma)

    def total(self, x):
        """Deterministic sum of a (n,) array."""
        return float(k.chunked_sum(x))

    def rhs(self, model, net, P, Sigma, Pbar, CNc, F):
        """F (n,) = dV/dt; model 0 network (needs Sigma), 1 mean field (needs Pbar, CNc)."""
        return k.rhs(model, net.bead_a, net.bead_b, net.bridges_per_bead, net.conductance, P, Sigma,
                     float(Pbar), float(CNc), F)

    def stage(self, model, net, P, Sigma, Pbar, CNc, Dprev, Dcur, F0, mu, nu, mut, gt, h):
        """Dcur <- mu Dprev + nu Dcur + h (mut F(P) + gt F0), in place; returns (bad, code)."""
        return k.stage(model, net.bead_a, net.bead_b, net.bridges_per_bead, net.conductance, P, Sigma,
                       float(Pbar), float(CNc), Dprev, Dcur, F0, float(mu), float(nu), float(mut),
                       float(gt), float(h))

    def stiffness(self, model, tab, net, V0, beta, theta, theta_r, theta_a, P0, rel, fast=None):
        """max_i w_i |dP/dV|_i (see numba_kernels.stiffness); returns (value, bad, code)."""
        if fast is not None:
            v, i, c = k.stiffness_fast(fast, model, tab, V0, net.S, net.xi, beta, theta,
                                       float(theta_r), float(theta_a), P0, net.bead_a, net.bead_b,
                                       net.bridges_per_bead, net.conductance, float(rel))
            return float(v), int(i), int(c)
        v, i, c = k.stiffness(model, tab, V0, net.S, net.xi, beta, theta, float(theta_r),
                              float(theta_a), P0, net.bead_a, net.bead_b, net.bridges_per_bead,
                              net.conductance, float(rel))
        return float(v), int(i), int(c)

    def rkc_error_sq(self, V0, D, F0, F1, h, atol, rtol):
        """Sum of squared weighted RKC2 error estimates (see numba_kernels.rkc_error_sq)."""
        return float(k.rkc_error_sq(V0, D, F0, F1, float(h), float(atol), float(rtol)))
