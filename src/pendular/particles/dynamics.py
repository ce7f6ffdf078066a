"""Contact Dynamics time stepping of frictional spheres above a moving bottom wall.

Internal units: length R0 (= R+), time t_g = sqrt(R0/g), mass rho R0^3, so that
gravity is 1 along -z; ``units`` converts to SI at the edges. Periodic in x and
y, open top, a rigid wall at z = z_w(t) = A sin(omega t).

One step (Moreau-Jean, implicit Euler in velocities; see
:mod:`pendular.particles.gauss_seidel`): detect contacts at the start of the
step, free velocities v + dt g, solve the impulses by nonlinear Gauss-Seidel,
then x += dt v_new (the wall moves to its exact z_w(t + dt)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from pendular.errors import DomainError, check_range
from pendular.particles.contacts import Contacts, VerletList, detect_contacts
from pendular.particles.gauss_seidel import (gs_solve_nb, gs_solve_numpy, gs_solve_slabs_nb,
                                              gs_solve_slabs_serial_nb, slab_order)

G_SI = 9.81
"""Acceleration of gravity in m/s^2 (as in the paper)."""


@dataclass
class Beads:
    """Bead state, n beads. x, v, w: (n, 3) centres, velocities, angular velocities; r: (n,)."""

    x: np.ndarray
    v: np.ndarray
    w: np.ndarray
    r: np.ndarray

    @classmethod
    def at_rest(cls, x: np.ndarray, r: np.ndarray) -> "Beads":
        x = np.array(x, dtype=float).reshape(-1, 3)
        r = np.array(r, dtype=float).reshape(-1)
        if r.size != x.shape[0]:
            raise DomainError(f"radii has {r.size} entries but there are {x.shape[0]} centres")
        if r.size and not (r.min() > 0 and np.isfinite(r).all()):
            raise DomainError(f"radii must be finite and > 0, got min {r.min()!r}")
        return cls(x, np.zeros_like(x), np.zeros_like(x), r)

    @property
    def n(self) -> int:
        return self.r.size

    @property
    def mass(self) -> np.ndarray:
        """(n,) masses in rho R0^3."""
        return 4.0 / 3.0 * math.pi * self.r ** 3

    @property
    def inertia(self) -> np.ndarray:
        """(n,) moments of inertia of solid spheres, 2/5 m r^2."""
        return 0.4 * self.mass * self.r ** 2


@dataclass(frozen=True)
class Box:
    """Periodic box lengths lx, ly in R0 (z is open above the wall)."""

    lx: float
    ly: float


@dataclass(frozen=True)
class WallMotion:
    """Sinusoidal bottom-wall height z_w(t) = amplitude sin(omega t) (internal units)."""

    amplitude: float = 0.0
    omega: float = 0.0

    @classmethod
    def from_gamma(cls, gamma: float, frequency_hz: float, R0_m: float) -> "WallMotion":
        """Wall motion with dimensionless acceleration Gamma = A (2 pi f)^2 / g at frequency f.

        R0_m: length unit in metres. Returns amplitude in R0 and omega in 1/t_g.
        """
        check_range("Gamma", gamma, 0.0, 100.0)
        check_range("frequency", frequency_hz, 0.0, 1e6, lo_open=True, unit="Hz")
        om_si = 2 * math.pi * frequency_hz
        amp_m = gamma * G_SI / om_si ** 2
        return cls.from_amplitude(amp_m, frequency_hz, R0_m)

    @classmethod
    def from_amplitude(cls, amplitude_m: float, frequency_hz: float, R0_m: float) -> "WallMotion":
        """Wall motion from amplitude (m) and frequency (Hz)."""
        check_range("amplitude", amplitude_m, 0.0, 1.0, unit="m")
        check_range("frequency", frequency_hz, 0.0, 1e6, lo_open=True, unit="Hz")
        t_g = math.sqrt(R0_m / G_SI)
        return cls(amplitude_m / R0_m, 2 * math.pi * frequency_hz * t_g)

    @property
    def gamma(self) -> float:
        """Dimensionless peak acceleration A omega^2 / g."""
        return self.amplitude * self.omega ** 2

    def z(self, t: float) -> float:
        return self.amplitude * math.sin(self.omega * t)


@dataclass(frozen=True)
class CDParams:
    """Contact Dynamics parameters (internal units).

    dt: time step in t_g; mu: Coulomb friction coefficient (beads and wall);
    tol: Gauss-Seidel tolerance on the relative change of impulses per sweep;
    max_iter: maximum sweeps per step; alert: minimum alert distance in R0
    (pairs closer than this plus the distance they can close in one step are
    candidate contacts); gravity: g in units of g (1 = Earth; 0 for tests);
    kernel: "numba" or "numpy" (the slow reference twin); neighbours: "verlet"
    (a pair list with a skin of ``skin`` R0 kept across steps) or "cells" (a
    fresh cell-list search every step). Both give the same contacts, so the
    choice changes the cost only, never the result. ordering: the order of
    the Gauss-Seidel sweep, "key" (by contact key) or "slabs" (boxes at least
    four contact reaches wide are cut into slabs along x, swept in parallel
    two parities at a time; narrower boxes keep the key order). The orders
    converge to the same tolerance but not to the same bits; "slabs" does not
    depend on the number of threads. "key" is the default: with relax = 1 it
    reproduces the original solver bit for bit, and the threaded slab sweep (two barriers per
    sweep) slows down badly on an oversubscribed machine. relax: the
    relaxation factor omega of each contact update in (0, 2), 1 = plain
    Gauss-Seidel (the original solver's bits), above 1 projected
    over-relaxation (:mod:`pendular.particles.gauss_seidel`): the same
    problem and stopping rule. The default stays 1: at 1.6 a shaken bed
    needs 25-55 % fewer sweeps (1000-2500 beads, tol 1e-3), but pouring
    and the final settling need as many or more, each relaxed sweep costs
    about a quarter more, and a 1000-bead preparation formed half as many
    bridges while shaking, which is not yet understood (see DESIGN.md).
    gap_tol: > 0 (R0) adds a second stopping test, the largest normal-velocity
    residual of a sweep times dt at most gap_tol (the interpenetration or
    spurious separation left at one contact; see
    :mod:`pendular.particles.gauss_seidel`); 0, the default, uses ``tol`` only.
    push_out: the largest separation velocity (R0/t_g, >= 0) the non-penetration
    target gives a contact that overlaps at the start of the step: the target is
    min(-S/dt, push_out) for S < 0; inf, the default, removes every overlap within
    one step (u_n >= -S/dt, the original solver); 0 is Moreau's velocity-level
    condition u_n >= 0 (see :func:`pendular.particles.gauss_seidel.normal_target`).
    """

    dt: float = 0.01
    mu: float = 0.3
    tol: float = 1e-4
    max_iter: int = 1000
    alert: float = 0.02
    gravity: float = 1.0
    kernel: str = "numba"
    neighbours: str = "verlet"
    skin: float = 0.3
    ordering: str = "key"
    relax: float = 1.0
    gap_tol: float = 0.0
    push_out: float = math.inf

    def __post_init__(self) -> None:
        check_range("dt", self.dt, 0.0, 1.0, lo_open=True)
        check_range("mu", self.mu, 0.0, 10.0)
        check_range("tol", self.tol, 0.0, 1.0, lo_open=True)
        check_range("max_iter", self.max_iter, 1, 10**9)
        check_range("alert", self.alert, 0.0, 10.0)
        if self.kernel not in ("numba", "numpy"):
            raise DomainError(f"kernel = {self.kernel!r} is not one of 'numba', 'numpy'")
        if self.neighbours not in ("verlet", "cells"):
            raise DomainError(f"neighbours = {self.neighbours!r} is not one of 'verlet', 'cells'")
        check_range("skin", self.skin, 0.0, 10.0)
        if self.ordering not in ("key", "slabs"):
            raise DomainError(f"ordering = {self.ordering!r} is not one of 'key', 'slabs'")
        check_range("relax", self.relax, 0.0, 2.0, lo_open=True, hi_open=True)
        check_range("gap_tol", self.gap_tol, 0.0, 1.0, unit="R0")
        check_range("push_out", self.push_out, 0.0, math.inf, unit="R0/t_g")


@dataclass
class StepInfo:
    """What one step produced: the contacts, their impulses P (m, 3), sweeps and final relative change."""

    contacts: Contacts
    P: np.ndarray
    sweeps: int
    residual: float


@dataclass
class CDSystem:
    """Beads, box, wall motion and time; carries the previous impulses for warm starts."""

    beads: Beads
    box: Box
    wall: WallMotion = field(default_factory=WallMotion)
    t: float = 0.0
    wall_on: bool = True
    _keys: np.ndarray = field(default_factory=lambda: np.empty(0, np.int64), repr=False)
    _P: np.ndarray = field(default_factory=lambda: np.empty((0, 3)), repr=False)
    _verlet: VerletList | None = field(default=None, repr=False)

    def z_wall(self, t: float | None = None) -> float:
        return self.wall.z(self.t if t is None else t) if self.wall_on else 0.0

    def stop_wall(self) -> None:
        """Freeze the wall at z = 0 (call at a zero crossing of the motion)."""
        self.wall_on = False


def step(sys: CDSystem, p: CDParams) -> StepInfo:
    """Advance ``sys`` by one Contact Dynamics step of length p.dt (in place)."""
    b = sys.beads
    dt = p.dt
    zw0 = sys.z_wall()
    zw1 = sys.z_wall(sys.t + dt)
    v_wall = (zw1 - zw0) / dt
    vmax = float(np.sqrt((b.v ** 2).sum(axis=1).max())) if b.n else 0.0
    vmax += float((np.abs(b.w).max() if b.n else 0.0) * (b.r.max() if b.n else 0.0))
    # any pair that can close its gap within the step must be a candidate
    alert = p.alert + 2.0 * dt * (vmax + p.gravity * dt) + abs(zw1 - zw0)
    if p.neighbours == "verlet":
        if sys._verlet is None or sys._verlet.skin != p.skin:
            sys._verlet = VerletList(p.skin)
            sys._verlet.seed(sys._keys, sys._P, b.n)
        c, P = sys._verlet.contacts(b.x, b.r, sys.box.lx, sys.box.ly, alert, zw0)
    else:
        sys._verlet = None
        c = detect_contacts(b.x, b.r, sys.box.lx, sys.box.ly, alert, zw0)
        P = np.zeros((c.i.size, 3))
        if sys._keys.size and c.key.size:
            pos = np.searchsorted(sys._keys, c.key)
            pos = np.minimum(pos, sys._keys.size - 1)
            hit = sys._keys[pos] == c.key
            P[hit] = sys._P[pos[hit]]
    b.v[:, 2] -= p.gravity * dt
    inv_m = 1.0 / b.mass
    inv_I = 1.0 / b.inertia
    slabs = None
    if p.ordering == "slabs" and p.kernel == "numba" and c.i.size:
        first = np.where(c.i >= 0, c.i, c.j)
        slabs = slab_order(b.x[first, 0], sys.box.lx, 2.0 * float(b.r.max()) + alert)
    if slabs is not None:
        perm, bounds = slabs
        Ps = P[perm]
        solve = gs_solve_slabs_nb if numba.get_num_threads() > 1 else gs_solve_slabs_serial_nb
        sweeps, res = solve(c.i[perm], c.j[perm], c.normal[perm], c.gap[perm], b.v, b.w, inv_m,
                            b.r, inv_I, v_wall, dt, p.mu, p.tol, p.max_iter, Ps, bounds, p.relax, p.gap_tol,
                            p.push_out)
        P[perm] = Ps
    else:
        solve = gs_solve_nb if p.kernel == "numba" else gs_solve_numpy
        sweeps, res = solve(c.i, c.j, c.normal, c.gap, b.v, b.w, inv_m, b.r, inv_I, v_wall, dt,
                            p.mu, p.tol, p.max_iter, P, p.relax, p.gap_tol, p.push_out)
    b.x += dt * b.v
    b.x[:, 0] %= sys.box.lx
    b.x[:, 1] %= sys.box.ly
    sys.t += dt
    sys._keys = c.key
    sys._P = P
    if sys._verlet is not None:
        sys._verlet.store(P)
    return StepInfo(c, P, int(sweeps), float(res))


def kinetic_energy(b: Beads) -> float:
    """Total translational + rotational kinetic energy in rho R0^3 g R0."""
    return float(0.5 * (b.mass * (b.v ** 2).sum(1)).sum() + 0.5 * (b.inertia * (b.w ** 2).sum(1)).sum())


def gaps_min_image(x: np.ndarray, r: np.ndarray, i: np.ndarray, j: np.ndarray, box: Box) -> np.ndarray:
    """(m,) surface gaps of pairs (i, j) with the minimum-image convention in x, y."""
    d = x[j] - x[i]
    d[:, 0] -= box.lx * np.round(d[:, 0] / box.lx)
    d[:, 1] -= box.ly * np.round(d[:, 1] / box.ly)
    return np.linalg.norm(d, axis=1) - r[i] - r[j]


def slab_packing_fraction(x: np.ndarray, r: np.ndarray, box: Box, z_lo: float, z_hi: float) -> float:
    """Solid fraction in the slab z_lo < z < z_hi, counting the exact sphere parts inside it."""
    if not z_hi > z_lo:
        raise DomainError(f"slab z_hi = {z_hi!r} must exceed z_lo = {z_lo!r}")
    a = np.clip(z_lo - x[:, 2], -r, r)
    c = np.clip(z_hi - x[:, 2], -r, r)
    vol = math.pi * ((r ** 2 * c - c ** 3 / 3) - (r ** 2 * a - a ** 3 / 3))
    return float(vol.sum() / (box.lx * box.ly * (z_hi - z_lo)))


def force_coordination(info: StepInfo, n: int, *, select: np.ndarray | None = None,
                       threshold: float = 0.0) -> tuple[float, float]:
    """Mean number of force-carrying bead-bead contacts per non-rattler bead, and rattler fraction.

    Rattlers are beads with fewer than 2 force-carrying contacts (walls
    included), as in Agnolin & Roux, PRE 76, 061302 (2007), who report the
    coordination z* of the non-rattler backbone. ``select``: (n,) bool mask of
    beads to average over (e.g. away from the wall and the free surface).
    """
    c = info.contacts
    pn = (info.P * c.normal).sum(1)
    act = pn > threshold
    cnt = np.zeros(n, np.int64)
    pair = act & (c.i >= 0)
    np.add.at(cnt, c.i[pair], 1)
    np.add.at(cnt, c.j[pair], 1)
    cnt_all = cnt.copy()
    np.add.at(cnt_all, c.j[act & (c.i < 0)], 1)
    sel = np.ones(n, bool) if select is None else select
    backbone = sel & (cnt_all >= 2)
    if not backbone.any():
        return 0.0, 1.0
    return float(cnt[backbone].mean()), float(1.0 - backbone.sum() / max(sel.sum(), 1))
