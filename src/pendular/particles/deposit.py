"""Random polydisperse radii and a loose random deposit without overlaps."""

from __future__ import annotations

import math

import numpy as np

from pendular.errors import DomainError, check_range


def random_radii(n: int, r_pol: float, rng: np.random.Generator) -> np.ndarray:
    """(n,) radii uniform in [r_pol, 1] (units of R+ = R0), r_pol = R-/R+ in (0, 1]."""
    check_range("n_beads", n, 1, 10**8)
    check_range("r_pol", r_pol, 0.0, 1.0, lo_open=True)
    return rng.uniform(r_pol, 1.0, size=int(n)) if r_pol < 1.0 else np.ones(int(n))


def random_deposit(r: np.ndarray, lx: float, ly: float, rng: np.random.Generator, *,
                   solid_fraction: float = 0.2, z_min: float = 0.0, max_tries: int = 1000) -> np.ndarray:
    """(n, 3) centres of a loose random sequential deposit in [0, lx) x [0, ly) x [z_min, ...).

    Beads are placed one by one (largest first) at uniform random positions in a
    column whose height gives the requested mean solid fraction, rejecting
    overlaps (periodic in x, y); the wall z = z_min is not crossed. Raises
    DomainError if a bead cannot be placed in ``max_tries`` attempts.
    """
    check_range("solid_fraction", solid_fraction, 0.0, 0.3, lo_open=True)
    n = r.size
    rmax = float(r.max())
    if min(lx, ly) < 2 * rmax:
        raise DomainError(f"box {lx!r} x {ly!r} R0 is smaller than a bead (diameter {2 * rmax:g} R0)")
    height = float((4.0 / 3.0 * math.pi * r ** 3).sum() / (solid_fraction * lx * ly)) + 2 * rmax
    order = np.argsort(-r, kind="stable")
    x = np.empty((n, 3))
    placed = 0
    # a coarse grid of placed beads keeps each overlap test local
    cs = 2 * rmax
    ncx, ncy = max(1, int(lx // cs)), max(1, int(ly // cs))
    grid: dict[tuple[int, int, int], list[int]] = {}
    for a in order:
        ra = r[a]
        for _ in range(max_tries):
            p = np.array([rng.uniform(0, lx), rng.uniform(0, ly), rng.uniform(z_min + ra, z_min + height - ra)])
            gx, gy, gz = int(p[0] / lx * ncx) % ncx, int(p[1] / ly * ncy) % ncy, int((p[2] - z_min) // cs)
            ok = True
            for ox in (-1, 0, 1):
                for oy in (-1, 0, 1):
                    for oz in (-1, 0, 1):
                        for bidx in grid.get(((gx + ox) % ncx, (gy + oy) % ncy, gz + oz), ()):
                            d = x[bidx] - p
                            d[0] -= lx * round(d[0] / lx)
                            d[1] -= ly * round(d[1] / ly)
                            if d @ d < (ra + r[bidx]) ** 2:
                                ok = False
                                break
                        if not ok:
                            break
                    if not ok:
                        break
                if not ok:
                    break
            if ok:
                x[a] = p
                grid.setdefault((gx, gy, gz), []).append(a)
                placed += 1
                break
        else:
            raise DomainError(f"could not place bead {a} (radius {ra:g}) without overlap in {max_tries} "
                              f"tries; lower solid_fraction = {solid_fraction!r}")
    return x
