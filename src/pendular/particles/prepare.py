"""Set-up A: deposit, pour, shake and settle a wet bead bed by Contact Dynamics.

Sequence (paper, set-up A): a loose random deposit falls onto the wall and
settles; the liquid (content W = liquid volume / sample volume) is spread
evenly over the bridges at the contacts of this poured bed; the wall
oscillates for ``cycles`` periods while bridges form and rupture; the wall
stops at z = 0 and the bed settles until the kinetic energy per bead is below
``settle_ke`` (in units of m+ g R+, m+ the mass of the largest bead). The
result is a :class:`PreparedBed`. With ``flow = "coupled"`` the liquid also flows between
the bridges during the shaking and the settling (:mod:`pendular.particles.coupled`).

Note that without capillary forces the dynamics is independent of the bead
density and scales with g and R+ only; the density is recorded for output.
"""

from __future__ import annotations

import math
import time
import tomllib
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from pendular.errors import ConfigError, DomainError, check_range
# the bed record and its file live in io (io never imports particles); re-exported here
from pendular.io.beds import PreparedBed
from pendular.particles.deposit import random_deposit, random_radii
from pendular.particles.dynamics import (G_SI, Beads, Box, CDParams, CDSystem, StepInfo, WallMotion,
                                         force_coordination, gaps_min_image,
                                         slab_packing_fraction, step)
from pendular.particles.coupled import FLOWS, CoupledFlow
from pendular.particles.liquid import Liquid


@dataclass(frozen=True)
class PrepareConfig:
    """Inputs of a bed preparation (physical units where named; angles in degrees at this edge).

    n_beads; r_pol = R-/R+; R_plus_m: R+ in m (= R0); density in kg/m^3; W:
    liquid content in (0, 0.3); theta_a_deg: advancing angle of new bridges;
    mu: friction (bead-bead and bead-wall); gamma: wall acceleration
    A (2 pi f)^2 / g; frequency_hz; amplitude_m: wall amplitude A in m (if > 0
    it replaces gamma); cycles: wall periods; seed; box_xy: lateral
    box size in R0 (0: chosen for a bed about as high as wide); steps_per_cycle:
    CD steps per wall period (sets dt); tol, max_iter: Gauss-Seidel; v_new:
    minimum volume of a new bridge in R0^3 (scaled by xi^3; 1e-3 is the film
    liquid at a new contact at W = 0.02, see :mod:`pendular.particles.liquid`);
    settle_ke: kinetic-energy threshold per bead in m+ g R+; max_settle_s:
    limit of simulated settling time in s; ordering: the Gauss-Seidel sweep
    order, "key" (the contact key order of the serial solver) or "slabs" (x
    slabs, swept in parallel on several numba threads, the same bed on any
    number of threads; it pays only on idle cores, its two barriers per sweep
    make it many times slower on a busy machine), see
    :class:`pendular.particles.dynamics.CDParams`.

    Shaking with flow (:mod:`pendular.particles.coupled`): flow: "none" (the paper's set-up
    A: liquid moves only by formation and rupture while shaken and settling; the bridges'
    theta is theta_a) or "coupled" (between the CD steps the bridges' liquid also flows by
    the network model, every flow_every CD steps for flow_every dt t_g / T0_s in T0, during
    the shaking and the settling; the bed's theta is then each bridge's actual contact angle);
    T0_s: the flow time unit T0 in s (:func:`pendular.units.timescales`; default the paper's
    fit for set-up A, 2.1e5 s, where period / T0 ~ 1e-7 is the paper's limit); theta_r_deg:
    the receding angle of the flowing bridges (new bridges form advancing at theta_a_deg;
    theta_r_deg = theta_a_deg: no hysteresis); flow_every: CD steps per flow segment. The
    bead motion does not depend on flow (no capillary forces in the CD).
    """

    n_beads: int = 2500
    r_pol: float = 0.8
    R_plus_m: float = 280e-6
    density: float = 2500.0
    W: float = 0.02
    theta_a_deg: float = 32.0
    mu: float = 0.3
    gamma: float = 3.0
    frequency_hz: float = 50.0
    amplitude_m: float = 0.0
    cycles: int = 20
    seed: int = 1
    box_xy: float = 0.0
    steps_per_cycle: int = 200
    tol: float = 1e-3
    max_iter: int = 300
    v_new: float = 1e-3
    settle_ke: float = 1e-6
    max_settle_s: float = 2.0
    ordering: str = "key"
    flow: str = "none"
    T0_s: float = 2.1e5
    theta_r_deg: float = 7.0
    flow_every: int = 10

    def __post_init__(self) -> None:
        check_range("n_beads", self.n_beads, 1, 10**7)
        check_range("r_pol", self.r_pol, 0.0, 1.0, lo_open=True)
        check_range("R_plus_m", self.R_plus_m, 1e-7, 1.0, unit="m")
        check_range("density", self.density, 0.0, 1e5, lo_open=True, unit="kg/m^3")
        check_range("W", self.W, 0.0, 0.3, lo_open=True, hi_open=True)
        check_range("theta_a_deg", self.theta_a_deg, 0.0, 85.0, unit="deg")
        check_range("mu", self.mu, 0.0, 10.0)
        check_range("gamma", self.gamma, 0.0, 100.0)
        check_range("frequency_hz", self.frequency_hz, 0.0, 1e5, lo_open=True, unit="Hz")
        check_range("amplitude_m", self.amplitude_m, 0.0, 1.0, unit="m")
        check_range("cycles", self.cycles, 0, 10**6)
        check_range("box_xy", self.box_xy, 0.0, 1e5)
        check_range("steps_per_cycle", self.steps_per_cycle, 10, 10**6)
        check_range("tol", self.tol, 0.0, 0.1, lo_open=True)
        check_range("max_iter", self.max_iter, 1, 10**7)
        check_range("v_new", self.v_new, 0.0, 1.0, lo_open=True, unit="R0^3")
        check_range("settle_ke", self.settle_ke, 0.0, 1.0, lo_open=True)
        check_range("max_settle_s", self.max_settle_s, 0.0, 1e4, lo_open=True, unit="s")
        if self.ordering not in ("key", "slabs"):
            raise DomainError(f"ordering = {self.ordering!r} is not one of 'key', 'slabs'")
        if self.flow not in FLOWS:
            raise DomainError(f"flow = {self.flow!r} is not one of {', '.join(repr(f) for f in FLOWS)}")
        # the flow of one CD step, dt t_g / T0, must stay a normal double
        check_range("T0_s", self.T0_s, 0.0, 1e30, lo_open=True, unit="s")
        check_range("theta_r_deg", self.theta_r_deg, 0.0, self.theta_a_deg, unit="deg")
        check_range("flow_every", self.flow_every, 1, 10**6)
        for name in ("n_beads", "cycles", "seed", "steps_per_cycle", "max_iter", "flow_every"):
            if int(getattr(self, name)) != getattr(self, name):
                raise DomainError(f"{name} = {getattr(self, name)!r} must be an integer")
        # CD linearises the gaps over a step: the wall must move only a small
        # fraction of a bead radius per step (A omega dt = 2 pi A / steps_per_cycle)
        step_move = 2 * math.pi * self.wall.amplitude / self.steps_per_cycle
        if self.cycles > 0 and step_move > 0.1:
            need = math.ceil(2 * math.pi * self.wall.amplitude / 0.1)
            raise DomainError(f"steps_per_cycle = {self.steps_per_cycle} lets the wall move {step_move:.3g} R+ per "
                              f"step (allowed <= 0.1 R+); use steps_per_cycle >= {need}")

    @property
    def t_g_s(self) -> float:
        """Internal time unit sqrt(R+/g) in s."""
        return math.sqrt(self.R_plus_m / G_SI)

    @property
    def wall(self) -> WallMotion:
        if self.amplitude_m > 0:
            return WallMotion.from_amplitude(self.amplitude_m, self.frequency_hz, self.R_plus_m)
        return WallMotion.from_gamma(self.gamma, self.frequency_hz, self.R_plus_m)

    @property
    def dt(self) -> float:
        """CD time step in t_g."""
        return 2 * math.pi / self.wall.omega / self.steps_per_cycle

    @property
    def period_s(self) -> float:
        """Wall period in s."""
        return 2 * math.pi / self.wall.omega * self.t_g_s

    @property
    def period_over_T0(self) -> float:
        """The shaking period over the flow time T0 (-> 0: the paper's limit, no flow while shaking)."""
        return self.period_s / self.T0_s

    @classmethod
    def from_toml(cls, path: str | Path) -> "PrepareConfig":
        """Read ``[prepare]`` of a TOML file; unknown sections or keys are ConfigErrors naming them."""
        try:
            data = tomllib.loads(Path(path).read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ConfigError(f"cannot read config {str(path)!r}: {exc}") from exc
        extra = set(data) - {"prepare", "runtime"}
        if extra:
            raise ConfigError(f"unknown section(s) {sorted(extra)} in {str(path)!r}; allowed: prepare, runtime")
        return cls.from_dict(data.get("prepare", {}))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "PrepareConfig":
        names = {f.name: f for f in fields(cls)}
        bad = set(d) - set(names)
        if bad:
            raise ConfigError(f"unknown key(s) {sorted(bad)} in [prepare]; allowed: {sorted(names)}")
        try:
            return cls(**d)
        except DomainError as exc:
            raise ConfigError(f"[prepare] {exc}") from exc


def bulk_slab(x: np.ndarray, r: np.ndarray) -> tuple[float, float]:
    """Slab (z_lo, z_hi) away from the wall (4 R0) and the free surface (4 R0 below the
    90th percentile of bead tops), used for packing fraction and coordination."""
    top = float(np.quantile(x[:, 2] + r, 0.9))
    return 4.0, top - 4.0


def bed_statistics(sys: CDSystem, info: StepInfo) -> dict[str, float]:
    """Packing fraction and force-carrying coordination in the bulk slab."""
    x, r = sys.beads.x, sys.beads.r
    z_lo, z_hi = bulk_slab(x, r)
    if not z_hi > z_lo + 2.0:
        # bed too shallow for a bulk slab: use everything above one diameter
        z_lo, z_hi = 2.0, float((x[:, 2] + r).max())
        if not z_hi > z_lo:
            # a bed lower than one diameter (a partial monolayer): the whole bed, from the floor
            z_lo = 0.0
    phi = slab_packing_fraction(x, r, sys.box, z_lo, z_hi)
    sel = (x[:, 2] > z_lo) & (x[:, 2] < z_hi)
    z, rat = force_coordination(info, r.size, select=sel)
    return {"packing_fraction": phi, "mean_coordination": z, "rattler_fraction": rat,
            "slab_z_lo": z_lo, "slab_z_hi": z_hi}


def _touching(info: StepInfo) -> tuple[np.ndarray, np.ndarray]:
    c = info.contacts
    pn = (info.P * c.normal).sum(1)
    sel = (pn > 0.0) & (c.i >= 0)
    return c.i[sel], c.j[sel]


def settle(sys: CDSystem, p: CDParams, ke_threshold: float, t_max: float, *, liquid: Liquid | None = None,
           progress=None, min_steps: int = 20, flow: CoupledFlow | None = None) -> tuple[StepInfo, bool]:
    """Step until kinetic energy per bead < ke_threshold (m+ g R+) or t_max (t_g) elapsed.

    Only the translational kinetic energy counts: point contacts with Coulomb
    friction exert no torque about their normal, so a bead resting on one or
    two contacts may keep spinning about that axis forever (e.g. on the flat
    wall) without moving anything; that spin must not prevent settling.
    With ``liquid``, set-up A's events follow every step, and with ``flow`` also the coupled
    flow (:meth:`CoupledFlow.tick`). Returns the last StepInfo and whether the threshold was reached.
    """
    m_plus = 4.0 / 3.0 * math.pi
    t_end = sys.t + t_max
    k = 0
    while True:
        info = step(sys, p)
        k += 1
        if liquid is not None:
            _liquid_step(liquid, flow, sys, info)
        if progress is not None:
            progress(p.dt)
        b = sys.beads
        ke = 0.5 * float((b.mass * (b.v ** 2).sum(1)).sum())
        if k >= min_steps and ke / (b.n * m_plus * p.gravity) < ke_threshold:
            return info, True
        if sys.t >= t_end:
            return info, False


def _liquid_step(liq: Liquid, flow: CoupledFlow | None, sys: CDSystem, info: StepInfo) -> None:
    """Set-up A's events after a CD step, then (coupled) the flow once its segment is complete."""
    ti, tj = _touching(info)
    formed = liq.formed
    liq.update(sys.beads.x, sys.beads.r, sys.box.lx, sys.box.ly, ti, tj)
    if flow is not None:
        flow.after_events(liq, formed)
        flow.tick(liq, sys.beads.x, sys.beads.r)


def deposit_system(cfg: PrepareConfig) -> tuple[CDSystem, float]:
    """The loose random deposit of ``cfg`` (seeded radii and centres) as a CD system at rest with the wall
    off, and the beads' total volume [R0^3]; the start of :func:`prepare` and of its benchmarks."""
    rng = np.random.default_rng(cfg.seed)
    r = random_radii(cfg.n_beads, cfg.r_pol, rng)
    v_beads = float((4.0 / 3.0 * math.pi * r ** 3).sum())
    lxy = cfg.box_xy if cfg.box_xy > 0 else max(8.0, (v_beads / 0.6) ** (1.0 / 3.0))
    box = Box(lxy, lxy)
    x = random_deposit(r, box.lx, box.ly, rng, solid_fraction=0.2)
    return CDSystem(Beads.at_rest(x, r), box, cfg.wall, wall_on=False), v_beads


def prepare(cfg: PrepareConfig, *, progress: bool = False) -> PreparedBed:
    """Deposit, pour, shake for cfg.cycles wall periods, settle; return the bed and its bridges."""
    t0 = time.perf_counter()
    sys, v_beads = deposit_system(cfg)
    r, box = sys.beads.r, sys.box
    x = sys.beads.x.copy()   # the loose deposit (the beads move from here on)
    p = CDParams(dt=cfg.dt, mu=cfg.mu, tol=cfg.tol, max_iter=cfg.max_iter, ordering=cfg.ordering)
    t_g = cfg.t_g_s
    period = 2 * math.pi / cfg.wall.omega
    # pouring: free fall of the deposit height plus settling
    t_pour = 2.0 * math.sqrt(2.0 * float(x[:, 2].max())) + cfg.max_settle_s / t_g

    bar = None
    tick = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=None, unit="s(sim)", desc="prepare", bar_format="{desc}: {n:.4f} s simulated "
                   "[{elapsed}] {postfix}")

        def tick(dt_int: float) -> None:
            bar.update(dt_int * t_g)

    try:
        if bar is not None:
            bar.set_postfix_str("pouring")
        info, poured_settled = settle(sys, p, cfg.settle_ke, t_pour, progress=tick)
        st0 = bed_statistics(sys, info)
        ti, tj = _touching(info)
        # W = liquid / sample volume, sample volume = bead volume / packing fraction of the poured bed
        total = cfg.W * v_beads / st0["packing_fraction"]
        liq = Liquid.evenly(r.size, ti, tj, total, math.radians(cfg.theta_a_deg), cfg.v_new)
        flow = None
        if cfg.flow == "coupled":
            lz0 = float((x[:, 2] + r).max())
            flow = CoupledFlow.start(liq, theta_r=math.radians(cfg.theta_r_deg),
                                     theta_a=math.radians(cfg.theta_a_deg), dt_step=cfg.dt * t_g / cfg.T0_s,
                                     flow_every=cfg.flow_every, n_beads=r.size, box=(box.lx, box.ly, lz0))
        sys.t = 0.0
        sys.wall_on = cfg.cycles > 0
        if bar is not None:
            what = "shaking with flow" if flow is not None else "shaking"
            bar.set_postfix_str(f"{what} {cfg.cycles} cycles, Gamma = {cfg.wall.gamma:.3g}")
        for _ in range(int(cfg.cycles) * cfg.steps_per_cycle):
            info = step(sys, p)
            _liquid_step(liq, flow, sys, info)
            if tick:
                tick(p.dt)
        sys.stop_wall()  # after whole periods z_w = 0
        t_flow_shaking = 0.0
        if flow is not None:
            flow.flush(liq, sys.beads.x, sys.beads.r)
            t_flow_shaking = flow.t
        if bar is not None:
            bar.set_postfix_str("settling with flow" if flow is not None else "settling")
        info, settled = settle(sys, p, cfg.settle_ke, cfg.max_settle_s / t_g, liquid=liq, progress=tick,
                               flow=flow)
        if flow is not None:
            flow.flush(liq, sys.beads.x, sys.beads.r)
    finally:
        if bar is not None:
            bar.close()
    st = bed_statistics(sys, info)
    bi, bj, bV = liq.bridges()
    # sorted by (i, j): make_network's stable sort by first bead then keeps this order
    order = np.lexsort((bj, bi))
    bi, bj, bV = bi[order], bj[order], bV[order]
    xb, rb = sys.beads.x, sys.beads.r
    S = gaps_min_image(xb, rb, bi, bj, box)
    cgap = info.contacts.gap
    max_overlap = float(max(0.0, -S.min() if S.size else 0.0, -cgap.min() if cgap.size else 0.0))
    ci, cj = _touching(info)
    xi = 2 * rb[bi] * rb[bj] / (rb[bi] + rb[bj])
    lz = float((xb[:, 2] + rb).max())
    stats = dict(st, liquid_total=liq.total, liquid_drift=liq.drift(), n_formed=liq.formed,
                 n_ruptured=liq.ruptured, sim_time_s=sys.t * t_g, settled=bool(settled),
                 max_overlap=max_overlap, poured_packing_fraction=st0["packing_fraction"],
                 poured_settled=bool(poured_settled),
                 wall_s=time.perf_counter() - t0, dt_s=cfg.dt * t_g, period_s=period * t_g)
    stats.update(flow=cfg.flow, T0_s=cfg.T0_s, period_over_T0=cfg.period_over_T0)
    if flow is not None:
        # the flow time of the shaking alone, in T0 and in wall periods (= cycles)
        stats.update(flow.stats(), flow_time_shaking_T0=t_flow_shaking)
        theta = flow.theta_of(bi, bj)
    else:
        theta = np.full(bi.size, math.radians(cfg.theta_a_deg))
    return PreparedBed(xb.copy(), rb.copy(), np.array([box.lx, box.ly, lz]), bi, bj, np.maximum(S, 0.0), xi,
                       bV, theta, liq.film.copy(), ci.copy(), cj.copy(), stats, asdict(cfg))
