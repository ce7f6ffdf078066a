"""Set-up A runs: the network and mean-field models on a prepared (shaken, settled) bead bed.

The paper's set-up A (SPEC section 5): after agitation the bed settles into a
static packing; every bridge keeps the volume the agitation left it, its own
gap S and Derjaguin factor xi = 2 r_i r_j / (r_i + r_j), and is advancing
(theta = theta_a, the angle new bridges form with). :func:`run_bed` integrates
dV_i/dt = sum_j C_ij (P_j - P_i) (network) or C <N_c> (<P> - P_i) (mean field)
with the contact-line hysteresis on that packing, through the engine's public
API (``pendular.transport``), and returns an xarray Dataset in the results
schema of :data:`pendular.io.results.VARIABLES` plus physical time.

Domain of the bridge table. During agitation a bridge ruptures at the
Derjaguin-scaled *Willett* gap xi (1 + theta_a/2) (V/xi^3)^(1/3) (the paper's
rule); the table ends at the *exact* rupture gap xi S0*(V/xi^3, theta) of the
Young-Laplace solver, which is up to a few per cent smaller for some volumes.
A settled bridge between the two gaps has no stable shape. :func:`check_bed`
counts them; ``beyond="rupture"`` (default) ruptures them with the agitation's
own rule (V split equally between the two beads, shared equally by the
remaining bridges of each bead, kept as a film by a bead without bridges), so
no liquid is lost; ``beyond="error"`` refuses the bed instead.

Liquid held as films (beads without bridges) takes no part in transport; it is
reported (``film_volume``) and enters the conservation check of prepare + run.

Lengths R0, volumes R0^3, pressures gamma/R0, time T0 (physical seconds via
``T0``), angles radians.
"""

from __future__ import annotations

import json
import math
import time as _time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import xarray as xr

from pendular import __version__
from pendular.errors import ConfigError, DomainError, check_range
from pendular.units import PAPER_T0

__all__ = ["BedCheck", "check_bed", "rupture_beyond", "bed_liquid", "run_bed", "run_bed_file", "load_experiment",
           "prepared_bed", "RUN_DEFAULTS",
           "EXTRA_VARIABLES"]

#: Variables of set-up A results beyond :data:`pendular.io.results.VARIABLES` (dims, units, long name).
EXTRA_VARIABLES: dict[str, tuple[tuple[str, ...], str, str]] = {
    "V0": (("bridge",), "R0^3", "bridge volume at t = 0 (after agitation)"),
    "S": (("bridge",), "R0", "surface-to-surface gap of the bridge's beads"),
    "xi": (("bridge",), "1", "Derjaguin factor 2 r_i r_j / (r_i + r_j) / R0"),
    "bead_i": (("bridge",), "1", "first bead of the bridge"),
    "bead_j": (("bridge",), "1", "second bead of the bridge"),
    "alive": (("bridge",), "1", "1 if the bridge exists at t_end, 0 if it ruptured during the run"),
    "n_alive": (("time",), "1", "number of bridges (bridges rupture as they drain beyond S*)"),
    "film_V": (("time",), "R0^3", "liquid held as films by beads without bridges"),
}


@dataclass(frozen=True)
class BedCheck:
    """Where the bridges of a bed lie relative to the rupture gaps at contact angle ``theta``.

    n_bridges; n_beyond_exact: bridges with S > xi S0*_exact(V/xi^3, theta)
    (outside the table: no stable bridge); n_beyond_willett: S above the
    Willett gap; max_gap_ratio: largest S / S*_exact; n_volume_outside:
    bridges with V/xi^3 above the table's V_max; bridge_volume, film_volume [R0^3].
    """

    theta: float
    n_bridges: int
    n_beyond_exact: int
    n_beyond_willett: int
    max_gap_ratio: float
    n_volume_outside: int
    bridge_volume: float
    film_volume: float

    def as_dict(self) -> dict[str, float]:
        return {k: (float(v) if isinstance(v, float) else int(v)) for k, v in self.__dict__.items()}


def _exact_gap(table, V: np.ndarray, xi: np.ndarray, theta) -> np.ndarray:
    """Exact Derjaguin-scaled rupture gap xi S0*(V/xi^3, theta) [R0], (m,); theta scalar or (m,) [rad]."""
    from pendular.bridge.tables import rupture_gap

    return xi * rupture_gap(table, V / xi ** 3, np.broadcast_to(np.asarray(theta, float), V.shape).copy())


def check_bed(bed, table, theta: float) -> BedCheck:
    """Count the bridges of ``bed`` beyond the exact / Willett rupture gap at ``theta`` [rad]."""
    from pendular.particles.liquid import willett_gap

    V, S, xi = bed.V, bed.S, bed.xi
    vmax = math.exp(table.x_max)
    inside = V / xi ** 3 <= vmax
    s_ex = np.full(V.shape, np.inf)
    if inside.any():
        s_ex[inside] = _exact_gap(table, V[inside], xi[inside], theta)
    ratio = S / s_ex
    return BedCheck(theta=float(theta), n_bridges=int(V.size), n_beyond_exact=int(np.sum(S > s_ex)),
                    n_beyond_willett=int(np.sum(S > willett_gap(V, theta, xi))),
                    max_gap_ratio=float(ratio.max()) if V.size else 0.0,
                    n_volume_outside=int(np.sum(~inside)), bridge_volume=float(V.sum()),
                    film_volume=float(bed.film.sum()))


def bed_liquid(bed) -> float:
    """All liquid of a bed [R0^3]: bridges plus films."""
    return float(bed.V.sum() + bed.film.sum())


def _rupture_one(bi, bj, V, keep, film, q: int) -> np.ndarray:
    """Rupture bridge q in place (agitation rule); returns the bridges that received liquid."""
    keep[q] = False
    half = 0.5 * V[q]
    V[q] = 0.0
    got = []
    for bead in (bi[q], bj[q]):
        on = np.flatnonzero(keep & ((bi == bead) | (bj == bead)))
        if on.size == 0:
            film[bead] += half
        else:
            V[on] += half / on.size
            got.append(on)
    return np.unique(np.concatenate(got)) if got else np.zeros(0, np.int64)


def rupture_beyond(bed, table, theta: float, *, max_rounds: int = 100):
    """Rupture the bridges beyond the exact rupture gap at ``theta`` [rad], conserving liquid.

    The agitation's rule (paper, set-up A): V is split equally between the two
    beads; each half is shared equally by the remaining bridges on that bead,
    or kept as a film if the bead has none. Receiving liquid only raises S*, but
    rounds repeat until no bridge is beyond. Returns (new PreparedBed, number
    ruptured); the bed is not modified.
    """
    bi, bj = bed.bridge_i.copy(), bed.bridge_j.copy()
    V, S, xi = bed.V.copy(), bed.S.copy(), bed.xi.copy()
    film = bed.film.astype(np.float64).copy()
    keep = np.ones(V.size, bool)
    n_rupt = 0
    for _ in range(max_rounds):
        s_ex = np.full(V.shape, np.inf)
        k = np.flatnonzero(keep)
        if k.size:
            s_ex[k] = _exact_gap(table, V[k], xi[k], theta)
        bad = np.flatnonzero(keep & (S > s_ex))
        if bad.size == 0:
            break
        for q in bad:  # few bridges: sequential, exactly the agitation's order-dependent rule
            _rupture_one(bi, bj, V, keep, film, int(q))
            n_rupt += 1
    else:  # pragma: no cover - each round removes at least one bridge
        raise DomainError(f"rupture_beyond did not finish in max_rounds = {max_rounds}")
    new = replace(bed, bridge_i=bi[keep], bridge_j=bj[keep], S=S[keep], xi=xi[keep], V=V[keep],
                  theta=bed.theta[keep], film=film, stats=dict(bed.stats))
    return new, n_rupt


def _grid(t_end: float, n_times: int, t_first: float | None, pdf_times) -> tuple[np.ndarray, np.ndarray]:
    """Output times [T0] (log-spaced, t_end exact) and the PDF times (default 0 and 4 grid times)."""
    from pendular.analysis.observables import log_time_grid

    grid = log_time_grid(t_end, n_times, t_first)
    if pdf_times is None:
        idx = np.unique(np.round(np.geomspace(1, grid.size, min(4, grid.size))).astype(int) - 1)
        ptimes = np.concatenate([[0.0], grid[idx]])
    else:
        ptimes = np.array(sorted(set(float(t) for t in pdf_times)))
        grid = np.unique(np.concatenate([grid, ptimes[ptimes > 0]]))
    return grid, ptimes


def run_bed(bed, *, theta_r: float, theta_a: float, t_end: float, model: str = "network",
            integrator: str = "rkc", T0: float = PAPER_T0, n_times: int = 40, t_first: float | None = None,
            pdf_times=None, n_pdf_bins: int = 60, n_initial_bins: int = 10, rtol: float = 1e-4,
            atol: float | None = None, conductance: float = 1.0, beyond: str = "rupture", table=None,
            save_state: bool = True, progress: bool = False, backend: str = "numba",
            threads: int | None = None) -> xr.Dataset:
    """Run the network or mean-field model on a prepared bed; return the results Dataset.

    bed : :class:`pendular.particles.PreparedBed` (static packing, agitation volumes).
    theta_r, theta_a [rad] (0 <= theta_r <= theta_a < pi/2); every bridge starts
    advancing at theta_a. t_end [T0]; T0 [s] the time unit (default the paper's
    fitted 2.1e5 s): coordinates ``time`` [T0] and ``time_s`` [s], ``pdf_time`` and
    ``pdf_time_s``. Output: t = 0 and ``n_times`` log-spaced times from t_first
    (default 1e-6 t_end) to t_end; volume PDFs at ``pdf_times`` [T0] (default 0 and
    4 log-spaced grid times). ``beyond``: "rupture" or "error" for bridges beyond
    the exact rupture gap (module docstring). ``conductance``: C of every film
    (network: per bead; mean field: C).

    Bridges that drain to their exact rupture gap during the run rupture
    (agitation rule, liquid conserved) and the run continues without them
    (:func:`_run_with_ruptures`).

    Variables: :data:`pendular.io.results.VARIABLES` (scalar series on ``time``
    over the existing bridges, ``volume_drift`` including films; PDFs; binned
    relaxation ``binned_mean_V`` on (time, initial_bin), ruptured bridges counted
    with V = 0) plus ``n_alive``, ``film_V`` on ``time``; with ``save_state`` the
    final state on ``bridge`` (the bed's order; ruptured bridges V = 0, ``alive`` = 0)
    and ``V0, S, xi, bead_i, bead_j``. Attributes: model, integrator, theta_r,
    theta_a, dtheta_deg, T0_s, n_bridges (at t = 0), n_bridges_final, n_beads,
    mean_coordination, film_volume(_initial), liquid_total (bridges + films),
    liquid_drift_run, n_beyond_exact, n_beyond_willett, max_gap_ratio,
    n_ruptured_beyond, n_ruptured_run, n_segments, D_e [R0^2/T0], tau_e [T0]
    (engine's effective_diffusion at the final <V>, S = 0, mean xi), prepare_*
    (the bed's statistics), bed_config_json, the engine's run statistics
    (wall_s over all segments).
    Raises DomainError / ConfigError for bad input, pendular.setups.RunFailed if
    the integration leaves the table or meets NaN.
    """
    from pendular.bridge.tables import get_table
    from pendular.io.results import make_dataset
    from pendular.transport import TransportParams

    check_range("T0", T0, 0.0, math.inf, lo_open=True, hi_open=True, unit="s")
    check_range("t_end", t_end, 0.0, math.inf, lo_open=True, hi_open=True, unit="T0")
    if model not in ("network", "meanfield"):
        raise ConfigError(f"model = {model!r} is not one of network, meanfield")
    if beyond not in ("rupture", "error"):
        raise ConfigError(f"beyond = {beyond!r} is not one of rupture, error")
    params = TransportParams(theta_r=theta_r, theta_a=theta_a, C_meanfield=conductance, rtol=rtol, atol=atol)
    if bed.n_bridges == 0:
        raise DomainError("the bed has no bridges; nothing to run")
    t0 = _time.perf_counter()
    table = get_table(progress=progress) if table is None else table
    total0 = bed_liquid(bed)
    chk = check_bed(bed, table, theta_a)
    if chk.n_volume_outside:
        raise DomainError(f"{chk.n_volume_outside} bridges have V/xi^3 above the table's V_max = "
                          f"{math.exp(table.x_max):g} R0^3")
    n_rupt = 0
    if chk.n_beyond_exact:
        if beyond == "error":
            raise DomainError(f"{chk.n_beyond_exact} bridges lie beyond the exact rupture gap at theta_a = "
                              f"{math.degrees(theta_a):g} deg (largest S/S* = {chk.max_gap_ratio:.4g}); "
                              f"allowed: S <= S*; use beyond='rupture' to rupture them conserving liquid")
        bed, n_rupt = rupture_beyond(bed, table, theta_a)
    grid, ptimes = _grid(float(t_end), int(n_times), t_first, pdf_times)
    run = _run_with_ruptures(bed, table, params, model=model, integrator=integrator, t_end=float(t_end),
                             grid=grid, ptimes=ptimes, n_pdf_bins=n_pdf_bins, n_initial_bins=n_initial_bins,
                             conductance=conductance, total=total0, progress=progress, backend=backend,
                             threads=threads)
    obs, network, st, film, stats = run
    V0 = bed.V
    if save_state:
        ids = stats.pop("_ids")
        Vf = np.zeros(V0.size)
        Vf[ids] = st.V
        final = {k: np.zeros(V0.size) for k in ("beta", "theta", "P")}
        mode = np.zeros(V0.size, np.int8)
        for k in final:
            final[k][ids] = getattr(st, k)
        mode[ids] = st.mode
        obs.update({"V": Vf, "mode": mode, **final, "V0": V0, "S": bed.S, "xi": bed.xi,
                    "bead_i": bed.bridge_i.astype(np.int64), "bead_j": bed.bridge_j.astype(np.int64),
                    "alive": np.isin(np.arange(V0.size), ids).astype(np.int8)})
    else:
        stats.pop("_ids")
    attrs: dict[str, Any] = {
        "title": f"pendular set-up A {model} run on a prepared bed",
        "setup": "A", "pendular_version": __version__, "model": model, "integrator": integrator,
        "theta_r": float(theta_r), "theta_a": float(theta_a),
        "dtheta_deg": math.degrees(theta_a - theta_r), "T0_s": float(T0), "t_end": float(t_end),
        "n_bridges": int(V0.size), "n_bridges_final": network.n_bridges, "n_beads": network.n_beads,
        "mean_coordination": bed.to_network().mean_coordination(), "mean_volume": float(V0.mean()),
        "film_volume": film, "film_volume_initial": float(bed.film.sum()), "liquid_total": total0,
        "n_beyond_exact": chk.n_beyond_exact, "n_beyond_willett": chk.n_beyond_willett,
        "max_gap_ratio": chk.max_gap_ratio,
        "n_ruptured_beyond": n_rupt, "bed_config_json": json.dumps(bed.config, default=str),
        "units": "lengths R0, volumes R0^3, pressures gamma/R0, time T0 (time_s: s), angles rad",
        "created": _time.strftime("%Y-%m-%dT%H:%M:%SZ", _time.gmtime()),
    }
    for k, v in bed.stats.items():
        if isinstance(v, (bool, int, float, np.floating, np.integer)):
            attrs[f"prepare_{k}"] = v
    attrs.update({k: v for k, v in stats.items() if isinstance(v, (int, float, str))})
    # continuum estimate (SPEC section 3) at the mean final volume, contact (S = 0) and the mean xi
    from pendular.transport import effective_diffusion

    de = effective_diffusion(table, float(st.V.mean()), theta_r, theta_a, N_c=attrs["mean_coordination"], d=3,
                             C=conductance, xi=float(np.mean(bed.xi)))
    attrs["D_e"], attrs["tau_e"] = float(de.D_e), float(de.tau_e)
    attrs["liquid_drift_run"] = (float(st.V.sum()) + film - total0) / total0
    attrs["setup_wall_s"] = _time.perf_counter() - t0 - float(stats.get("wall_s", 0.0))
    ds = make_dataset(obs, attrs, extra_meta=EXTRA_VARIABLES)
    ds = ds.assign_coords(time_s=("time", ds["time"].values * T0, {"units": "s", "long_name": "physical time"}),
                          pdf_time_s=("pdf_time", ds["pdf_time"].values * T0,
                                      {"units": "s", "long_name": "physical time of the volume PDF"}))
    return ds


#: Bridges with S / S*(V, theta) above this rupture together with the one the engine stopped at.
FOLD_RATIO = 0.999


class _Recorder:
    """Observables on the output grid over the *original* bridges (ruptured ones count V = 0 in bins)."""

    def __init__(self, V0, film0, total, grid, ptimes, n_pdf_bins, n_initial_bins):
        from pendular.analysis import observables as ob

        self.ob = ob
        self.total = total
        self.grid = np.concatenate([[0.0], grid])
        self.ptimes = list(ptimes)
        self.edges = np.geomspace(float(V0.min()) * 0.5, float(V0.max()) * 2.0, n_pdf_bins + 1)
        self.iedges, self.label = ob.initial_volume_bins(V0, n_initial_bins)
        self.n0 = V0.size
        self.rows, self.binned, self.pdf, self.tmean, self.tcount, self.pdf_t = [], [], [], [], [], []
        self.k = 0  # next grid index to record
        self.ids = np.arange(V0.size)
        self.film = film0

    def __call__(self, t, st):
        if self.k >= self.grid.size or not math.isclose(t, self.grid[self.k], rel_tol=1e-9, abs_tol=1e-300):
            return  # a segment start after a rupture is not an output time
        self.k += 1
        ob = self.ob
        row = ob.summary(st.V, st.P, st.theta, st.mode, None)
        film = float(self.film.sum())
        row["volume_drift"] = (row["total_V"] + film - self.total) / self.total
        row["n_alive"] = st.V.size
        row["film_V"] = film
        self.rows.append(row)
        Vfull = np.zeros(self.n0)
        Vfull[self.ids] = st.V
        self.binned.append(ob.binned_mean_volume(Vfull, self.label, self.iedges.size - 1)[0])
        while self.ptimes and math.isclose(self.ptimes[0], t, rel_tol=1e-9, abs_tol=1e-300):
            self.ptimes.pop(0)
            self.pdf_t.append(t)
            self.pdf.append(ob.volume_pdf(st.V, self.edges))
            m, c = ob.theta_vs_volume(st.V, st.theta, self.edges)
            self.tmean.append(m)
            self.tcount.append(c)

    def data(self) -> dict[str, np.ndarray]:
        names = list(self.ob.SCALARS) + ["n_alive", "film_V"]
        out = {k: np.array([r[k] for r in self.rows]) for k in names}
        out.update({
            "time": self.grid[: len(self.rows)], "pdf_time": np.array(self.pdf_t), "volume_edge": self.edges,
            "volume": np.sqrt(self.edges[1:] * self.edges[:-1]), "volume_pdf": np.array(self.pdf),
            "theta_vs_V": np.array(self.tmean), "theta_count": np.array(self.tcount),
            "binned_mean_V": np.array(self.binned), "initial_bin_lo": self.iedges[:-1],
            "initial_bin_hi": self.iedges[1:],
            "initial_bin_count": np.bincount(self.label, minlength=self.iedges.size - 1)})
        return out


def _run_with_ruptures(bed, table, params, *, model, integrator, t_end, grid, ptimes, n_pdf_bins,
                       n_initial_bins, conductance, total, progress, backend, threads):
    """Integrate in segments; a bridge that drains beyond its exact rupture gap ruptures (agitation rule).

    The engine stops with an IntegrationError at the last good state before a
    bridge would leave the table ("left the bridge table", naming it, or "step
    size underflow" as the steps shrink toward the bridge's rupture fold, where
    dP/dV diverges; then the bridge with the largest S/S* is taken). If that
    bridge is at its rupture gap (S >= 0.98 S*(V, theta)) it ruptures physically: its liquid
    goes to the bridges on its two beads, the network is rebuilt without it and
    the run goes on from that time. Anything else is a RunFailed.
    Returns (observables, final network, final state, film volume, stats).
    """
    from pendular.hysteresis import trial_state
    from pendular.setups import RunFailed
    from pendular.transport import IntegrationError, TransportState, initial_state, simulate

    bi, bj = bed.bridge_i.copy(), bed.bridge_j.copy()
    S, xi = bed.S.copy(), bed.xi.copy()
    film = bed.film.astype(np.float64).copy()
    rec = _Recorder(bed.V, film, total, grid, ptimes, n_pdf_bins, n_initial_bins)
    ids = np.arange(bed.V.size)
    net = bed.to_network(conductance=conductance)
    if not (np.array_equal(net.bead_a, bi) and np.array_equal(net.bead_b, bj)):
        raise DomainError("bed bridges are not sorted by (i, j); the network would reorder them")
    st = initial_state(net, table, params, volumes=bed.V, backend=backend)
    wall = 0.0
    n_rhs = n_steps = n_rej = 0
    ruptured: list[int] = []
    stats: dict[str, Any] = {}
    while True:
        w0 = _time.perf_counter()
        try:
            res = simulate(net, st, params, table=table, model=model, integrator=integrator, t_end=t_end,
                           output_times=grid, pdf_times=[], n_pdf_bins=2, n_initial_bins=1,
                           observers=(rec,), progress=progress, backend=backend, threads=threads)
        except IntegrationError as exc:
            wall += _time.perf_counter() - w0
            good = exc.state
            if good is None:
                raise RunFailed(f"set-up A run stopped at t = {exc.t:.6g} T0: {exc.reason}") from None
            # the engine names the bridge (left the table) or not (step size underflow while a bridge
            # approaches its rupture fold): rupture the bridge closest to its exact rupture gap
            Sk, xk = S[ids], xi[ids]
            ratio = Sk / _exact_gap(table, good.V, xk, good.theta)
            q = int(exc.index) if exc.index >= 0 else int(np.argmax(ratio))
            if not ratio[q] >= 0.98:
                raise RunFailed(f"set-up A run stopped at t = {exc.t:.6g} T0, bridge {ids[q]} (V = "
                                f"{good.V[q]:.4g}, S = {Sk[q]:.4g}, S/S* = {ratio[q]:.4g}): {exc.reason}") from None
            n_rhs += good.n_rhs
            n_steps += good.n_steps
            n_rej += good.n_rejected
            # bridges within 0.1 % of their rupture gap rupture with it: at the fold dP/dV diverges and
            # the adaptive steps would crawl toward each of them in turn (they rupture within round-off time)
            qs = [q] + [int(k) for k in np.flatnonzero(ratio >= FOLD_RATIO) if k != q]
            keep = np.ones(ids.size, bool)
            Vn = good.V.copy()
            got = []
            for k in qs:
                ruptured.append(int(ids[k]))
                got.append(_rupture_one(bi[ids], bj[ids], Vn, keep, film, k))
            got = np.unique(np.concatenate(got)) if got else np.zeros(0, np.int64)
            got = got[keep[got]]
            beta, theta, mode, P = good.beta.copy(), good.theta.copy(), good.mode.copy(), good.P.copy()
            for r in got:  # the receivers' contact lines respond to the jump in V (return mapping)
                m, b, th, p, status = trial_state(table, Vn[r], S[ids[r]], xi[ids[r]], beta[r], theta[r],
                                                  params.theta_r, params.theta_a)
                if status != 0:
                    raise RunFailed(f"bridge {ids[r]} receiving liquid from a rupture left the table "
                                    f"(status {status})")
                mode[r], beta[r], theta[r], P[r] = m, b, th, p
            ids = ids[keep]
            rec.ids = ids
            net = _network(bed, ids, conductance)
            st = TransportState(Vn[keep], beta[keep], theta[keep], mode[keep], P[keep], t=good.t, h=0.0)
            continue
        wall += _time.perf_counter() - w0
        break
    stats.update({k: v for k, v in res.stats.items() if isinstance(v, (int, float, str)) and k != "n_bridges"})
    stats["rhs_evaluations"] = int(stats.get("rhs_evaluations", 0)) + n_rhs
    stats["n_steps"] = int(stats.get("n_steps", 0)) + n_steps
    stats["n_rejected"] = int(stats.get("n_rejected", 0)) + n_rej
    stats["wall_s"] = wall  # all segments, compilation included
    stats["bridge_steps_per_s"] = float(bed.V.size) * stats["rhs_evaluations"] / wall if wall > 0 else 0.0
    stats["n_ruptured_run"] = len(ruptured)
    stats["n_segments"] = len(ruptured) + 1
    stats["_ids"] = ids
    return rec.data(), net, res.state, float(film.sum()), stats


def _network(bed, ids, conductance):
    from pendular.network.core import make_network

    return make_network(bed.bridge_i[ids], bed.bridge_j[ids], bed.n_beads, S=bed.S[ids], xi=bed.xi[ids],
                        conductance=conductance, box=bed.box, periodic=bed.periodic)


def run_bed_file(bed_path, out_path=None, *, theta_r_deg: float, theta_a_deg: float, t_end: float,
                 **options: Any) -> xr.Dataset:
    """CLI edge of :func:`run_bed`: read a bed file (``pendular prepare`` output), angles in degrees,
    write the results to ``out_path`` (netCDF, atomically) if given; returns the Dataset."""
    from pendular.io.packings import read_prepared
    from pendular.io.results import write_results

    check_range("theta_r_deg", theta_r_deg, 0.0, 90.0, hi_open=True, unit="deg")
    check_range("theta_a_deg", theta_a_deg, theta_r_deg, 90.0, hi_open=True, unit="deg")
    if out_path is not None:
        from pendular.config import check_output_writable

        check_output_writable(str(out_path))
    bed = read_prepared(bed_path)
    ds = run_bed(bed, theta_r=math.radians(theta_r_deg), theta_a=math.radians(theta_a_deg), t_end=t_end,
                 **options)
    ds.attrs["bed_path"] = str(bed_path)
    if out_path is not None:
        write_results(ds, out_path)
    return ds


#: Keys of the ``[run]`` section of a set-up A experiment config (defaults: the paper's values).
RUN_DEFAULTS: dict[str, Any] = {"theta_r_deg": 7.0, "dtheta_deg": [25.0, 0.0], "t_end": 100.0, "T0_s": PAPER_T0,
                                "n_times": 40, "models": ["network", "meanfield"], "r_pol": [0.5, 0.6, 0.8, 1.0],
                                "rtol": 1e-4}


def load_experiment(path, *, prepare: dict[str, Any] | None = None, run: dict[str, Any] | None = None):
    """Read a set-up A experiment config: ``[prepare]`` (PrepareConfig keys) and ``[run]`` (RUN_DEFAULTS keys).

    ``prepare`` / ``run``: overrides (None values ignored). Unknown sections or
    keys are ConfigErrors naming them. Returns (PrepareConfig, run dict).
    """
    import tomllib
    from pathlib import Path

    from pendular.particles.prepare import PrepareConfig

    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"cannot read config {str(path)!r}: {exc}") from exc
    extra = set(data) - {"prepare", "run"}
    if extra:
        raise ConfigError(f"unknown section(s) {sorted(extra)} in {str(path)!r}; allowed: prepare, run")
    p = dict(data.get("prepare", {}))
    p.update({k: v for k, v in (prepare or {}).items() if v is not None})
    r = dict(RUN_DEFAULTS)
    given = dict(data.get("run", {}))
    given.update({k: v for k, v in (run or {}).items() if v is not None})
    bad = set(given) - set(RUN_DEFAULTS)
    if bad:
        raise ConfigError(f"unknown key(s) {sorted(bad)} in [run]; allowed: {sorted(RUN_DEFAULTS)}")
    r.update(given)
    check_range("run.theta_r_deg", r["theta_r_deg"], 0.0, 85.0, unit="deg")
    check_range("run.t_end", r["t_end"], 0.0, math.inf, lo_open=True, hi_open=True, unit="T0")
    check_range("run.T0_s", r["T0_s"], 0.0, math.inf, lo_open=True, hi_open=True, unit="s")
    for d in r["dtheta_deg"]:
        check_range("run.dtheta_deg", d, 0.0, 85.0 - r["theta_r_deg"], unit="deg")
    for m in r["models"]:
        if m not in ("network", "meanfield"):
            raise ConfigError(f"run.models contains {m!r}; allowed: network, meanfield")
    return PrepareConfig.from_dict(p), r


def prepared_bed(cfg, path=None, *, progress: bool = False):
    """The bed of ``cfg``: read from ``path`` if it exists and was made with the same config, else prepare
    it (and write it to ``path`` if given)."""
    from dataclasses import asdict
    from pathlib import Path

    from pendular.io.packings import read_prepared
    from pendular.particles.prepare import prepare

    if path is not None and Path(path).is_file():
        bed = read_prepared(path)
        if bed.config == asdict(cfg):
            return bed
    bed = prepare(cfg, progress=progress)
    if path is not None:
        bed.save(path)
    return bed
