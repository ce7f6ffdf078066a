"""Shaking with flow: the bridges' liquid flows on the engine between set-up A's events (issue 15.3).

``PrepareConfig(flow="coupled")``. The paper's set-up A (:mod:`pendular.particles.prepare`,
``flow="none"``) moves liquid only through events: bridges form at new contacts and
rupture beyond Willett's gap (:class:`pendular.particles.liquid.Liquid`), and the volumes
relax only afterwards, in the static run. That is the limit of a shaking period much
shorter than the flow time T0. Here the liquid also flows while the bed is shaken and
while it settles, by the network model of the static run (Mani et al., "The role of
contact angle hysteresis for fluid transport in wet granular matter"; dV_i/dt = sum_j
C (P_j - P_i) over the bridges j sharing a bead with i, time in T0):

* The Contact Dynamics and set-up A's events are unchanged: every CD step, then
  ``Liquid.update`` (formation from films and neighbours at theta_a, rupture at Willett's
  gap at theta_a, the one liquid rule). The beads do not feel the liquid (set-up A has no
  capillary forces), so the bed's motion is the same for every ``flow``.
* Every ``flow_every`` CD steps (Lie splitting: events, then flow) the current bridges
  flow for ``flow_every dt_CD t_g / T0_s`` (T0) on the engine (``Simulation.from_state``,
  network model, RKC, ``rupture="exact"``) with the gaps *held* at the CD positions of the
  segment's end. Holding is the splitting's own approximation (the gaps move by CD, the
  volumes by flow, alternately); it converges as ``flow_every`` -> 1 (test), while gaps
  moving within a segment would only add the engine's rupture location, and ruptures by
  motion are set-up A's events here. The remainder steps at the end of the shaking and of
  the settling flow as a last, shorter segment, so the flow time is the whole agitation
  time after the liquid was added (shaking and settling) over T0.
* Contact lines: each bridge's (beta, theta, mode, P) is kept by pair key across segments,
  as :mod:`pendular.simulation.trajectory` does. At a segment every bridge is return-mapped
  at its present (V, S) (the events changed volumes, the CD gaps): a bridge kept from the
  last segment from its state there (theta_r, theta_a), a bridge formed since (or ruptured
  and formed again) sliding at theta_a from beta = 0, i.e. advancing, as in the paper.
* During a segment a bridge whose flow drains it to its exact rupture gap S*(V, theta)
  ruptures by the engine (the liquid rule; counted as ``n_ruptured_flow``). The flow moves
  liquid only between bridges sharing a bead, so the last bridge of a connected set gains
  and a segment ends with no bridge only when the engine ruptures its last ones together
  (the one that stops it and those within FOLD_RATIO of their S*); the engine then runs on
  with none, the liquid in the films, and set-up A forms bridges from them again.
* Held bridges: set-up A ruptures at Willett's gap at theta_a, which lies above the exact
  S*(V, theta) of a receding line (theta_r < theta_a; 17 % lower at theta_r = 7 deg,
  theta_a = 32 deg) and, by up to ~2 %, above the exact S* at theta_a itself for V < 1e-2.
  Such a bridge exists in set-up A but has no Young-Laplace shape at its contact-line
  state; it sits out the segment (no flow in or out, volume and state kept), as does one
  within ``FOLD_RATIO`` of its fold (``CoupledFlow.hold_ratio``) or above the table's V_max
  xi^3. ``n_held`` counts bridge-segments held. Nothing else ruptures, so with no flow (T0_s -> inf) the volumes
  are the paper model's (the flow of a segment vanishes as dt/T0).

Liquid (bridges + films) is conserved to round-off: the flow conserves it and every rupture
is the liquid rule. Lengths R0, volumes R0^3, time T0, angles radians (degrees at the
:class:`PrepareConfig` edge).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from pendular.errors import DomainError
from pendular.particles.liquid import Liquid

__all__ = ["CoupledFlow", "FLOWS"]

#: values of ``PrepareConfig.flow``
FLOWS = ("none", "coupled")


_TABLE: list = []


def _default_table():
    """The default bridge table, loaded once per process (the engine's gap law is resampled once per
    table object and angle pair, ~5-10 s, so every preparation of a process shares one)."""
    if not _TABLE:
        from pendular.bridge.tables import get_table

        _TABLE.append(get_table(progress=False))
    return _TABLE[0]


@dataclass
class CoupledFlow:
    """The flow segments of one coupled preparation and the contact-line state by pair key.

    table : the bridge table; params : :class:`pendular.transport.TransportParams` (theta_r,
    theta_a [rad], rtol, atol fixed at the start); dt_step : flow time of one CD step [T0];
    flow_every : CD steps per segment; n_beads; box : (lx, ly, lz) of the CD box [R0];
    hold_ratio : a gap bridge at S >= hold_ratio S*(V, theta) sits out the segment (None: the
    engine's ``FOLD_RATIO``, where such a bridge would rupture with the first one that stops the
    integrator; 1.0 lets it flow, so that the engine ruptures it then, with that one).
    ``keys`` (sorted) with ``beta``, ``theta``, ``mode``, ``P``: the state of every bridge that
    flowed in the last segment it was part of; ``t``: flow time so far [T0].
    """

    table: object
    params: object
    dt_step: float
    flow_every: int
    n_beads: int
    box: tuple[float, float, float]
    hold_ratio: float | None = None
    keys: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    beta: np.ndarray = field(default_factory=lambda: np.zeros(0))
    theta: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mode: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int8))
    P: np.ndarray = field(default_factory=lambda: np.zeros(0))
    t: float = 0.0
    pending: int = 0
    n_segments: int = 0
    n_ruptured_flow: int = 0
    n_held: int = 0
    n_flow_steps: int = 0
    wall_flow_s: float = 0.0

    @classmethod
    def start(cls, liq: Liquid, *, theta_r: float, theta_a: float, dt_step: float, flow_every: int,
              n_beads: int, box: tuple[float, float, float], rtol: float = 1e-4, table=None) -> "CoupledFlow":
        """A coupled flow on the bridges of ``liq`` (angles [rad]; atol = 1e-3 rtol of their mean volume)."""
        from pendular.transport import TransportParams

        if table is None:
            table = _default_table()
        nb = liq.nb
        V = liq.V[:nb] if nb else liq.film
        atol = 1e-3 * rtol * float(np.mean(V)) if V.size and float(np.mean(V)) > 0 else None
        params = TransportParams(theta_r=theta_r, theta_a=theta_a, rtol=rtol, atol=atol)
        return cls(table, params, float(dt_step), int(flow_every), int(n_beads),
                   tuple(float(v) for v in box))

    # ------------------------------------------------------------------ bookkeeping per CD step
    def _key(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return a.astype(np.int64) * (self.n_beads + 1) + b.astype(np.int64)

    def after_events(self, liq: Liquid, formed_before: int) -> None:
        """Forget the state of the pairs that formed in the last ``Liquid.update`` (they start advancing)."""
        nf = liq.formed - formed_before
        if nf <= 0 or self.keys.size == 0:
            return
        nb = liq.nb
        new = self._key(liq.i[nb - nf:nb], liq.j[nb - nf:nb])
        self._drop(np.isin(self.keys, new))

    def _drop(self, gone: np.ndarray) -> None:
        if gone.any():
            keep = ~gone
            self.keys, self.beta, self.theta = self.keys[keep], self.beta[keep], self.theta[keep]
            self.mode, self.P = self.mode[keep], self.P[keep]

    def tick(self, liq: Liquid, x: np.ndarray, r: np.ndarray) -> None:
        """One CD step done (its events applied): flow once ``flow_every`` steps are pending."""
        self.pending += 1
        if self.pending >= self.flow_every:
            self.flush(liq, x, r)

    def flush(self, liq: Liquid, x: np.ndarray, r: np.ndarray) -> None:
        """Flow the pending CD steps' time (if any) on the current bridges at the gaps of ``x``."""
        k, self.pending = self.pending, 0
        if k == 0:
            return
        w0 = time.perf_counter()
        self._segment(liq, x, r, k * self.dt_step)
        self.wall_flow_s += time.perf_counter() - w0

    # ------------------------------------------------------------------ one segment
    def _segment(self, liq: Liquid, x: np.ndarray, r: np.ndarray, dt: float) -> None:
        from pendular.network.core import make_network
        from pendular.simulation.engine import Simulation
        from pendular.simulation.events import FOLD_RATIO, rupture_gaps
        from pendular.simulation.trajectory import trial_many
        from pendular.transport import TransportState

        self.n_segments += 1
        t_end = self.t + dt
        nb = liq.nb
        if nb == 0:
            self.t = t_end
            return
        a, b, V = liq.i[:nb].copy(), liq.j[:nb].copy(), liq.V[:nb].copy()
        key = self._key(a, b)
        order = np.argsort(key, kind="stable")
        a, b, V, key = a[order], b[order], V[order], key[order]
        lx, ly, _ = self.box
        d = x[b] - x[a]
        d[:, 0] -= lx * np.round(d[:, 0] / lx)
        d[:, 1] -= ly * np.round(d[:, 1] / ly)
        S = np.maximum(np.sqrt(np.einsum("ij,ij->i", d, d)) - r[a] - r[b], 0.0)
        xi = 2.0 * r[a] * r[b] / (r[a] + r[b])
        # the kept state by pair key; the others (formed since) advancing from beta = 0
        pos = np.searchsorted(self.keys, key)
        has = np.zeros(nb, bool)
        if self.keys.size:
            pc = np.minimum(pos, self.keys.size - 1)
            has = self.keys[pc] == key
        beta, theta = np.zeros(nb), np.full(nb, self.params.theta_a)
        mode, P = np.ones(nb, np.int8), np.zeros(nb)
        src = pos[has]
        beta[has], theta[has], mode[has], P[has] = self.beta[src], self.theta[src], self.mode[src], self.P[src]
        # return mapping at (V, S): outside the table's volumes, or no shape at this state -> held
        th_r, th_a = self.params.theta_r, self.params.theta_a
        held = V > math.exp(self.table.x_max) * xi ** 3
        fresh = np.flatnonzero(~has & ~held)
        old = np.flatnonzero(has & ~held)
        bad = trial_many(self.table, V, S, xi, beta, theta, mode, P, fresh, th_a, th_a, a, b)
        bad += trial_many(self.table, V, S, xi, beta, theta, mode, P, old, th_r, th_a, a, b)
        held[np.asarray(bad, dtype=np.int64)] = True
        gap = np.flatnonzero(~held & (S > 0))
        if gap.size:
            s_star = rupture_gaps(self.table, V[gap], xi[gap], theta[gap], "exact")
            hold = FOLD_RATIO if self.hold_ratio is None else self.hold_ratio
            held[gap[S[gap] >= hold * s_star]] = True
        self.n_held += int(held.sum())
        flow = np.flatnonzero(~held)
        film = liq.film.copy()
        V_out = V.copy()
        alive = np.ones(nb, bool)
        if flow.size:
            net = make_network(a[flow], b[flow], self.n_beads, S=S[flow], xi=xi[flow], conductance=1.0,
                               box=self.box, periodic=(True, True, False))
            st = TransportState(V[flow].copy(), beta[flow].copy(), theta[flow].copy(), mode[flow].copy(),
                                P[flow].copy(), t=0.0)   # segment time: dt stays resolved at any t
            sim = Simulation.from_state(net, st, self.params, table=self.table, films=film, model="network",
                                        integrator="rkc", rupture="exact")
            sim.run(dt, output=[dt], pdf_times=(), progress=False, threads=1)
            live = sim.liquid.ids
            fs = sim.state
            self.n_flow_steps += int(fs.n_steps)
            self.n_ruptured_flow += int(flow.size - live.size)
            dead = np.ones(flow.size, bool)
            dead[live] = False
            alive[flow[dead]] = False
            idx = flow[live]
            V_out[idx] = fs.V
            beta[idx], theta[idx], mode[idx], P[idx] = fs.beta, fs.theta, fs.mode, fs.P
            film = np.array(sim.liquid.film, dtype=np.float64)
        # back into set-up A's liquid: the survivors in key order, films from the engine
        keep = np.flatnonzero(alive)
        m = keep.size
        liq.i[:m], liq.j[:m], liq.V[:m] = a[keep], b[keep], V_out[keep]
        liq.nb = m
        liq.film[:] = film
        # the state kept by key: the bridges that flowed and survived, and the held ones' last state
        flowed = np.zeros(nb, bool)
        flowed[flow] = True
        store = alive & (flowed | has)
        self.keys, self.beta, self.theta = key[store], beta[store], theta[store]
        self.mode, self.P = mode[store], P[store]
        self.t = t_end
        if m and not (liq.V[:m].min() > 0.0):
            raise DomainError("a bridge volume became <= 0 in a flow segment (bug)")

    # ------------------------------------------------------------------ results
    def theta_of(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Contact angle [rad] of bridges (a, b): the kept state, theta_a for one that never flowed."""
        key = self._key(a, b)
        out = np.full(key.size, self.params.theta_a)
        if self.keys.size and key.size:
            pos = np.minimum(np.searchsorted(self.keys, key), self.keys.size - 1)
            has = self.keys[pos] == key
            out[has] = self.theta[pos[has]]
        return out

    def stats(self) -> dict[str, float]:
        """Counters of the bed's stats: flow_segments, flow_time_T0, n_ruptured_flow, n_held, ..."""
        return {"flow_segments": self.n_segments, "flow_time_T0": self.t, "n_ruptured_flow": self.n_ruptured_flow,
                "n_held": self.n_held, "flow_steps": self.n_flow_steps, "wall_flow_s": self.wall_flow_s}
