"""Exact unequal-sphere bridges (beyond the paper) and the error of the Derjaguin scaling."""

import math

import numpy as np
import pytest

from pendular.bridge import scaling, solver, unequal

DEG = math.pi / 180.0


@pytest.mark.parametrize("V,S,theta_deg", [(1e-3, 0.0, 20), (0.02, 0.1, 45), (1e-6, 0.0, 30), (1e-3, 0.0, 0), (1e-6, 0.005, 7)])
def test_reduces_to_equal_sphere_solver(V, S, theta_deg):
    theta = theta_deg * DEG
    ex = unequal.solve_sliding_unequal(V, S, theta, 1.0, 1.0)
    eq = solver.solve_sliding(V, S, theta)
    assert ex.P == pytest.approx(eq.P, rel=1e-9)
    assert ex.beta1 == pytest.approx(eq.beta, abs=1e-10)
    assert ex.beta2 == pytest.approx(eq.beta, abs=1e-10)
    assert ex.force == pytest.approx(eq.force, rel=1e-9)
    # equal beads of radius 0.6: exactly the unit bridge scaled (Derjaguin is exact here)
    ex6 = unequal.solve_sliding_unequal(V, S, theta, 0.6, 0.6)
    sc6 = scaling.solve_sliding_scaled(V, S, theta, 0.6)
    assert ex6.P == pytest.approx(sc6.P, rel=1e-9)


def test_swapping_the_spheres():
    V, S, theta = 2e-3, 0.05, 30 * DEG
    a = unequal.solve_sliding_unequal(V, S, theta, 1.0, 0.6)
    b = unequal.solve_sliding_unequal(V, S, theta, 0.6, 1.0)
    assert a.P == pytest.approx(b.P, rel=1e-9)
    assert a.beta1 == pytest.approx(b.beta2, abs=1e-10)
    assert a.beta2 == pytest.approx(b.beta1, abs=1e-10)
    # the contact line sits at a larger filling angle on the smaller sphere
    assert a.beta2 > a.beta1


def test_derjaguin_error_vanishes_for_small_bridges(capsys):
    """Small bridges only see the gap profile r^2 / R_c, so the Derjaguin scaling becomes exact
    as V -> 0; the measured error must shrink monotonically with V.  The table is printed."""
    R1, R2 = 1.0, 0.5
    Vs = [1e-6, 1e-4, 1e-3, 1e-2]
    thetas = [0.0, 7 * DEG, 20 * DEG, 45 * DEG, 70 * DEG]
    err = unequal.derjaguin_error_table(Vs, thetas, R1, R2)
    # (up to V = 1e-3: at larger V and theta the pressure itself passes through zero, where a
    # relative error means little)
    assert np.all(np.abs(err[1:3]) > np.abs(err[0:2]))
    assert np.all(np.abs(err[0]) < 1e-5)
    with capsys.disabled():
        print(f"\nDerjaguin P error (P_scaled / P_exact - 1), R1 = {R1}, R2 = {R2}, S = 0")
        print("V \\ theta[deg] " + " ".join(f"{t / DEG:>10.0f}" for t in thetas))
        for V, row in zip(Vs, err):
            print(f"{V:<15g}" + " ".join(f"{x:+10.2e}" for x in row))
