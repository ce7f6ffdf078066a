"""Analytic limits of the exact bridge solver: touching-sphere small-volume asymptotics and the catenoid."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from pendular.bridge import profile as pr
from pendular.bridge import solver

DEG = math.pi / 180.0


@pytest.mark.parametrize("theta_deg", [0.0, 7.0, 30.0, 60.0, 80.0])
def test_small_volume_limit_at_contact(theta_deg):
    """P -> -cos(theta) sqrt(2 pi / V) and beta -> (2 V / pi)^(1/4) as V -> 0 at S = 0.

    The relative deviations must vanish like V^(1/4) (the next order of the
    expansion in beta): the deviation shrinks by 100^(1/4) for every factor 100
    in V, and is small in absolute terms at V = 1e-14.
    """
    theta = theta_deg * DEG
    Vs = [1e-8, 1e-10, 1e-12, 1e-14]
    dP = []
    db = []
    for V in Vs:
        sol = solver.solve_sliding(V, 0.0, theta)
        dP.append(sol.P / (-math.cos(theta) * math.sqrt(2 * math.pi / V)) - 1.0)
        db.append(sol.beta / (2 * V / math.pi) ** 0.25 - 1.0)
    for dev in (dP, db):
        ratios = [dev[i] / dev[i + 1] for i in range(len(dev) - 1)]
        np.testing.assert_allclose(ratios, 100 ** 0.25, rtol=0.01)
    assert abs(dP[-1]) < 1e-2 and abs(db[-1]) < 1e-3


def _catenoid_volume(S=0.1, theta=20 * DEG):
    def P_of(V):
        return solver.solve_sliding(V, S, theta).P
    return brentq(P_of, 0.2, 0.5, xtol=1e-15, rtol=1e-14)


def test_catenoid_at_zero_pressure():
    """Where P crosses 0 the meridian is the catenoid r = r0 cosh(z / r0); its volume and
    contact point follow in closed form."""
    S, theta = 0.1, 20 * DEG
    V0 = _catenoid_volume(S, theta)
    sol = solver.solve_sliding(V0, S, theta)
    assert abs(sol.P) < 1e-10
    r0 = sol.r_neck
    z, r = solver.profile(sol, n=400)
    np.testing.assert_allclose(r, r0 * np.cosh(z / r0), rtol=1e-10)
    # contact of the catenoid with the sphere, and the volume of revolution minus the caps
    zc = 1 + S / 2
    z_guess = zc - math.cos(sol.beta)  # only brackets the root; the root itself is the catenoid's
    z_c = brentq(lambda t: (r0 * math.cosh(t / r0)) ** 2 + (zc - t) ** 2 - 1, 0.0, 1.2 * z_guess, xtol=1e-16)
    r_c = r0 * math.cosh(z_c / r0)
    beta = math.atan2(r_c, zc - z_c)
    assert sol.beta == pytest.approx(beta, abs=1e-10)
    # catenoid tangent angle at the contact: tan a = sinh(z/r0); theta = pi/2 - beta - a
    a_c = math.atan(math.sinh(z_c / r0))
    assert sol.theta == pytest.approx(math.pi / 2 - beta - a_c, abs=1e-10)
    h = 1 - math.cos(beta)
    vol = 2 * (math.pi * r0 ** 2 * (z_c / 2 + r0 * math.sinh(2 * z_c / r0) / 4) - math.pi * h * h * (3 - h) / 3)
    assert V0 == pytest.approx(vol, rel=1e-10)
    # force of a catenoid: tension only, 2 pi r0
    assert sol.force == pytest.approx(2 * math.pi * r0, rel=1e-10)


def test_cylinder_shot():
    """P = 1/r0 is the cylinder: the shot meets the sphere at r = r0 with a = 0."""
    r0, S = 0.3, 0.2
    res = np.empty(pr._R_N)
    pr.shoot(r0, 1.0 / r0, S, pr.TOL, r0, r0 ** 3, res, 0, 0.0)
    assert res[pr._R_STATUS] == 0
    assert res[pr._R_R] == pytest.approx(r0, rel=1e-13)
    assert res[pr._R_A] == pytest.approx(0.0, abs=1e-13)
    z_c = 1 + S / 2 - math.sqrt(1 - r0 ** 2)
    h = 1 - math.sqrt(1 - r0 ** 2)
    assert res[pr._R_V] == pytest.approx(2 * (math.pi * r0 ** 2 * z_c - math.pi * h * h * (3 - h) / 3), rel=1e-12)
