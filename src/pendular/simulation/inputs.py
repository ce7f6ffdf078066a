"""The physical inputs of a run that are not the network: contact angles and initial volumes.

Angles are radians here as everywhere in the Python API. A contact angle above
pi/2 rad cannot be that of a wetting liquid's bridge in this model (the tables
end at 85 deg); such a value is almost always a number of degrees passed where
radians are expected, so it is refused with a hint instead of being read as
radians (32 "degrees" read as radians would be 1833 deg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pendular.errors import ConfigError, DomainError, check_angle

__all__ = ["Hysteresis", "ExponentialVolumes", "check_angle", "THETA_MAX"]

#: Largest contact angle a run accepts [rad] (the default table's theta range ends at 85 deg).
THETA_MAX = math.radians(85.0)


@dataclass(frozen=True)
class Hysteresis:
    """Receding and advancing contact angles of every bridge [rad], 0 <= theta_r <= theta_a <= 85 deg.

    ``Hysteresis.from_degrees(7, 32)`` is the paper's set-up B with dtheta = 25 deg;
    ``theta_r == theta_a`` switches hysteresis off (single-valued P(V)).
    """

    theta_r: float
    theta_a: float

    def __post_init__(self) -> None:
        tr = check_angle("theta_r", self.theta_r, 0.0, THETA_MAX)
        ta = check_angle("theta_a", self.theta_a, 0.0, THETA_MAX)
        if ta < tr:
            raise DomainError(f"theta_a = {ta:.6g} rad ({math.degrees(ta):.4g} deg) is outside the allowed "
                              f"range [theta_r = {tr:.6g} rad, {THETA_MAX:.6g} rad]")
        object.__setattr__(self, "theta_r", tr)
        object.__setattr__(self, "theta_a", ta)

    @classmethod
    def from_degrees(cls, theta_r_deg: float, theta_a_deg: float) -> "Hysteresis":
        """Contact angles given in degrees (the CLI's and the config files' unit)."""
        return cls(math.radians(float(theta_r_deg)), math.radians(float(theta_a_deg)))

    @property
    def dtheta(self) -> float:
        """Hysteresis width theta_a - theta_r [rad]."""
        return self.theta_a - self.theta_r

    @property
    def degrees(self) -> tuple[float, float]:
        """(theta_r, theta_a) in degrees, for labels."""
        return math.degrees(self.theta_r), math.degrees(self.theta_a)


@dataclass(frozen=True)
class ExponentialVolumes:
    """Initial volumes drawn from the paper's pdf exp(-V/<V>)/<V> [R0^3] with an explicit seed.

    ``mean`` is <V> of the unscaled bridge; on a polydisperse packing each draw is
    the volume of the bridge itself (no Derjaguin rescaling of the draw). Draws
    above the bridge table's V_max (as xi^3 V_max for a bridge of factor xi) are
    redrawn (the pdf is truncated there); the number redrawn is reported.
    """

    mean: float = 0.02
    seed: int = 1

    def __post_init__(self) -> None:
        m = float(self.mean)
        if not (math.isfinite(m) and 0.0 < m <= 1.0):
            raise DomainError(f"mean volume = {self.mean!r} R0^3 is outside the allowed range (0, 1] R0^3")
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or not 0 <= int(self.seed) < 2 ** 63:
            raise ConfigError(f"seed = {self.seed!r} is outside the allowed range [0, 2^63) (integer)")

    def draw(self, n: int, v_max: float | np.ndarray = math.inf) -> tuple[np.ndarray, int]:
        """(volumes (n,) [R0^3], number of bridges whose first draw was redrawn): every V in (0, v_max].

        The count is of bridges, not of draws: a bridge redrawn twice counts once.
        """
        rng = np.random.Generator(np.random.PCG64(int(self.seed)))
        V = rng.exponential(float(self.mean), n)
        cap = np.broadcast_to(np.asarray(v_max, dtype=np.float64), (n,))
        redrawn = np.zeros(n, dtype=bool)
        for _ in range(1000):
            bad = (V <= 0.0) | (V > cap)
            k = int(bad.sum())
            if k == 0:
                return V, int(redrawn.sum())
            redrawn |= bad
            V[bad] = rng.exponential(float(self.mean), k)
        raise DomainError(f"mean volume {self.mean:g} R0^3 is too large for the bridge table "
                          f"(V_max = {float(np.min(cap)):g} R0^3): most draws lie above it")
