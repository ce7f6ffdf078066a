"""Write a LIGGGHTS-style dump of a settled polydisperse bead bed (the test input liggghts_pour.dump).

    python tests/data/make_dump.py [OUT] [--n 2200] [--seed 1]

A stand-in for the output of a real soft-sphere DEM pour, with its statistics:
radii uniform in [0.8, 1.0] mm, SI metres, box periodic in x and y
('ITEM: BOX BOUNDS pp pp ff', centred on x = y = 0, floor at z = 0), beads
resting under gravity with small overlaps at every contact (linear springs;
median ~0.3 %, largest ~2 % of the smaller radius, growing with depth as in a
real pour), a few beads just outside the periodic bounds (as between two
re-neighbourings of a DEM run), and the usual extra columns (vx vy vz fx fy fz
omegax omegay omegaz). Deterministic from the seed; 6000 steps, 8-18 s.

How: a jittered loose lattice falls onto the floor by a small soft-sphere DEM
(Hertz contacts F = k delta^1.5 as LIGGGHTS' default, frictionless, normal
dashpots): see :func:`settle_bed`. The stiffness k sets the overlaps; Hertz
(not linear springs) gives the DEM ratio of largest to median overlap (~6).
Internal units: mm, bead mass r^3, g = 1.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

HERE = Path(__file__).resolve().parent
DEFAULT_OUT = HERE / "liggghts_pour.dump"

#: Hertz contact stiffness F = k delta^1.5 in internal units (mass r^3 [mm^3], g = 1, mm): sets the overlaps
K_SPRING = 27000.0
#: print progress every 250 steps
DEBUG = False
#: steps of the ramp from (8 g, k/17) to (g, k), and its air drag (heavy: no bouncing while the bed expands)
N_RAMP = 1500
RAMP_DRAG = 5.0


def _pairs(x, L, reach):
    pos = x.copy()
    pos[:, :2] = np.mod(pos[:, :2], L)
    pos[:, :2] = np.where(pos[:, :2] >= L, 0.0, pos[:, :2])
    lo = pos[:, 2].min()
    span = pos[:, 2].max() - lo
    box = np.array([L, L, 2 * (span + reach) + 1.0])
    pos[:, 2] = pos[:, 2] - lo + reach
    p = cKDTree(pos, boxsize=box).query_pairs(reach, output_type="ndarray")
    return p[:, 0].astype(np.int64), p[:, 1].astype(np.int64)


class _Bed:
    """Linear-spring frictionless spheres in an x-y periodic box on a floor, gravity -z (internal units)."""

    def __init__(self, x, r, L, skin=0.3):
        self.x, self.r, self.L, self.m = x, r, L, r ** 3
        self.skin, self.reach = skin, 2 * float(r.max()) + skin
        self._rebuild()

    def _rebuild(self):
        self.pairs = _pairs(self.x, self.L, self.reach)
        self.x_ref = self.x.copy()

    def forces(self, k, v=None, zeta=0.0, g=1.0):
        """Net forces (n, 3) (springs, floor, gravity, and normal dashpots if v is given); the contacts."""
        d = self.x - self.x_ref
        d[:, :2] -= self.L * np.round(d[:, :2] / self.L)
        if float((d * d).sum(1).max()) > (self.skin / 2) ** 2:
            self._rebuild()
        a, b = self.pairs
        x, r, m, L = self.x, self.r, self.m, self.L
        d = x[b] - x[a]
        d[:, :2] -= L * np.round(d[:, :2] / L)
        dist = np.sqrt(np.einsum("ij,ij->i", d, d))
        ov = r[a] + r[b] - dist
        sel = ov > 0
        a, b, d, dist, ov = a[sel], b[sel], d[sel], dist[sel], ov[sel]
        nrm = d / dist[:, None]
        # Hertz: F = k delta^1.5 (as LIGGGHTS' default model); dashpots on the tangent stiffness 1.5 k delta^0.5
        sq = np.sqrt(ov)
        fn = k * ov * sq
        wall = r - x[:, 2]
        sw = np.sqrt(np.maximum(wall, 0.0))
        fw = k * np.maximum(wall, 0.0) * sw
        if v is not None and zeta > 0:
            meff = m[a] * m[b] / (m[a] + m[b])
            vn = np.einsum("ij,ij->i", v[b] - v[a], nrm)
            fn = fn - 2 * zeta * np.sqrt(1.5 * k * sq * meff) * vn
            fw = fw - 2 * zeta * np.sqrt(1.5 * k * sw * m) * v[:, 2]
        f = fn[:, None] * nrm          # pushes b away from a
        n = x.shape[0]
        F = np.zeros_like(x)
        for c in range(3):
            F[:, c] = np.bincount(b, f[:, c], minlength=n) - np.bincount(a, f[:, c], minlength=n)
        F[:, 2] += fw - g * m
        return F, (a, b, ov)


def settle_bed(n: int = 2200, seed: int = 1, *, L: float = 20.0, k: float = K_SPRING, rmin: float = 0.8,
               rmax: float = 1.0, tol: float = 0.02, max_steps: int = 6000):
    """Centres (n, 3) [mm], radii (n,) [mm], net forces (n, 3) [internal], contacts, steps of a settled bed.

    Box L x L mm periodic in x, y, floor z = 0; soft-sphere DEM (Hertz springs
    F = k delta^1.5, frictionless, normal dashpots, air drag). To be quick the
    pour runs with 8 g and springs k/17 (overlaps ~27 x the final ones), then
    gravity and stiffness are ramped (log-linearly, heavily damped) to g and k,
    and the bed is damped until the largest net force on a bead is below ``tol``
    x its weight or ``max_steps`` is reached (the default stops at max_steps: the
    bed is then at rest to a few weights per bead, which leaves the overlap
    statistics settled).
    """
    rng = np.random.default_rng(seed)
    r = rng.uniform(rmin, rmax, n)
    r[np.argmax(r)] = rmax          # R+ exactly: the largest radius is the length unit R0
    g = 2.0 * rmax + 0.05
    per_side = int(L // g)
    ii = np.arange(n)
    x = np.stack([(ii % per_side + 0.5) * (L / per_side), ((ii // per_side) % per_side + 0.5) * (L / per_side),
                  (ii // per_side ** 2) * g + rmax + 0.05], axis=1)
    x[:, :2] += rng.uniform(-0.4, 0.4, (n, 2)) * (L / per_side - 2 * rmax)
    x[:, 2] += rng.uniform(0, 0.02, n)
    x = x[rng.permutation(n)]
    bed = _Bed(x, r, L)
    m = bed.m[:, None]
    mmin = float(bed.m.min())
    v = np.zeros_like(x)
    g1, k1 = 8.0, k / 17.0          # overlaps (g/k)^(2/3): ~27 x the final ones during the pour

    def dt_for(kk, delta):          # 0.15 / omega of the stiffest contact (delta the largest overlap)
        return 0.15 * np.sqrt(mmin / (1.5 * kk * np.sqrt(delta)))

    t_fall = np.sqrt(2 * float(x[:, 2].max()) / g1)
    dt1 = dt_for(k1, 0.12)
    n_pour = int(2.0 * t_fall / dt1)
    n_ramp = N_RAMP
    steps = 0
    for steps in range(1, max_steps + 1):
        if steps <= n_pour:
            gg, kk, drag, dt = g1, k1, 0.5, dt1
        elif steps <= n_pour + n_ramp:       # log-linear: the overlaps shrink at a steady rate
            s_ = (steps - n_pour) / n_ramp
            gg, kk, drag = g1 ** (1 - s_), k1 ** (1 - s_) * k ** s_, RAMP_DRAG
            dt = dt_for(kk, 0.12 * (gg * k / kk) ** (2 / 3) / (g1 * k / k1) ** (2 / 3) + 0.02)
        else:
            gg, kk, drag = 1.0, k, 1.0
        F, contacts = bed.forces(kk, v, zeta=0.7, g=gg)
        if DEBUG and steps % 250 == 0:
            print(f"step {steps}: g = {gg:.3g}, k = {kk:.4g}, dt = {dt:.3g}, contacts = {contacts[0].size}, "
                  f"top = {float(bed.x[:, 2].max()):.3f} mm")
        if steps > n_pour + n_ramp and steps % 25 == 0:
            Fs, contacts = bed.forces(k)
            fmax = float((np.sqrt((Fs * Fs).sum(1)) / bed.m).max())
            if fmax < tol:
                F = Fs
                break
        v += dt * (F / m - drag * v)
        bed.x += dt * v
    x = bed.x
    x[:, :2] = np.mod(x[:, :2], L)
    return x, r, F, contacts, steps


def write_dump(out: str | Path = DEFAULT_OUT, n: int = 2200, seed: int = 1, *, max_steps: int = 6000) -> dict:
    """Write the dump; returns its statistics (n, steps, overlaps, coordination, wall seconds).

    The defaults give the committed tests/data/liggghts_pour.dump (fewer ``max_steps``: an unsettled
    bed, for quick tests of the writer only).
    """
    t0 = time.perf_counter()
    L = 20.0
    x, r, F, (a, b, ov), steps = settle_bed(n, seed, L=L, max_steps=max_steps)
    rng = np.random.default_rng(seed + 1000)
    rel = ov / np.minimum(r[a], r[b])
    # SI: metres, a glass-like density for forces (N) from the internal weights (m = r^3 [mm^3], g = 1)
    rho, g_si = 2500.0, 9.81
    mass_kg = rho * 4.0 / 3.0 * np.pi * (r * 1e-3) ** 3
    F_si = F / (r ** 3)[:, None] * (mass_kg * g_si)[:, None]
    lo = -L / 2
    X = x.copy()
    X[:, :2] += lo
    # a few beads stand just outside the periodic bounds (moved since the last re-neighbouring)
    for c in range(2):
        near = X[:, c] < lo + 0.05
        X[near, c] += L
    ids = rng.permutation(n) + 1      # DEM ids are 1-based and the processors write them unsorted
    order = np.argsort(rng.random(n))
    v = rng.normal(0, 2e-6, (n, 3))
    om = rng.normal(0, 1e-3, (n, 3))
    lines = ["ITEM: TIMESTEP", "400000", "ITEM: NUMBER OF ATOMS", str(n), "ITEM: BOX BOUNDS pp pp ff",
             f"{lo * 1e-3:.6e} {-lo * 1e-3:.6e}", f"{lo * 1e-3:.6e} {-lo * 1e-3:.6e}", f"{0.0:.6e} {0.06:.6e}",
             "ITEM: ATOMS id type x y z vx vy vz fx fy fz omegax omegay omegaz radius"]
    for i in order:
        p = X[i] * 1e-3
        lines.append(f"{ids[i]} 1 {p[0]:.9g} {p[1]:.9g} {p[2]:.9g} {v[i, 0]:.4g} {v[i, 1]:.4g} {v[i, 2]:.4g} "
                     f"{F_si[i, 0]:.4g} {F_si[i, 1]:.4g} {F_si[i, 2]:.4g} {om[i, 0]:.4g} {om[i, 1]:.4g} "
                     f"{om[i, 2]:.4g} {r[i] * 1e-3:.9g}")
    Path(out).write_text("\n".join(lines) + "\n")
    z = np.bincount(a, minlength=n) + np.bincount(b, minlength=n)
    return {"n": n, "steps": steps, "n_contacts": int(a.size), "median_overlap": float(np.median(rel)),
            "max_overlap": float(rel.max()), "mean_contacts_per_bead": float(z.mean()),
            "rattlers": int((z == 0).sum()), "bed_height_mm": float((x[:, 2] + r).max()),
            "wall_s": time.perf_counter() - t0}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default=str(DEFAULT_OUT))
    ap.add_argument("--n", type=int, default=2200)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    print(write_dump(args.out, args.n, args.seed))
