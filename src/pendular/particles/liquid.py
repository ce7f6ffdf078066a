"""Liquid bookkeeping during agitation: bridge formation and rupture, films, exact conservation.

Model (paper, set-up A; SPEC section 5). Liquid moves only through events:

* Formation: when two beads a, b touch (their contact carries a normal
  impulse) and have no bridge, a bridge forms with theta = theta_a. It takes
  the films held on a and b (liquid of beads that had no bridge) and, if
  these hold less than the minimum volume v_new xi^3, the rest from the
  bridges on a and b, each giving the same fraction of its volume (so the
  donors keep their volume ratios; no donor gives more than half).
  If a, b and their bridges hold no liquid at all, no bridge forms.
* Rupture: when the gap exceeds S*(V) = xi S0*(V/xi^3, theta_a) with Willett's
  S0* = (1 + theta/2) V^(1/3) (Willett et al., Langmuir 16, 9396 (2000); theta
  in radians; note xi cancels for this formula; computed by
  :func:`pendular.bridge.scaling.willett_gap_nb`), V is split equally between
  the two beads and each half is shared equally by the remaining bridges on
  that bead; a bead with no other bridge keeps its half as a film.

The wall is dry: wall contacts form no bridges.

Formation volume: the paper fixes only that a new bridge is "small" and gets the
"required, minimum fluid volume" from its neighbours; the number is ours. v_new (R0^3,
default 1e-3) is scaled by xi^3 (the Derjaguin scaling of the volume with the contact
radius Rc = xi R0). It is the liquid of the films of two beads where their surfaces meet
at contact. Right after shaking the beads are covered by a thick film (paper, introduction;
Kohonen et al. 2004) of thickness h = liquid per bead / bead area; at W = 0.02, r_pol = 0.8
and packing fraction 0.63 that is h = 0.0095 R0 (liquid 0.097 R0^3 per bead on 10.2 R0^2).
Two spheres at contact are within 2h of each other for rho^2 <= 2 h xi (gap rho^2 / xi),
where the two films hold 4 pi h^2 xi and the gap itself holds 2 pi h^2 xi: 0.5e-3 to
1.0e-3 R0^3 at xi = 0.9, i.e. v_new = 0.7e-3 to 1.4e-3; v_new = 1e-3 is the middle. h grows
with W, so v_new scales as W^2 for other liquid contents (not done automatically). See
experiments/setup_a_initial/README.md for what the distribution depends on (v_new = 1e-4
leaves ~25 % of the bridges below a tenth of the mean; 3e-3 gives KS distance 0.09 to the
exponential on 400 beads, but has no physical argument here). :func:`film_thickness` and
:func:`film_formation_volume` give the numbers.

Lengths R0, volumes R0^3, angles radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pendular._jit import jit
from pendular.bridge.scaling import willett_gap, willett_gap_nb  # noqa: F401 (willett_gap_nb re-exported)
from pendular.errors import DomainError, check_range


def film_thickness(W: float, packing_fraction: float, r_pol: float) -> float:
    """Thickness h [R0] of a uniform film holding all the liquid on beads with radii uniform in
    [r_pol, 1]: h = liquid per bead / bead area = W <r^3> / (3 phi <r^2>) (W = liquid / sample
    volume, sample volume = bead volume / phi)."""
    check_range("W", W, 0.0, 0.3, lo_open=True, hi_open=True)
    check_range("packing_fraction", packing_fraction, 0.0, 1.0, lo_open=True)
    check_range("r_pol", r_pol, 0.0, 1.0, lo_open=True)
    if r_pol == 1.0:
        r3 = r2 = 1.0
    else:   # moments of the uniform distribution on [r_pol, 1]
        r3 = (1.0 - r_pol ** 4) / (4.0 * (1.0 - r_pol))
        r2 = (1.0 - r_pol ** 3) / (3.0 * (1.0 - r_pol))
    return W * r3 / (3.0 * packing_fraction * r2)


def film_formation_volume(h: float, xi: float) -> tuple[float, float]:
    """The liquid a new contact collects from two films of thickness h [R0] (module docstring):
    (2 pi h^2 xi, 4 pi h^2 xi) [R0^3], the gap volume and the film volume where the surfaces
    are within 2 h of each other (gap rho^2 / xi at distance rho from the contact axis)."""
    check_range("h", h, 0.0, 1.0, lo_open=True, unit="R0")
    check_range("xi", xi, 0.0, 1.0, lo_open=True)
    return 2.0 * math.pi * h * h * xi, 4.0 * math.pi * h * h * xi


#: Rupture share rules of :class:`Liquid` (see :func:`liquid_events_nb`).
SPLITS = ("bead", "bridge")


@jit
def _xi(r, a, b):
    return 2.0 * r[a] * r[b] / (r[a] + r[b])


@jit
def liquid_events_nb(x, r, lx, ly, bi, bj, bV, nb, film, new_i, new_j, theta_a, v_new, per_bridge=False):
    """Apply ruptures then formations in place; returns (nb, n_formed, n_ruptured).

    x: (n, 3) centres; r: (n,); bi, bj, bV: bridge arrays with capacity >= nb +
    len(new_i), the first nb used (bi < bj); film: (n,) bead films; new_i, new_j:
    touching pairs (i < j) without a bridge; per_bridge: the ruptured volume goes in equal
    shares to every bridge on the two beads (else half to each bead, shared by its bridges).
    """
    n_rupt = 0
    k = 0
    while k < nb:
        a = bi[k]
        b = bj[k]
        dx = x[b, 0] - x[a, 0]
        dy = x[b, 1] - x[a, 1]
        dz = x[b, 2] - x[a, 2]
        dx -= lx * np.round(dx / lx)
        dy -= ly * np.round(dy / ly)
        gap = np.sqrt(dx * dx + dy * dy + dz * dz) - r[a] - r[b]
        V = bV[k]
        if gap <= willett_gap_nb(V, theta_a, _xi(r, a, b)):
            k += 1
            continue
        n_rupt += 1
        nb -= 1
        bi[k] = bi[nb]
        bj[k] = bj[nb]
        bV[k] = bV[nb]
        if per_bridge:
            # V in equal shares to every bridge on a or b; films only if neither has one
            cnt = 0
            for q in range(nb):
                if bi[q] == a or bj[q] == a or bi[q] == b or bj[q] == b:
                    cnt += 1
            if cnt == 0:
                film[a] += 0.5 * V
                film[b] += 0.5 * V
            else:
                share = V / cnt
                for q in range(nb):
                    if bi[q] == a or bj[q] == a or bi[q] == b or bj[q] == b:
                        bV[q] += share
        else:
            half = 0.5 * V
            for bead in (a, b):
                cnt = 0
                for q in range(nb):
                    if bi[q] == bead or bj[q] == bead:
                        cnt += 1
                if cnt == 0:
                    film[bead] += half
                else:
                    share = half / cnt
                    for q in range(nb):
                        if bi[q] == bead or bj[q] == bead:
                            bV[q] += share
    n_form = 0
    for e in range(new_i.shape[0]):
        a = new_i[e]
        b = new_j[e]
        xi = _xi(r, a, b)
        pool = film[a] + film[b]
        need = v_new * xi ** 3 - pool
        taken = 0.0
        if need > 0.0:
            avail = 0.0
            for q in range(nb):
                if bi[q] == a or bj[q] == a or bi[q] == b or bj[q] == b:
                    avail += bV[q]
            if avail > 0.0:
                frac = min(need, 0.5 * avail) / avail
                for q in range(nb):
                    if bi[q] == a or bj[q] == a or bi[q] == b or bj[q] == b:
                        old = bV[q]
                        bV[q] = old - frac * old
                        taken += old - bV[q]  # what the donor actually lost, so the sum is exact
        Vn = pool + taken
        if Vn <= 0.0:
            continue
        film[a] = 0.0
        film[b] = 0.0
        bi[nb] = a
        bj[nb] = b
        bV[nb] = Vn
        nb += 1
        n_form += 1
    return nb, n_form, n_rupt


def liquid_events_numpy(x, r, lx, ly, bi, bj, bV, nb, film, new_i, new_j, theta_a, v_new, per_bridge=False):
    """Plain-Python twin of :func:`liquid_events_nb` (same arguments, same in-place semantics)."""
    n_rupt = 0
    k = 0
    while k < nb:
        a, b = bi[k], bj[k]
        d = x[b] - x[a]
        d[0] -= lx * np.round(d[0] / lx)
        d[1] -= ly * np.round(d[1] / ly)
        gap = np.linalg.norm(d) - r[a] - r[b]
        V = bV[k]
        if gap <= float(willett_gap(V, theta_a, 2 * r[a] * r[b] / (r[a] + r[b]))):
            k += 1
            continue
        n_rupt += 1
        nb -= 1
        bi[k], bj[k], bV[k] = bi[nb], bj[nb], bV[nb]
        if per_bridge:
            on = np.nonzero((bi[:nb] == a) | (bj[:nb] == a) | (bi[:nb] == b) | (bj[:nb] == b))[0]
            if on.size == 0:
                film[a] += 0.5 * V
                film[b] += 0.5 * V
            else:
                bV[on] += V / on.size
        else:
            for bead in (a, b):
                on = np.nonzero((bi[:nb] == bead) | (bj[:nb] == bead))[0]
                if on.size == 0:
                    film[bead] += 0.5 * V
                else:
                    bV[on] += 0.5 * V / on.size
    n_form = 0
    for a, b in zip(new_i, new_j):
        xi = 2 * r[a] * r[b] / (r[a] + r[b])
        pool = film[a] + film[b]
        need = v_new * xi ** 3 - pool
        taken = 0.0
        if need > 0:
            on = np.nonzero((bi[:nb] == a) | (bj[:nb] == a) | (bi[:nb] == b) | (bj[:nb] == b))[0]
            avail = bV[on].sum()
            if avail > 0:
                frac = min(need, 0.5 * avail) / avail
                for q in on:
                    old = bV[q]
                    bV[q] = old - frac * old
                    taken += old - bV[q]
        Vn = pool + taken
        if Vn <= 0:
            continue
        film[a] = film[b] = 0.0
        bi[nb], bj[nb], bV[nb] = a, b, Vn
        nb += 1
        n_form += 1
    return nb, n_form, n_rupt


@dataclass
class Liquid:
    """Bridges (pairs i < j with volumes) and bead films during agitation.

    i, j, V: capacity-sized arrays, the first ``nb`` in use; film: (n,) volumes
    held by beads without bridges; total: the liquid volume set at the start
    (R0^3), against which conservation is measured; theta_a in radians.
    """

    i: np.ndarray
    j: np.ndarray
    V: np.ndarray
    nb: int
    film: np.ndarray
    total: float
    theta_a: float
    v_new: float
    formed: int = 0
    ruptured: int = 0
    split: str = "bead"

    @classmethod
    def evenly(cls, n: int, pi: np.ndarray, pj: np.ndarray, total: float, theta_a: float,
               v_new: float = 1e-3, split: str = "bead") -> "Liquid":
        """Distribute ``total`` evenly over the bridges (pi, pj); films as the even share if no pairs.

        split: the rupture share rule, "bead" (half of V to each bead, shared by its remaining
        bridges) or "bridge" (V in equal shares to every remaining bridge on the two beads).
        """
        check_range("liquid volume", total, 0.0, math.inf, lo_open=True)
        check_range("theta_a", theta_a, 0.0, math.pi / 2, hi_open=True, unit="rad")
        check_range("v_new", v_new, 0.0, 1.0, lo_open=True, unit="R0^3")
        if split not in SPLITS:
            raise DomainError(f"split = {split!r} is not a rupture share rule; allowed: {', '.join(SPLITS)}")
        pi, pj = np.minimum(pi, pj).astype(np.int64), np.maximum(pi, pj).astype(np.int64)
        m = pi.size
        cap = max(64, 2 * m + n)
        bi, bj, bV = np.zeros(cap, np.int64), np.zeros(cap, np.int64), np.zeros(cap)
        film = np.zeros(n)
        if m == 0:
            film[:] = total / n
        else:
            bi[:m], bj[:m], bV[:m] = pi, pj, total / m
        # measure against what was actually stored (the even split itself rounds)
        stored = float(bV[:m].sum() + film.sum())
        return cls(bi, bj, bV, m, film, stored, float(theta_a), float(v_new), split=split)

    def bridges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Copies of (i, j, V) of the bridges in use."""
        return self.i[:self.nb].copy(), self.j[:self.nb].copy(), self.V[:self.nb].copy()

    def current_total(self) -> float:
        return float(math.fsum(self.V[:self.nb]) + math.fsum(self.film))

    def drift(self) -> float:
        """Relative change of the total liquid volume since the start."""
        return (self.current_total() - self.total) / self.total

    def update(self, x: np.ndarray, r: np.ndarray, lx: float, ly: float,
               touching_i: np.ndarray, touching_j: np.ndarray, *, kernel: str = "numba") -> None:
        """Apply this step's ruptures and formations given the touching pairs (i < j)."""
        n = r.size
        keys = self.i[:self.nb] * (n + 1) + self.j[:self.nb]
        tk = touching_i * (n + 1) + touching_j
        new = ~np.isin(tk, keys)
        ni, nj = touching_i[new].astype(np.int64), touching_j[new].astype(np.int64)
        if self.nb + ni.size > self.i.size:
            cap = 2 * (self.nb + ni.size)
            for name in ("i", "j", "V"):
                arr = getattr(self, name)
                grown = np.zeros(cap, arr.dtype)
                grown[:arr.size] = arr
                setattr(self, name, grown)
        fn = liquid_events_nb if kernel == "numba" else liquid_events_numpy
        nb, nf, nr = fn(x, r, float(lx), float(ly), self.i, self.j, self.V, self.nb, self.film,
                        ni, nj, self.theta_a, self.v_new, self.split == "bridge")
        self.nb, self.formed, self.ruptured = int(nb), self.formed + int(nf), self.ruptured + int(nr)
        if self.nb and not (self.V[:self.nb].min() > 0.0):
            raise DomainError("a bridge volume became <= 0 during liquid bookkeeping (bug)")
