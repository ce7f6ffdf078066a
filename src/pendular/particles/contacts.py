"""Contact detection for spheres: cell lists, periodic in x and y, open in z, plus a bottom wall.

Contacts are candidate pairs whose surface gap is below an alert distance; the
Gauss-Seidel solver decides which of them actually carry an impulse. Pair
contacts are returned with ``i < j``, the normal ``n`` pointing from bead ``i``
to bead ``j`` (minimum image) and the gap ``S = |x_j - x_i| - r_i - r_j``
(lengths in R0). Wall contacts use ``i = -1`` (the wall), ``n = +z`` and the
gap ``z_j - r_j - z_wall``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from pendular._jit import jit
from pendular.errors import DomainError


class Contacts(NamedTuple):
    """Candidate contacts of one time step (m contacts).

    i, j: (m,) int64 bead indices, i = -1 for the bottom wall; normal: (m, 3)
    unit vectors from i to j; gap: (m,) surface gaps in R0 (negative = overlap);
    key: (m,) int64 sort key (i + 1) * (n + 1) + j, ascending.
    """

    i: np.ndarray
    j: np.ndarray
    normal: np.ndarray
    gap: np.ndarray
    key: np.ndarray


@jit
def _pairs_cells_nb(x, r, lx, ly, cutoff, ncx, ncy, z0, ncz, csize_x, csize_y, csize_z,
                    out_i, out_j, out_n, out_g):
    """Cell-list pair search; returns the number of pairs found (> capacity = overflow)."""
    n = x.shape[0]
    ncell = ncx * ncy * ncz
    head = np.full(ncell, -1, np.int64)
    nxt = np.full(n, -1, np.int64)
    cx = np.empty(n, np.int64)
    cy = np.empty(n, np.int64)
    cz = np.empty(n, np.int64)
    for a in range(n):
        ix = int(np.floor(x[a, 0] / csize_x)) % ncx
        iy = int(np.floor(x[a, 1] / csize_y)) % ncy
        iz = int(np.floor((x[a, 2] - z0) / csize_z))
        if iz < 0:
            iz = 0
        if iz >= ncz:
            iz = ncz - 1
        cx[a] = ix
        cy[a] = iy
        cz[a] = iz
        c = (iz * ncy + iy) * ncx + ix
        nxt[a] = head[c]
        head[c] = a
    # with fewer than 3 cells along a periodic axis the offsets -1 and +1 reach
    # the same cell; visiting it twice would duplicate pairs
    if ncx >= 3:
        offx = np.array([-1, 0, 1])
    elif ncx == 2:
        offx = np.array([0, 1])
    else:
        offx = np.array([0])
    if ncy >= 3:
        offy = np.array([-1, 0, 1])
    elif ncy == 2:
        offy = np.array([0, 1])
    else:
        offy = np.array([0])
    cap = out_i.shape[0]
    m = 0
    for a in range(n):
        for dz in range(-1, 2):
            kz = cz[a] + dz
            if kz < 0 or kz >= ncz:
                continue
            for ox in offx:
                kx = (cx[a] + ox) % ncx
                for oy in offy:
                    ky = (cy[a] + oy) % ncy
                    b = head[(kz * ncy + ky) * ncx + kx]
                    while b >= 0:
                        if b > a:
                            dx = x[b, 0] - x[a, 0]
                            dy = x[b, 1] - x[a, 1]
                            dzz = x[b, 2] - x[a, 2]
                            dx -= lx * np.round(dx / lx)
                            dy -= ly * np.round(dy / ly)
                            d2 = dx * dx + dy * dy + dzz * dzz
                            lim = r[a] + r[b] + cutoff
                            if d2 < lim * lim:
                                if m < cap:
                                    d = np.sqrt(d2)
                                    out_i[m] = a
                                    out_j[m] = b
                                    out_n[m, 0] = dx / d
                                    out_n[m, 1] = dy / d
                                    out_n[m, 2] = dzz / d
                                    out_g[m] = d - r[a] - r[b]
                                m += 1
                        b = nxt[b]
    return m


def _pairs_numpy(x, r, lx, ly, cutoff):
    """Brute-force O(n^2) twin of the cell-list search (for tests)."""
    n = x.shape[0]
    ii, jj = np.triu_indices(n, 1)
    d = x[jj] - x[ii]
    d[:, 0] -= lx * np.round(d[:, 0] / lx)
    d[:, 1] -= ly * np.round(d[:, 1] / ly)
    dist = np.linalg.norm(d, axis=1)
    sel = dist < r[ii] + r[jj] + cutoff
    dist = dist[sel]
    return ii[sel], jj[sel], d[sel] / dist[:, None], dist - r[ii[sel]] - r[jj[sel]]


def check_box(lx: float, ly: float, r_max: float, cutoff: float) -> None:
    """Raise DomainError if the periodic box is too small for the minimum-image convention."""
    need = 2.0 * (2.0 * r_max + cutoff)
    for name, val in (("box lx", lx), ("box ly", ly)):
        if not (val >= need):
            raise DomainError(
                f"{name} = {val!r} R0 is too small: periodic contact detection needs at least "
                f"2 (2 r_max + alert) = {need:g} R0 (r_max = {r_max:g}, alert = {cutoff:g}; the alert distance "
                f"grows with the distance a bead moves in one step): widen the box (box_xy) or take smaller "
                f"steps (steps_per_cycle)")


def detect_contacts(x: np.ndarray, r: np.ndarray, lx: float, ly: float, cutoff: float,
                    z_wall: float, *, method: str = "cells") -> Contacts:
    """All pairs and wall contacts with gap < cutoff.

    x: (n, 3) centres in R0 with x, y wrapped into [0, lx) x [0, ly); r: (n,) radii;
    cutoff: alert distance in R0 (>= 0); z_wall: wall height in R0.
    ``method`` "cells" uses the numba cell list, "numpy" the brute-force twin.
    """
    n = x.shape[0]
    r_max = float(r.max()) if n else 0.0
    check_box(lx, ly, r_max, cutoff)
    if method == "numpy":
        pi, pj, pn, pg = _pairs_numpy(x, r, lx, ly, cutoff)
    elif method == "cells":
        csize = 2.0 * r_max + cutoff
        ncx = max(1, int(lx // csize))
        ncy = max(1, int(ly // csize))
        z0 = float(x[:, 2].min())
        ncz = max(1, int((float(x[:, 2].max()) - z0) // csize) + 1)
        cap = max(16, 8 * n)
        while True:
            pi = np.empty(cap, np.int64)
            pj = np.empty(cap, np.int64)
            pn = np.empty((cap, 3))
            pg = np.empty(cap)
            m = _pairs_cells_nb(x, r, float(lx), float(ly), float(cutoff), ncx, ncy, z0, ncz,
                                lx / ncx, ly / ncy, csize, pi, pj, pn, pg)
            if m <= cap:
                break
            cap = 2 * m  # overflow: never truncate silently, grow and redo
        pi, pj, pn, pg = pi[:m], pj[:m], pn[:m], pg[:m]
    else:
        raise DomainError(f"contact detection method = {method!r} is not one of 'cells', 'numpy'")
    wg = x[:, 2] - r - z_wall
    wsel = np.nonzero(wg < cutoff)[0]
    wi = np.full(wsel.size, -1, np.int64)
    wn = np.zeros((wsel.size, 3))
    wn[:, 2] = 1.0
    ci = np.concatenate([wi, pi])
    cj = np.concatenate([wsel.astype(np.int64), pj])
    cn = np.concatenate([wn, pn])
    cg = np.concatenate([wg[wsel], pg])
    key = (ci + 1) * (n + 1) + cj
    order = np.argsort(key, kind="stable")
    return Contacts(ci[order], cj[order], np.ascontiguousarray(cn[order]), cg[order], key[order])
