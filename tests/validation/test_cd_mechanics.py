"""Contact Dynamics against exact solutions of rigid-body mechanics.

Units are the internal ones of pendular.particles: R0, t_g = sqrt(R0/g), rho R0^3
(gravity = 1). References: Brendel, Unger & Wolf 2004 ("Contact dynamics for
beginners") for the CD scheme; the sliding-to-rolling transition of a sphere
on a plane is textbook rigid-body mechanics (e.g. Landau & Lifshitz, Mechanics,
par. 32): deceleration mu g until v = 5/7 v0, then rolling without slipping.
"""

import math

import numpy as np
import pytest

from pendular.particles.dynamics import Beads, Box, CDParams, CDSystem, WallMotion, kinetic_energy, step


def _system(x, r, lx=20.0, **kw):
    return CDSystem(Beads.at_rest(np.array(x, float), np.array(r, float)), Box(lx, lx), **kw)


@pytest.mark.parametrize("kernel", ["numba", "numpy"])
def test_bead_at_rest_on_wall_stays_at_rest(kernel):
    s = _system([[3.0, 4.0, 0.9]], [0.9])
    p = CDParams(dt=0.02, mu=0.3, tol=1e-12, kernel=kernel)
    for _ in range(200 if kernel == "numba" else 20):
        info = step(s, p)
    assert abs(s.beads.x[0, 2] - 0.9) < 1e-12
    assert np.abs(s.beads.v).max() < 1e-12 and np.abs(s.beads.w).max() < 1e-12
    # the wall carries the weight: P_n = m g dt
    assert info.P[0, 2] == pytest.approx(s.beads.mass[0] * p.dt, rel=1e-12)


def test_sliding_bead_decelerates_at_mu_g_then_rolls_at_five_sevenths():
    mu, v0, dt, r = 0.3, 1.0, 0.005, 0.8
    s = _system([[5.0, 5.0, r]], [r])
    s.beads.v[0] = [v0 * math.cos(0.3), v0 * math.sin(0.3), 0.0]
    p = CDParams(dt=dt, mu=mu, tol=1e-13)
    speeds, omegas = [], []
    for _ in range(400):
        step(s, p)
        speeds.append(np.linalg.norm(s.beads.v[0, :2]))
        omegas.append(s.beads.w[0].copy())
    speeds = np.array(speeds)
    t_roll = 2 * v0 / (7 * mu)  # end of sliding: v0 - mu g t = 5/7 v0
    k_roll = int(t_roll / dt)
    decel = -np.diff(speeds[: k_roll - 1]) / dt
    np.testing.assert_allclose(decel, mu, rtol=1e-9)
    np.testing.assert_allclose(speeds[k_roll + 2:], 5 / 7 * v0, rtol=1e-9)
    # rolling without slipping: contact point at rest, w = z x v / r... with w x (-r z) = -v
    v, w = s.beads.v[0], s.beads.w[0]
    slip = v + np.cross(w, [0, 0, -r])
    assert np.linalg.norm(slip) < 1e-10
    assert abs(s.beads.x[0, 2] - r) < 1e-12


@pytest.mark.parametrize("radii", [[1.0] * 6, [0.8, 1.0, 0.85, 0.95, 0.9, 0.82, 1.0, 0.88]])
def test_column_contact_forces_equal_weight_above(radii):
    r = np.array(radii)
    z = np.cumsum(2 * r) - r
    s = _system(np.column_stack([np.full(r.size, 5.0), np.full(r.size, 5.0), z]), r)
    p = CDParams(dt=0.01, mu=0.3, tol=1e-13, max_iter=100000)
    for _ in range(50):
        info = step(s, p)
    m = s.beads.mass
    c = info.contacts
    fn = (info.P * c.normal).sum(1) / p.dt
    for k in range(c.i.size):
        upper = c.j[k]  # the wall (i = -1) or the lower bead is i, bead j sits on it
        expected = m[upper:].sum() if c.gap[k] < 1e-9 else 0.0
        assert fn[k] == pytest.approx(expected, rel=1e-9, abs=1e-12)
    assert (np.abs(fn) > 0).sum() == r.size  # one loaded contact per bead
    assert np.abs(s.beads.x[:, 2] - z).max() < 1e-10


@pytest.mark.parametrize("mu", [0.0, 0.5])
def test_free_collision_conserves_momentum(mu):
    s = _system([[5.0, 5.0, 5.0], [7.3, 5.6, 5.2]], [1.0, 0.8])
    s.beads.v[0] = [1.0, 0.1, 0.0]
    s.beads.v[1] = [-0.8, 0.0, 0.05]
    s.beads.w[0] = [0.0, 0.0, 3.0]
    b = s.beads
    p = CDParams(dt=0.01, mu=mu, tol=1e-14, gravity=0.0)

    def momenta():
        lin = (b.mass[:, None] * b.v).sum(0)
        ang = (b.mass[:, None] * np.cross(b.x, b.v)).sum(0) + (b.inertia[:, None] * b.w).sum(0)
        return lin, ang

    lin0, ang0 = momenta()
    e0 = kinetic_energy(b)
    hit = 0
    for _ in range(150):
        info = step(s, p)
        hit += int(np.abs(info.P).sum() > 0)
    lin1, ang1 = momenta()
    assert hit > 0  # they did collide
    np.testing.assert_allclose(lin1, lin0, rtol=0, atol=1e-13)
    if mu == 0.0:
        # frictionless impulses act along the line of centres: no torque about the origin
        np.testing.assert_allclose(ang1, ang0, rtol=0, atol=1e-12)
    assert kinetic_energy(b) < e0  # perfectly inelastic
    n = (b.x[1] - b.x[0]) / np.linalg.norm(b.x[1] - b.x[0])
    assert (b.v[1] - b.v[0]) @ n >= -1e-12


def test_periodic_images_collide_like_unwrapped_pair():
    L = 12.0
    runs = []
    for shift in (0.0, L / 2):
        x = np.array([[0.6, 3.0, 4.0], [L - 1.5, 3.2, 4.0]])
        x[:, 0] = (x[:, 0] + shift) % L
        s = _system(x, [1.0, 0.9], lx=L)
        s.beads.v[1] = [1.0, 0.0, 0.0]  # moves +x across the boundary into bead 0
        p = CDParams(dt=0.01, mu=0.4, tol=1e-14, gravity=0.0)
        for _ in range(200):
            step(s, p)
        runs.append(s)
    a, b = runs
    assert np.abs(a.beads.v[0]).max() > 0.1  # momentum went across the boundary
    np.testing.assert_allclose(a.beads.v, b.beads.v, atol=1e-12)
    np.testing.assert_allclose(a.beads.w, b.beads.w, atol=1e-12)
    d = a.beads.x - b.beads.x
    d[:, 0] += L / 2  # b is a shifted by L/2 (mod L)
    d[:, 0] -= L * np.round(d[:, 0] / L)
    assert np.abs(d).max() < 1e-10


def test_bead_follows_wall_below_gamma_one_and_takes_off_above():
    omega = 2 * math.pi / 4.0
    for gamma in (0.8, 2.0):
        s = _system([[2.0, 2.0, 1.0]], [1.0], lx=5.0, wall=WallMotion(gamma / omega ** 2, omega))
        p = CDParams(dt=0.002, mu=0.3, tol=1e-13)
        gaps = []
        for _ in range(int(1.0 * 4.0 / p.dt)):
            step(s, p)
            gaps.append(s.beads.x[0, 2] - 1.0 - s.z_wall())
        gaps = np.array(gaps)
        assert gaps.min() > -1e-12  # never penetrates the moving wall
        if gamma < 1:
            assert gaps.max() < 1e-9
        else:
            # free flight starts when the wall decelerates faster than g: sin(omega t) = 1/Gamma
            k = np.argmax(gaps > 1e-9)
            t_off = (k + 1) * p.dt
            assert math.sin(omega * t_off) == pytest.approx(1 / gamma, abs=3 * omega * p.dt)
            assert t_off < math.pi / (2 * omega)
