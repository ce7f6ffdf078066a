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
from pendular.errors import DomainError, check_range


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


@jit
def _max_displacement_nb(x, x_ref, lx, ly):
    """Largest distance of a bead's displacement since x_ref from the mean displacement.

    Pair distances do not change under a common translation, so only the
    displacements relative to any common vector count (here the mean; the
    bed riding on the wall moves mostly as a whole). Minimum image in x, y.
    """
    n = x.shape[0]
    d = np.empty((n, 3))
    mx = 0.0
    my = 0.0
    mz = 0.0
    for a in range(n):
        dx = x[a, 0] - x_ref[a, 0]
        dy = x[a, 1] - x_ref[a, 1]
        d[a, 0] = dx - lx * np.round(dx / lx)
        d[a, 1] = dy - ly * np.round(dy / ly)
        d[a, 2] = x[a, 2] - x_ref[a, 2]
        mx += d[a, 0]
        my += d[a, 1]
        mz += d[a, 2]
    if n:
        mx /= n
        my /= n
        mz /= n
    d2max = 0.0
    for a in range(n):
        ex = d[a, 0] - mx
        ey = d[a, 1] - my
        ez = d[a, 2] - mz
        d2 = ex * ex + ey * ey + ez * ez
        if d2 > d2max:
            d2max = d2
    return np.sqrt(d2max)


@jit
def _select_nb(x, r, lx, ly, cutoff, z_wall, li, lj, ci, cj, cn, cg, slot):
    """Contacts with gap < cutoff among the listed pairs, after the wall contacts.

    Writes the same arrays, in the same order and with the same arithmetic, as
    detect_contacts (wall contacts by bead, then the pairs in key order, which
    the list already has); slot[k] is the list index of contact k (the bead
    index for wall contacts, the pair index + n for pairs). Returns m.
    """
    n = x.shape[0]
    m = 0
    for a in range(n):
        g = x[a, 2] - r[a] - z_wall
        if g < cutoff:
            ci[m] = -1
            cj[m] = a
            cn[m, 0] = 0.0
            cn[m, 1] = 0.0
            cn[m, 2] = 1.0
            cg[m] = g
            slot[m] = a
            m += 1
    for s in range(li.shape[0]):
        a = li[s]
        b = lj[s]
        dx = x[b, 0] - x[a, 0]
        dy = x[b, 1] - x[a, 1]
        dzz = x[b, 2] - x[a, 2]
        dx -= lx * np.round(dx / lx)
        dy -= ly * np.round(dy / ly)
        d2 = dx * dx + dy * dy + dzz * dzz
        lim = r[a] + r[b] + cutoff
        if d2 < lim * lim:
            d = np.sqrt(d2)
            ci[m] = a
            cj[m] = b
            cn[m, 0] = dx / d
            cn[m, 1] = dy / d
            cn[m, 2] = dzz / d
            cg[m] = d - r[a] - r[b]
            slot[m] = s + n
            m += 1
    return m


class VerletList:
    """Candidate pairs kept across steps: a cell-list search with a skin, redone when needed.

    The list holds every pair with gap < cutoff + skin at its build positions
    x_ref. A pair with gap < c now had gap < c + 2 d at the build, d the largest
    distance of a bead's displacement since from the mean displacement (a
    common translation changes no pair distance), so the list is complete for
    cutoff c as long as c + 2 d <= build cutoff; :meth:`contacts` rebuilds it
    otherwise (and when the bead count or the box changes). Selecting from the
    list gives exactly the contacts of :func:`detect_contacts` (same set, order
    and floating-point values).

    Warm starts live in the list: :meth:`contacts` returns, with the contacts,
    the impulses each had at the previous call (zero for contacts that were
    not candidates then); :meth:`store` records the new ones.
    """

    _MARGIN = 1e-9  # R0; covers the rounding of the distance bound

    def __init__(self, skin: float) -> None:
        check_range("Verlet skin", skin, 0.0, 10.0)
        self.skin = float(skin)
        self.builds = 0
        self._li = np.empty(0, np.int64)
        self._lj = np.empty(0, np.int64)
        self._x_ref: np.ndarray | None = None
        self._cut = -1.0
        self._n = -1
        self._box = (0.0, 0.0)
        self._P = np.empty((0, 3))  # per slot: n wall slots, then one per listed pair
        self._last = np.empty(0, np.int64)  # slots filled at the previous call
        self._cur = np.empty(0, np.int64)
        self._seed: tuple[np.ndarray, np.ndarray, int] | None = None

    def seed(self, keys: np.ndarray, P: np.ndarray, n: int) -> None:
        """Warm-start impulses P (m, 3) of contacts with sort keys ``keys`` from before this list existed."""
        self._seed = (np.asarray(keys, np.int64), np.asarray(P, float).reshape(-1, 3), int(n))

    def _build(self, x, r, lx, ly, cutoff):
        n = x.shape[0]
        r_max = float(r.max())
        # shrink the skin rather than fail where the box only just admits the cutoff itself
        room = 0.5 * min(lx, ly) - 2.0 * r_max - cutoff
        skin = min(self.skin, room) if room > 0 else 0.0
        cut = cutoff + skin
        c = detect_contacts(x, r, lx, ly, cut, -np.inf)  # no wall contacts at z_wall = -inf
        keep = c.i >= 0
        li, lj, lkey = c.i[keep], c.j[keep], c.key[keep]
        # the impulses of the previous call's contacts, by key
        if self._n == n:
            last = self._last
            keys = last.copy()  # wall slot = bead = key
            pair = last >= n
            keys[pair] = (self._li[last[pair] - n] + 1) * (n + 1) + self._lj[last[pair] - n]
            Pl = self._P[last]
        elif getattr(self, "_seed", None) is not None and self._seed[2] == n:
            keys, Pl = self._seed[0], self._seed[1]
        else:
            keys, Pl = np.empty(0, np.int64), np.empty((0, 3))
        self._seed = None
        newP = np.zeros((n + li.size, 3))
        wall = keys < n + 1  # key of a wall contact = its bead
        pk = keys[~wall]
        pos = np.searchsorted(lkey, pk)
        hit = pos < lkey.size
        hit[hit] = lkey[pos[hit]] == pk[hit]
        slots = np.concatenate([keys[wall], n + pos[hit]]).astype(np.int64)
        newP[slots] = np.concatenate([Pl[wall], Pl[~wall][hit]])
        self._last = slots
        self._li, self._lj, self._P = li, lj, newP
        self._x_ref = x.copy()
        self._cut = cut
        self._n = n
        self._box = (float(lx), float(ly))
        self.builds += 1

    def contacts(self, x: np.ndarray, r: np.ndarray, lx: float, ly: float, cutoff: float,
                 z_wall: float) -> tuple[Contacts, np.ndarray]:
        """Contacts with gap < cutoff (as :func:`detect_contacts`) and their warm-start impulses (m, 3)."""
        n = x.shape[0]
        check_box(lx, ly, float(r.max()) if n else 0.0, cutoff)
        if self._n != n or self._x_ref is None or self._box != (float(lx), float(ly)):
            self._build(x, r, lx, ly, cutoff)
        else:
            d = _max_displacement_nb(x, self._x_ref, float(lx), float(ly))
            if cutoff + 2.0 * d + self._MARGIN > self._cut:
                self._build(x, r, lx, ly, cutoff)
        cap = n + self._li.size
        ci = np.empty(cap, np.int64)
        cj = np.empty(cap, np.int64)
        cn = np.empty((cap, 3))
        cg = np.empty(cap)
        slot = np.empty(cap, np.int64)
        m = _select_nb(x, r, float(lx), float(ly), float(cutoff), float(z_wall), self._li, self._lj,
                       ci, cj, cn, cg, slot)
        ci, cj, cg, slot = ci[:m], cj[:m], cg[:m], slot[:m]
        cn = cn[:m]
        key = (ci + 1) * (n + 1) + cj
        P = self._P[slot]
        self._cur = slot
        return Contacts(ci, cj, cn, cg, key), P

    def store(self, P: np.ndarray) -> None:
        """Record the impulses of the contacts returned by the last :meth:`contacts` call."""
        self._P[self._last] = 0.0
        self._P[self._cur] = P
        self._last = self._cur
