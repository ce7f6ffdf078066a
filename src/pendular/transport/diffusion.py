"""Effective diffusion constant and cross-over time of the continuum picture (SPEC section 3)."""

from __future__ import annotations

import math
from typing import NamedTuple

from pendular.errors import DomainError, check_range

__all__ = ["EffectiveDiffusion", "effective_diffusion"]


class EffectiveDiffusion(NamedTuple):
    """D_e [R0^2/T0] and tau_e [T0]; the first two entries are the headline values.

    D_e is the pinned value when theta_a > theta_r (late-time bridges are pinned),
    the sliding one (theta_a) otherwise. The other fields give every branch.

    The paper's two definitions: ``D_sliding_r`` (= D_receding), the sliding bridge at
    theta_r, and ``D_pinned_beta_r``, the pinned bridge at the filling angle
    beta_inf = beta(V_inf, S, theta_r) of the receding bridge of volume V_inf (its
    contact line held where the receding bridge of the final volume has it), each
    with its tau = 1/(D q_max^2).
    """

    D_e: float
    tau_e: float
    D_advancing: float
    D_receding: float
    D_pinned: float
    dPdV_advancing: float
    dPdV_receding: float
    dPdV_pinned: float
    q_max: float
    D_sliding_r: float = math.nan
    tau_sliding_r: float = math.nan
    D_pinned_beta_r: float = math.nan
    tau_pinned_beta_r: float = math.nan
    beta_inf: float = math.nan


def effective_diffusion(tab, V_inf, theta_r, theta_a, N_c=10.0, d=3, *, C=1.0, S=0.0, xi=1.0,
                        theta_pinned=None) -> EffectiveDiffusion:
    """D_e = C (N_c / 2d) dP/dV at the final volume V_inf and tau_e = 1 / (D_e q_max^2).

    q_max = pi / (4 R0) (SPEC section 3). dP/dV [gamma/R0^4] comes from the
    table's analytic derivatives: sliding branches P(V, S, theta_a|theta_r), and
    the pinned branch P~(V, S, beta) at the filling angle beta = beta(V_inf, S,
    theta_pinned) (default theta_pinned = (theta_r + theta_a)/2). Derjaguin
    scaling for xi: dP/dV = xi^-4 dP0/dV0(V/xi^3, S/xi). V_inf [R0^3] (= the
    mean volume, which the dynamics conserves), angles [rad].
    """
    from pendular.bridge import tables as T

    V = check_range("V_inf", V_inf, 0.0, math.inf, lo_open=True, unit="R0^3")
    check_range("theta_r", theta_r, 0.0, math.pi / 2, unit="rad")
    check_range("theta_a", theta_a, theta_r, math.pi / 2, unit="rad")
    check_range("N_c", N_c, 0.0, math.inf, lo_open=True)
    if d not in (1, 2, 3):
        raise DomainError(f"d = {d!r} is outside the allowed values 1, 2, 3")
    check_range("C", C, 0.0, math.inf, lo_open=True)
    xi = check_range("xi", xi, 0.0, math.inf, lo_open=True)
    V0, S0 = V / xi ** 3, S / xi
    th_p = 0.5 * (theta_r + theta_a) if theta_pinned is None else check_range(
        "theta_pinned", theta_pinned, theta_r, theta_a, unit="rad")

    def sliding(theta):
        _, k, st = T.sliding_dPdV(tab, V0, S0, theta)
        if st != 0:
            raise DomainError(f"no sliding bridge in the table at V = {V:g}, theta = {theta:g} rad (status {st})")
        return k / xi ** 4

    kA = sliding(theta_a)
    kR = sliding(theta_r)
    _, beta, st = T.sliding_lookup(tab, V0, S0, th_p)
    if st != 0:
        raise DomainError(f"no bridge in the table at V = {V:g}, theta = {th_p:g} rad (status {st})")
    _, _, kP, st = T.pinned_dPdV(tab, V0, S0, beta, th_p)
    if st != 0:
        raise DomainError(f"pinned inversion failed at V = {V:g}, beta = {beta:g} rad (status {st})")
    kP /= xi ** 4
    # the paper's pinned definition: held at the receding bridge's beta of V_inf (theta = theta_r there)
    _, beta_r, st = T.sliding_lookup(tab, V0, S0, theta_r)
    if st != 0:
        raise DomainError(f"no bridge in the table at V = {V:g}, theta = {theta_r:g} rad (status {st})")
    _, _, kPr, st = T.pinned_dPdV(tab, V0, S0, beta_r, theta_r)
    if st != 0:
        raise DomainError(f"pinned inversion failed at V = {V:g}, beta = {beta_r:g} rad (status {st})")
    kPr /= xi ** 4
    f = C * N_c / (2.0 * d)
    q = math.pi / 4.0
    D = [f * kA, f * kR, f * kP]
    De = D[2] if theta_a > theta_r else D[0]
    Dpr = f * kPr

    def tau(x: float) -> float:
        return 1.0 / (x * q * q)

    return EffectiveDiffusion(De, tau(De), D[0], D[1], D[2], kA, kR, kP, q, D[1], tau(D[1]), Dpr, tau(Dpr),
                              beta_r)
