"""Events of the engine: bridges that rupture (and, with moving beads, form).

The liquid rule at rupture is the paper's (set-up A): the volume of the
ruptured bridge is split equally between its two beads; each half is shared
equally by the bridges that remain on that bead, or kept as a film by a bead
without bridges. It is written once, here (:meth:`Liquid.rupture`), and used by
the engine before a run (bridges beyond the rupture gap of their volume) and
during it (bridges that drain to their rupture gap). The total liquid, bridges
plus films, is conserved to round-off.

Lengths R0, volumes R0^3, angles radians.
"""

from __future__ import annotations

import math

import numpy as np

from pendular.errors import DomainError

__all__ = ["Liquid", "rupture_gaps", "RUPTURE_CRITERIA", "FOLD_RATIO", "AT_RUPTURE"]

#: How a static run decides that a bridge ruptures (config ``events.rupture``).
#: "exact": at the Young-Laplace rupture gap S*(V, theta) of the bridge table (where the stable
#: bridge ceases to exist); "willett": at Willett's S* = xi (1 + theta/2) (V/xi^3)^(1/3), the
#: paper's rule, or at the exact gap where that comes first (no bridge exists beyond it).
RUPTURE_CRITERIA = ("exact", "willett")

#: Bridges within this fraction of their exact rupture gap rupture together with the one that
#: stopped the integrator: at the fold dP/dV diverges and the steps would crawl to each in turn.
FOLD_RATIO = 0.999

#: A bridge that stops the integrator counts as at its rupture gap above this S/S*.
AT_RUPTURE = 0.98


def rupture_gaps(table, V: np.ndarray, xi: np.ndarray, theta: np.ndarray, criterion: str = "exact") -> np.ndarray:
    """Rupture gap [R0] of each bridge (Derjaguin-scaled); inf where V/xi^3 lies above the table.

    V, xi, theta : (k,) volumes [R0^3], Derjaguin factors, contact angles [rad].
    criterion : "exact" or "willett" (the smaller of Willett's and the exact gap).
    """
    from pendular.bridge.scaling import willett_gap
    from pendular.bridge.tables import rupture_gap

    V = np.asarray(V, dtype=np.float64)
    xi = np.broadcast_to(np.asarray(xi, dtype=np.float64), V.shape)
    th = np.broadcast_to(np.asarray(theta, dtype=np.float64), V.shape).copy()
    out = np.full(V.shape, np.inf)
    inside = V / xi ** 3 <= math.exp(table.x_max)
    if inside.any():
        out[inside] = xi[inside] * rupture_gap(table, V[inside] / xi[inside] ** 3, th[inside])
    if criterion == "willett":
        out = np.minimum(out, willett_gap(V, th, xi))
    elif criterion != "exact":
        raise DomainError(f"rupture criterion {criterion!r} is not one of {', '.join(RUPTURE_CRITERIA)}")
    return out


class Liquid:
    """Which bridges exist and where the rest of the liquid is held (films on beads).

    ends : a callable returning (bead_a, bead_b), the beads of every bridge the run
        started with; it is called only at the first rupture (a lattice run never builds
        its explicit incidence). n_bridges, n_beads; films : (n_beads,) initial film
        volumes [R0^3] (default none).
    ``alive`` (n,) bool marks existing bridges (None while all exist); ``film`` (n_beads,).
    """

    def __init__(self, ends, n_bridges: int, n_beads: int, films=None):
        if isinstance(ends, tuple):
            pair = ends
            ends = lambda: pair  # noqa: E731 - a fixed incidence
        self._ends = ends
        self.n_bridges = int(n_bridges)
        self.n_beads = int(n_beads)
        self.alive: np.ndarray | None = None
        if films is None:
            self.film = np.zeros(self.n_beads)
        else:
            f = np.array(films, dtype=np.float64).ravel()
            if f.size != self.n_beads or not np.all(np.isfinite(f)) or (f.size and f.min() < 0):
                raise DomainError(f"films must be {self.n_beads} finite volumes >= 0 R0^3 (one per bead)")
            self.film = f
        self._csr = None

    @property
    def all_alive(self) -> bool:
        return self.alive is None

    @property
    def n_alive(self) -> int:
        return self.n_bridges if self.alive is None else int(self.alive.sum())

    @property
    def ids(self) -> np.ndarray:
        """Indices of the existing bridges (into the original bridges), ascending."""
        return np.arange(self.n_bridges) if self.alive is None else np.flatnonzero(self.alive)

    def ends(self) -> tuple[np.ndarray, np.ndarray]:
        """(bead_a, bead_b) of every original bridge, int64."""
        a, b = self._ends()
        return np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)

    def film_total(self) -> float:
        return float(self.film.sum())

    def _incidence(self):
        if self._csr is None:   # bead -> bridges over both ends, built once; dead ones skipped at use
            a, b = self.ends()
            inc = np.concatenate([a, b])
            order = np.argsort(inc, kind="stable")
            members = np.concatenate([np.arange(a.size), np.arange(a.size)])[order]
            self._csr = (a, b, members, np.searchsorted(inc[order], np.arange(self.n_beads + 1)))
        return self._csr

    def rupture(self, bridges, V: np.ndarray) -> np.ndarray:
        """Rupture ``bridges`` (original indices, in this order) with the paper's liquid rule.

        V : (n,) volumes of all original bridges [R0^3], updated in place (the ruptured
        ones become 0). Returns the existing bridges that received liquid (sorted).
        """
        a, b, members, ptr = self._incidence()
        if self.alive is None:
            self.alive = np.ones(self.n_bridges, bool)
        alive = self.alive
        got: list[int] = []
        for q in bridges:
            q = int(q)
            if not alive[q]:
                continue
            alive[q] = False
            half = 0.5 * V[q]
            V[q] = 0.0
            for bead in (a[q], b[q]):
                mem = members[ptr[bead]:ptr[bead + 1]]
                on = mem[alive[mem]]
                if on.size == 0:
                    self.film[bead] += half
                else:
                    V[on] += half / on.size
                    got.extend(on.tolist())
        rec = np.unique(np.asarray(got, dtype=np.int64))
        return rec[alive[rec]]

    def to_dict(self) -> dict:
        alive = np.ones(self.n_bridges, bool) if self.alive is None else self.alive
        return {"alive": alive.copy(), "film": self.film.copy()}

    def restore(self, d: dict) -> None:
        alive = np.asarray(d["alive"], dtype=bool)
        film = np.asarray(d["film"], dtype=np.float64)
        if alive.shape != (self.n_bridges,) or film.shape != self.film.shape:
            raise DomainError(f"checkpoint has {alive.size} bridges and {film.size} beads; the network "
                              f"has {self.n_bridges} and {self.film.size}")
        self.alive = None if alive.all() else alive.copy()
        self.film = film.copy()
