"""Independent check of set-up A's agitation statistics: a soft-sphere DEM of the same shaking.

Run: PYTHONPATH=<src> NUMBA_NUM_THREADS=1 python benchmarks/dem_check.py [--n-beads 500] [--seeds 1 2 3]
     [--delta-g 1e-5 1e-6] [--zeta 0.59 2 5] [--gamma 3] [--cycles 2] [--out FILE.json] | --selftest

Not part of the package: a second method, written apart from the Contact Dynamics solver,
to decide which of CD's tolerance-dependent statistics are physical. The bed is the one
``cd_convergence.py`` pours by CD (same seed, same pour), with the liquid spread the same
way over its contacts; from there this script shakes it for ``--cycles`` wall periods
(the same wall motion z_w = A sin(omega t), Gamma = 3 at 50 Hz) and lets it settle with the
wall at rest, by explicit molecular dynamics with soft contacts (Cundall & Strack 1979,
Geotechnique 29, 47):

* normal: linear spring-dashpot, F_n = max(0, k_n delta - g_n u_n) with the overlap delta
  and the relative normal velocity u_n; g_n = 2 zeta sqrt(m_eff k_n), zeta the damping
  ratio (``--zeta``). Without the cut at F_n = 0 a binary collision would have the
  restitution e_n = exp(-pi zeta / sqrt(1 - zeta^2)) (Schaefer, Dippel & Wolf 1996,
  J. Phys. I France 6, 5; Luding 2008, Granular Matter 10, 235); with the cut (the force is
  never attractive) the contact ends early and e_n is larger, at least 0.135 at zeta = 1
  (e^-2; Schwager & Poeschel 2007, Granular Matter 9, 465), so e_n -> 0 (CD's perfectly inelastic
  contacts) needs zeta > 1: zeta = 0.59 / 1 / 2 / 5 give e_n = 0.25 / 0.135 / 0.048 / 0.009
  (``--selftest`` measures them);
* tangential: the Cundall-Strack spring, an elastic displacement xi accumulated from the
  tangential relative velocity at the contact point while the contact lasts, projected onto
  the current tangent plane, F_t = -k_t xi - g_t u_t, capped at the Coulomb limit mu F_n
  (xi then set to the slip value -F_t / k_t); k_t = 2/7 k_n, g_t from the same zeta;
* the same beads (radii, masses, moments of inertia 2/5 m r^2), mu for bead-bead and
  bead-wall contacts, gravity; time stepping by symplectic Euler with
  dt = t_c / (40 max(1, zeta)), t_c = pi sqrt(m_eff,min / k_n) (the dashpot's explicit step
  stays well inside its stability bound 2 zeta omega dt < 2).

Stiffness: ``--delta-g`` = m+ g / k_n in R0, the overlap under one largest bead's weight
(glass beads of R+ = 280 um under Hertz contact: ~1e-6 R0); CD is the rigid limit
delta_g -> 0, e_n -> 0. Contacts are the pairs within a skin of 0.25 R0 at the start of each
CD-length interval (the interval is CD's dt); the script checks that no bead moves more than
half the skin within an interval.

Liquid: set-up A's rules by the package's :class:`pendular.particles.liquid.Liquid`,
applied once per CD-length interval with the pairs that touched (delta > 0, the analogue of
CD's force-carrying pairs) at any DEM step of the interval, ruptures at Willett's S* from
the positions at the interval's end, so the event rule and its sampling are CD's.

Per run: bridges formed / ruptured while shaking and in all, KS, fraction at v_new,
sigma_V^2/<V>^2, packing and coordination of the settled bed (``cd_convergence``'s
statistics, the same code), largest overlap while shaking, DEM steps, CPU seconds.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
from scipy.spatial import cKDTree

from numba import njit

from cd_convergence import final_statistics, initial_liquid, pour
from pendular.io.atomic import write_bytes_atomic
from pendular.particles.contacts import Contacts
from pendular.particles.dynamics import Beads, CDParams, CDSystem, StepInfo
from pendular.particles.prepare import PrepareConfig

SKIN = 0.25


def pair_list(x: np.ndarray, r: np.ndarray, lx: float, ly: float, reach: float) -> np.ndarray:
    """(p, 2) pairs i < j whose surfaces are within ``reach`` (minimum image in x, y), sorted by (i, j)."""
    zspan = float(x[:, 2].max() - x[:, 2].min()) + 10.0
    pts = np.column_stack([x[:, 0] % lx, x[:, 1] % ly, x[:, 2] - x[:, 2].min()])
    tree = cKDTree(pts, boxsize=[lx, ly, 4.0 * zspan])
    pr = tree.query_pairs(2.0 * float(r.max()) + reach, output_type="ndarray")
    if pr.size == 0:
        return np.zeros((0, 2), np.int64)
    pr = np.sort(pr, axis=1).astype(np.int64)
    d = x[pr[:, 1]] - x[pr[:, 0]]
    d[:, 0] -= lx * np.round(d[:, 0] / lx)
    d[:, 1] -= ly * np.round(d[:, 1] / ly)
    keep = np.linalg.norm(d, axis=1) - r[pr[:, 0]] - r[pr[:, 1]] <= reach
    pr = pr[keep]
    return pr[np.lexsort((pr[:, 1], pr[:, 0]))]


@njit(cache=True)
def _contact_force(ux, uy, uz, nx, ny, nz, delta, meff, kn, kt, zeta, mu, xi, k, dt):
    """Force (on the second body) of one touching contact; updates the spring xi[k] in place."""
    un = ux * nx + uy * ny + uz * nz
    gn = 2.0 * zeta * math.sqrt(meff * kn)
    fn = kn * delta - gn * un
    if fn < 0.0:
        fn = 0.0
    utx, uty, utz = ux - un * nx, uy - un * ny, uz - un * nz
    # accumulate, then project the spring onto the current tangent plane
    sx, sy, sz = xi[k, 0] + utx * dt, xi[k, 1] + uty * dt, xi[k, 2] + utz * dt
    sn = sx * nx + sy * ny + sz * nz
    sx, sy, sz = sx - sn * nx, sy - sn * ny, sz - sn * nz
    gt = 2.0 * zeta * math.sqrt(meff * kt)
    ftx, fty, ftz = -kt * sx - gt * utx, -kt * sy - gt * uty, -kt * sz - gt * utz
    ft = math.sqrt(ftx * ftx + fty * fty + ftz * ftz)
    lim = mu * fn
    if ft > lim:
        s = lim / ft if ft > 0.0 else 0.0
        ftx, fty, ftz = ftx * s, fty * s, ftz * s
        sx, sy, sz = -ftx / kt, -fty / kt, -ftz / kt
    xi[k, 0], xi[k, 1], xi[k, 2] = sx, sy, sz
    return fn * nx + ftx, fn * ny + fty, fn * nz + ftz, fn


@njit(cache=True)
def dem_interval(x, v, w, r, m, I, lx, ly, pi, pj, xi_p, xi_w, touched, nsub, dt, t0, amp, omega, wall_on,
                 kn, kt, zeta, mu, gravity):
    """Advance nsub DEM steps from time t0; touched[k] |= pair k overlapped at some step.

    Returns the largest overlap met (R0). Wall: z_w = amp sin(omega t) when wall_on, else 0.
    """
    n = r.shape[0]
    npair = pi.shape[0]
    F = np.zeros((n, 3))
    T = np.zeros((n, 3))
    dmax = 0.0
    for s in range(nsub):
        t = t0 + s * dt
        if wall_on:
            zw = amp * math.sin(omega * t)
            vw = amp * omega * math.cos(omega * t)
        else:
            zw = 0.0
            vw = 0.0
        F[:, :] = 0.0
        T[:, :] = 0.0
        for k in range(npair):
            i = pi[k]
            j = pj[k]
            dx = x[j, 0] - x[i, 0]
            dy = x[j, 1] - x[i, 1]
            dz = x[j, 2] - x[i, 2]
            dx -= lx * np.rint(dx / lx)
            dy -= ly * np.rint(dy / ly)
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            delta = r[i] + r[j] - d
            if delta <= 0.0:
                xi_p[k, 0] = 0.0
                xi_p[k, 1] = 0.0
                xi_p[k, 2] = 0.0
                continue
            touched[k] = True
            if delta > dmax:
                dmax = delta
            nx, ny, nz = dx / d, dy / d, dz / d
            ri, rj = r[i], r[j]
            # u = (v_j + w_j x (-r_j n)) - (v_i + w_i x (r_i n))
            ux = v[j, 0] - rj * (w[j, 1] * nz - w[j, 2] * ny) - v[i, 0] - ri * (w[i, 1] * nz - w[i, 2] * ny)
            uy = v[j, 1] - rj * (w[j, 2] * nx - w[j, 0] * nz) - v[i, 1] - ri * (w[i, 2] * nx - w[i, 0] * nz)
            uz = v[j, 2] - rj * (w[j, 0] * ny - w[j, 1] * nx) - v[i, 2] - ri * (w[i, 0] * ny - w[i, 1] * nx)
            meff = m[i] * m[j] / (m[i] + m[j])
            fx, fy, fz, fn = _contact_force(ux, uy, uz, nx, ny, nz, delta, meff, kn, kt, zeta, mu, xi_p, k, dt)
            F[j, 0] += fx
            F[j, 1] += fy
            F[j, 2] += fz
            F[i, 0] -= fx
            F[i, 1] -= fy
            F[i, 2] -= fz
            # torques: (-r_j n) x F on j, (r_i n) x (-F) on i: both -r (n x F)
            cx, cy, cz = ny * fz - nz * fy, nz * fx - nx * fz, nx * fy - ny * fx
            T[j, 0] -= rj * cx
            T[j, 1] -= rj * cy
            T[j, 2] -= rj * cz
            T[i, 0] -= ri * cx
            T[i, 1] -= ri * cy
            T[i, 2] -= ri * cz
        for j in range(n):
            delta = zw + r[j] - x[j, 2]
            if delta <= 0.0:
                xi_w[j, 0] = 0.0
                xi_w[j, 1] = 0.0
                xi_w[j, 2] = 0.0
                continue
            if delta > dmax:
                dmax = delta
            rj = r[j]
            # n = +z (wall -> bead); u = v_j + w_j x (-r_j n) - (0, 0, vw)
            ux = v[j, 0] - rj * w[j, 1]
            uy = v[j, 1] + rj * w[j, 0]
            uz = v[j, 2] - vw
            fx, fy, fz, fn = _contact_force(ux, uy, uz, 0.0, 0.0, 1.0, delta, m[j], kn, kt, zeta, mu, xi_w, j, dt)
            F[j, 0] += fx
            F[j, 1] += fy
            F[j, 2] += fz
            T[j, 0] += rj * fy
            T[j, 1] -= rj * fx
        for j in range(n):
            v[j, 0] += dt * F[j, 0] / m[j]
            v[j, 1] += dt * F[j, 1] / m[j]
            v[j, 2] += dt * (F[j, 2] / m[j] - gravity)
            w[j, 0] += dt * T[j, 0] / I[j]
            w[j, 1] += dt * T[j, 1] / I[j]
            w[j, 2] += dt * T[j, 2] / I[j]
            x[j, 0] = (x[j, 0] + dt * v[j, 0]) % lx
            x[j, 1] = (x[j, 1] + dt * v[j, 1]) % ly
            x[j, 2] += dt * v[j, 2]
    return dmax


class DEM:
    """A soft-sphere DEM state on a CD system's beads and box (internal units, see module docstring)."""

    def __init__(self, sys: CDSystem, cfg: PrepareConfig, delta_g: float, zeta: float) -> None:
        b = sys.beads
        self.x, self.v, self.w, self.r = b.x.copy(), b.v.copy(), b.w.copy(), b.r.copy()
        self.m, self.I = b.mass, b.inertia
        self.lx, self.ly = sys.box.lx, sys.box.ly
        self.box = sys.box
        self.kn = 4.0 / 3.0 * math.pi / delta_g
        self.kt = 2.0 / 7.0 * self.kn
        self.zeta = zeta
        self.mu = cfg.mu
        self.interval = cfg.dt
        m_eff_min = float(self.m.min()) / 2.0
        t_c = math.pi * math.sqrt(m_eff_min / self.kn)
        self.nsub = max(1, math.ceil(self.interval / (t_c / (40.0 * max(1.0, zeta)))))
        self.dt = self.interval / self.nsub
        self.amp, self.omega = cfg.wall.amplitude, cfg.wall.omega
        self.t = 0.0
        self.pairs = np.zeros((0, 2), np.int64)
        self.xi_p = np.zeros((0, 3))
        self.xi_w = np.zeros((self.r.size, 3))
        self.steps = 0

    def _rebuild(self) -> None:
        new = pair_list(self.x, self.r, self.lx, self.ly, SKIN)
        n = self.r.size + 1
        xi = np.zeros((new.shape[0], 3))
        if self.pairs.shape[0] and new.shape[0]:
            ok = self.pairs[:, 0] * n + self.pairs[:, 1]
            nk = new[:, 0] * n + new[:, 1]
            pos = np.minimum(np.searchsorted(ok, nk), ok.size - 1)
            hit = ok[pos] == nk
            xi[hit] = self.xi_p[pos[hit]]
        self.pairs, self.xi_p = new, xi

    def interval_step(self, wall_on: bool) -> tuple[np.ndarray, np.ndarray, float]:
        """One CD-length interval; returns the pairs (i < j) that touched in it and the largest overlap."""
        self._rebuild()
        x0 = self.x.copy()
        touched = np.zeros(self.pairs.shape[0], np.bool_)
        dmax = dem_interval(self.x, self.v, self.w, self.r, self.m, self.I, self.lx, self.ly,
                            self.pairs[:, 0].copy(), self.pairs[:, 1].copy(), self.xi_p, self.xi_w, touched,
                            self.nsub, self.dt, self.t, self.amp, self.omega, wall_on, self.kn, self.kt,
                            self.zeta, self.mu, 1.0)
        self.t += self.nsub * self.dt
        self.steps += self.nsub
        d = self.x - x0
        d[:, 0] -= self.lx * np.round(d[:, 0] / self.lx)
        d[:, 1] -= self.ly * np.round(d[:, 1] / self.ly)
        moved = float(np.sqrt((d ** 2).sum(1)).max())
        if moved > SKIN / 2:
            raise RuntimeError(f"a bead moved {moved:.3g} R0 in one interval (> skin/2 = {SKIN / 2}); shorten it")
        tp = self.pairs[touched]
        return tp[:, 0].copy(), tp[:, 1].copy(), dmax

    def kinetic_energy_per_bead(self) -> float:
        """Translational kinetic energy per bead in m+ g R+ (``prepare.settle``'s measure)."""
        return 0.5 * float((self.m * (self.v ** 2).sum(1)).sum()) / (self.r.size * 4.0 / 3.0 * math.pi)

    def as_step(self) -> tuple[CDSystem, StepInfo]:
        """The state as a CD system and a StepInfo whose force-carrying contacts are the overlapping pairs."""
        pr = pair_list(self.x, self.r, self.lx, self.ly, 0.0)
        d = self.x[pr[:, 1]] - self.x[pr[:, 0]]
        d[:, 0] -= self.lx * np.round(d[:, 0] / self.lx)
        d[:, 1] -= self.ly * np.round(d[:, 1] / self.ly)
        dist = np.linalg.norm(d, axis=1)
        nrm = d / dist[:, None]
        gap = dist - self.r[pr[:, 0]] - self.r[pr[:, 1]]
        n1 = self.r.size + 1
        c = Contacts(pr[:, 0].copy(), pr[:, 1].copy(), nrm, gap, (pr[:, 0] + 1) * n1 + pr[:, 1])
        P = np.where((gap < 0.0)[:, None], nrm, 0.0)
        sys = CDSystem(Beads(self.x.copy(), self.v.copy(), self.w.copy(), self.r.copy()), self.box)
        return sys, StepInfo(c, P, 0, 0.0)


def run(cfg: PrepareConfig, sys0: CDSystem, info0, st0: dict, delta_g: float, zeta: float,
        settle_max_tg: float) -> dict:
    """Shake the poured CD bed ``sys0`` by DEM for cfg.cycles periods, then settle; the statistics."""
    t0 = time.process_time()
    dem = DEM(sys0, cfg, delta_g, zeta)
    liq = initial_liquid(info0, st0, dem.r, cfg)
    ov = []
    for _ in range(int(cfg.cycles) * cfg.steps_per_cycle):
        ti, tj, dmax = dem.interval_step(True)
        ov.append(dmax)
        liq.update(dem.x, dem.r, dem.lx, dem.ly, ti, tj)
    formed_shake, ruptured_shake = liq.formed, liq.ruptured
    t_shake = time.process_time() - t0
    settled = False
    k = 0
    while dem.t < cfg.cycles * 2 * math.pi / cfg.wall.omega + settle_max_tg:
        ti, tj, _ = dem.interval_step(False)
        liq.update(dem.x, dem.r, dem.lx, dem.ly, ti, tj)
        k += 1
        if k >= 20 and dem.kinetic_energy_per_bead() < cfg.settle_ke:
            settled = True
            break
    sys, info = dem.as_step()
    return {"n_formed_shake": formed_shake, "n_ruptured_shake": ruptured_shake,
            **final_statistics(sys, info, liq, cfg), "settled": settled,
            "overlap_max_shake": float(np.max(ov)), "overlap_final_max": float(max(0.0, -info.contacts.gap.min())),
            "dem_steps": dem.steps, "dem_dt_tg": dem.dt, "substeps_per_cd_step": dem.nsub,
            "cpu_shake_s": t_shake, "cpu_s": time.process_time() - t0}


def selftest() -> dict:
    """Single-bead checks against closed forms: the restitution of a drop on the wall, and a bead
    launched sliding (no spin) on the wall, which rolls without slipping at 5/7 of its speed
    (solid sphere, Coulomb friction) after a time 2 v0 / (7 mu g)."""
    cfg = PrepareConfig(n_beads=1, cycles=0, seed=1)
    out = {}
    for zeta in (0.59, 1.0, 2.0, 5.0):
        sys = CDSystem(Beads.at_rest(np.array([[5.0, 5.0, 1.05]]), np.ones(1)), type("B", (), {"lx": 10.0,
                                                                                              "ly": 10.0})())
        dem = DEM(sys, cfg, 1e-6, zeta)
        dem.nsub, dem.interval = 1, dem.dt   # sample every DEM step
        v_in, v_max = None, -math.inf
        for _ in range(1000000):
            vz = float(dem.v[0, 2])
            dem.interval_step(False)
            if v_in is None:
                if dem.x[0, 2] < 1.0:
                    v_in = vz   # the impact speed: the velocity of the step before contact
                continue
            vz = float(dem.v[0, 2])
            if vz > v_max:
                v_max = vz      # rising while pushed by the contact
            elif v_max > 0.0:
                break           # the contact force has ended: gravity alone slows the bead
        v_out = v_max
        out[f"restitution_zeta_{zeta:g}"] = -v_out / v_in
    sys = CDSystem(Beads.at_rest(np.array([[5.0, 5.0, 1.0 - 4.0 / 3.0 * math.pi * 1e-6]]), np.ones(1)),
                   type("B", (), {"lx": 10.0, "ly": 10.0})())
    dem = DEM(sys, cfg, 1e-6, 0.59)
    dem.v[0, 0] = 0.5
    for _ in range(int(2 * 0.5 / (7 * cfg.mu) / dem.interval) + 20):
        dem.interval_step(False)
    out["rolling_speed_over_v0"] = float(dem.v[0, 0]) / 0.5
    out["rolling_slip"] = float(dem.v[0, 0] - dem.w[0, 1] * 1.0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-beads", type=int, default=500)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--delta-g", type=float, nargs="+", default=[1e-5, 1e-6],
                    help="m+ g / k_n in R0 (overlap under one bead's weight)")
    ap.add_argument("--zeta", type=float, nargs="+", default=[0.59], help="damping ratio(s) of the contacts")
    ap.add_argument("--cycles", type=int, default=2)
    ap.add_argument("--gamma", type=float, default=3.0, help="wall acceleration (0: the bed at rest, a null test)")
    ap.add_argument("--spc", type=int, default=200, help="CD steps per cycle (the pour, and the liquid sampling)")
    ap.add_argument("--pour-tol", type=float, default=1e-4)
    ap.add_argument("--settle-max", type=float, default=40.0, help="longest settling [t_g]")
    ap.add_argument("--out", default="")
    ap.add_argument("--selftest", action="store_true", help="only the single-bead checks")
    a = ap.parse_args()
    if a.selftest:
        print(json.dumps(selftest()))
        return
    rows = []
    for seed in a.seeds:
        cfg = PrepareConfig(n_beads=a.n_beads, cycles=a.cycles, steps_per_cycle=a.spc, seed=seed, gamma=a.gamma)
        sys0, info0, st0, t_pour = pour(cfg, CDParams(dt=cfg.dt, mu=cfg.mu, tol=a.pour_tol, max_iter=20000))
        for zeta in a.zeta:
            for dg in a.delta_g:
                row = {"method": "dem", "n_beads": a.n_beads, "seed": seed, "delta_g": dg, "zeta": zeta,
                       "gamma": a.gamma,
                       "poured_packing_fraction": st0["packing_fraction"], "cpu_pour_s": t_pour}
                row.update(run(cfg, sys0, info0, st0, dg, zeta, a.settle_max))
                print(json.dumps(row), flush=True)
                rows.append(row)
                if a.out:
                    write_bytes_atomic(a.out, json.dumps(rows, indent=1).encode())


if __name__ == "__main__":
    main()
