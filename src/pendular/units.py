"""Physical time scales of liquid transport between capillary bridges.

All inputs and outputs are SI. The formulas are those of the model paper
(Mani, Semprebon, Kadau, Herrmann, Brinkmann & Herminghaus, "The role of
contact angle hysteresis for fluid transport in wet granular matter",
section "Transport timescales"):

- viscous film flow            T_v = eta R0^4 / (gamma h0^3)
- diffusion through the vapour T_d = p* n_l*^2 R0^3 / (gamma n_v*^2 D)
- both together                T0  = T_v T_d / (T_v + T_d)
- regime number                J   = T_v / T_d      (J >> 1: vapour diffusion dominates)
- hydrostatic length           L_perp = gamma / (delta_rho g R0)

The dimensionless simulation time t relates to physical time as t_phys = t * T0.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from pendular.errors import DomainError

#: Inputs of the paper's discussion: R0 = 280 um glass beads, water.
PAPER_R0 = 280e-6  # m
PAPER_GAMMA = 72e-3  # N/m
PAPER_ETA = 1e-3  # Pa s
PAPER_T0 = 2.1e5  # s, fitted to the experiments of Scheel et al.
#: Water at 300 K (SPEC section 4).
WATER_P_SAT = 3.52e3  # Pa
WATER_N_LIQUID = 5.56e4  # mol/m^3
WATER_N_VAPOUR = 1.41  # mol/m^3
WATER_DIFFUSIVITY = 2.57e-5  # m^2/s
G = 9.81  # m/s^2


def _positive(name: str, value: float, unit: str) -> float:
    v = float(value)
    if not (v > 0.0 and math.isfinite(v)):
        raise DomainError(f"{name} = {value!r} {unit} is outside the allowed range (0, inf) {unit}")
    return v


def _result(name: str, unit: str, compute, **inputs: float) -> float:
    """``compute()`` if it is a finite positive float, else one DomainError naming the inputs.

    Inputs that are each in range can still give a result beyond double precision
    (h0 = 1e300 m: h0^3 overflows); that is an input error (a unit slip), not a crash.
    """
    try:
        v = float(compute())
    except (OverflowError, ZeroDivisionError):
        v = math.nan
    if not (v > 0.0 and math.isfinite(v)):
        given = ", ".join(f"{k} = {x:g}" for k, x in inputs.items())
        raise DomainError(f"{name} [{unit}] is not a finite positive number for {given} (beyond double "
                          f"precision); check the inputs' units (SI)")
    return v


def viscous_time(R0: float, gamma: float, eta: float, h0: float) -> float:
    """Capillary-viscous time T_v = eta R0^4 / (gamma h0^3) of film flow [s].

    R0 bead radius [m], gamma surface tension [N/m], eta viscosity [Pa s],
    h0 wetting-film thickness [m].
    """
    R0 = _positive("R0", R0, "m")
    gamma = _positive("gamma", gamma, "N/m")
    eta = _positive("eta", eta, "Pa s")
    h0 = _positive("h0", h0, "m")
    return _result("T_v", "s", lambda: eta * R0**4 / (gamma * h0**3), R0=R0, gamma=gamma, eta=eta, h0=h0)


def diffusion_time(R0: float, gamma: float, p_sat: float, n_liquid: float, n_vapour: float,
                   diffusivity: float) -> float:
    """Vapour-diffusion time T_d = p* n_l*^2 R0^3 / (gamma n_v*^2 D) [s].

    p_sat saturated vapour pressure p* [Pa], n_liquid and n_vapour molar
    densities of liquid and vapour at coexistence [mol/m^3], diffusivity D of
    the molecules in the vapour [m^2/s].
    """
    R0 = _positive("R0", R0, "m")
    gamma = _positive("gamma", gamma, "N/m")
    p_sat = _positive("p_sat", p_sat, "Pa")
    n_liquid = _positive("n_liquid", n_liquid, "mol/m^3")
    n_vapour = _positive("n_vapour", n_vapour, "mol/m^3")
    diffusivity = _positive("diffusivity", diffusivity, "m^2/s")
    return _result("T_d", "s", lambda: p_sat * n_liquid**2 * R0**3 / (gamma * n_vapour**2 * diffusivity),
                   R0=R0, gamma=gamma, p_sat=p_sat, n_liquid=n_liquid, n_vapour=n_vapour, diffusivity=diffusivity)


def combined_time(T_v: float, T_d: float = math.inf) -> float:
    """T0 = T_v T_d / (T_v + T_d) [s]: both transport paths act in parallel.

    ``T_d = inf`` (no vapour transport) gives T0 = T_v.
    """
    T_v = _positive("T_v", T_v, "s")
    if T_d == math.inf:
        return T_v
    T_d = _positive("T_d", T_d, "s")
    return _result("T0", "s", lambda: T_v / (1.0 + T_v / T_d), T_v=T_v, T_d=T_d)


def hydrostatic_length(R0: float, gamma: float, delta_rho: float, g: float = G) -> float:
    """L_perp = gamma / (delta_rho g R0) [m]: vertical extent beyond which gravity matters."""
    R0 = _positive("R0", R0, "m")
    gamma = _positive("gamma", gamma, "N/m")
    delta_rho = _positive("delta_rho", delta_rho, "kg/m^3")
    g = _positive("g", g, "m/s^2")
    return _result("L_perp", "m", lambda: gamma / (delta_rho * g * R0), R0=R0, gamma=gamma, delta_rho=delta_rho, g=g)


def film_thickness_for(T0: float, R0: float, gamma: float, eta: float, T_d: float = math.inf) -> float:
    """Invert T0 for the film thickness h0 [m] that produces it.

    With vapour transport (finite T_d) the film must supply the rest:
    1/T_v = 1/T0 - 1/T_d, which needs T0 < T_d.
    """
    T0 = _positive("T0", T0, "s")
    if T_d != math.inf:
        T_d = _positive("T_d", T_d, "s")
        if T0 >= T_d:
            raise DomainError(
                f"T0 = {T0:g} s is not reachable: vapour diffusion alone gives T_d = {T_d:g} s, "
                f"so T0 must lie in (0, {T_d:g}) s")
        T_v = _result("T_v", "s", lambda: T0 / (1.0 - T0 / T_d), T0=T0, T_d=T_d)
    else:
        T_v = T0
    R0 = _positive("R0", R0, "m")
    gamma = _positive("gamma", gamma, "N/m")
    eta = _positive("eta", eta, "Pa s")
    return _result("h0", "m", lambda: (eta * R0**4 / (gamma * T_v)) ** (1.0 / 3.0), T0=T0, R0=R0, gamma=gamma,
                   eta=eta)


@dataclass(frozen=True)
class Timescales:
    """All time scales of one physical system (SI units)."""

    R0: float  #: bead radius [m]
    h0: float  #: film thickness [m]
    T_v: float  #: viscous film time [s]
    T_d: float  #: vapour diffusion time [s] (inf without vapour transport)
    T0: float  #: combined time unit of the simulations [s]
    J: float  #: T_v / T_d (0 without vapour transport)
    L_perp: float | None  #: hydrostatic length [m] (None without delta_rho)

    def as_dict(self) -> dict:
        return asdict(self)


def timescales(R0: float = PAPER_R0, gamma: float = PAPER_GAMMA, eta: float = PAPER_ETA, *,
               h0: float | None = None, T0: float | None = None,
               p_sat: float | None = None, n_liquid: float | None = None,
               n_vapour: float | None = None, diffusivity: float | None = None,
               delta_rho: float | None = None, g: float = G) -> Timescales:
    """Compute every time scale from SI inputs; give exactly one of ``h0`` or ``T0``.

    Vapour diffusion is included when all four vapour inputs are given (none
    means film flow only; a partial set is an error).
    """
    vapour = (p_sat, n_liquid, n_vapour, diffusivity)
    if any(v is not None for v in vapour):
        if any(v is None for v in vapour):
            raise DomainError("vapour transport needs all of p_sat, n_liquid, n_vapour and diffusivity")
        T_d = diffusion_time(R0, gamma, p_sat, n_liquid, n_vapour, diffusivity)
    else:
        T_d = math.inf
    if (h0 is None) == (T0 is None):
        raise DomainError("give exactly one of h0 (film thickness) or T0 (measured time unit)")
    if h0 is None:
        h0 = film_thickness_for(T0, R0, gamma, eta, T_d)
    T_v = viscous_time(R0, gamma, eta, h0)
    T0_value = combined_time(T_v, T_d)
    J = 0.0 if T_d == math.inf else T_v / T_d
    L_perp = None if delta_rho is None else hydrostatic_length(R0, gamma, delta_rho, g)
    return Timescales(R0=float(R0), h0=float(h0), T_v=T_v, T_d=T_d, T0=T0_value, J=J, L_perp=L_perp)
