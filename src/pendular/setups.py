"""Set-up B runs from a configuration: lattice, initial state, engine call, results.

This module is the only place where the run layer (config, results files,
CLI, experiments) talks to the transport engine, and only through the
public names of :mod:`pendular.transport` (``simulate``, ``initial_state``,
``TransportParams``, ``INTEGRATORS``, ``effective_diffusion``, ``bench``) and
``bridge.tables.get_table`` (docs/DESIGN.md "Run layer"). Everything else
here is bookkeeping: time grids, Dataset attributes, the JSON summary, sweeps.
"""

from __future__ import annotations

import math
import os
import time as _time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from pendular import __version__
from pendular.config import RunConfig, check_output_writable, config_to_toml, replace_options
from pendular.errors import ConfigError, PendularError
from pendular.io.checkpoint import Checkpoint
from pendular.io.results import make_dataset, write_results

__all__ = [
    "integrator_names",
    "output_times",
    "pdf_times",
    "build_network",
    "run_config",
    "summary",
    "run_sweep",
    "late_sigma_v2",
    "bench",
]

Log = Callable[[str], None]


def _quiet(_: str) -> None:
    return None


# ---------------------------------------------------------------------------
# grids and network
# ---------------------------------------------------------------------------

def output_times(cfg: RunConfig) -> np.ndarray:
    """Output grid [T0]: t = 0, n_times - 1 log-spaced times from t_first to t_end, and the PDF times."""
    o = cfg.output
    t_end = cfg.integrator.t_end
    grid = np.geomspace(o.t_first, t_end, o.n_times - 1)
    grid[-1] = t_end  # exactly, not to round-off
    return np.unique(np.concatenate([[0.0], grid, np.asarray(o.pdf_times, dtype=float)]))


def pdf_times(cfg: RunConfig) -> np.ndarray:
    """Times [T0] of the volume PDFs: the configured ones, or 0 and 4 log-spaced grid times."""
    if cfg.output.pdf_times:
        return np.array(sorted(set(cfg.output.pdf_times)), dtype=float)
    t = output_times(cfg)
    idx = np.unique(np.round(np.linspace(0, t.size - 1, 5)).astype(int))
    return t[idx]


def build_network(cfg: RunConfig):
    """The set-up B bridge network of ``cfg`` (periodic cubic lattice, uniform conductance)."""
    from pendular.network import cubic_lattice

    if cfg.network.kind != "cubic":  # pragma: no cover - config validation allows only "cubic"
        raise ConfigError(f"network.kind = {cfg.network.kind!r}; allowed: 'cubic'")
    return cubic_lattice(cfg.network.L, conductance=cfg.transport.conductance)


# ---------------------------------------------------------------------------
# engine adapter (the only code that calls the transport engine)
# ---------------------------------------------------------------------------

def integrator_names() -> list[str]:
    """Names of the integrators registered in the transport engine."""
    from pendular.transport import INTEGRATORS

    return sorted(INTEGRATORS)


_SERIES = {  # engine series name -> results variable name (same names where possible)
    "mean_V": "mean_V", "mean_P": "mean_P", "sigma_v2": "sigma_v2", "sigma_p2": "sigma_p2",
    "total_V": "total_V", "volume_drift": "volume_drift", "V_min": "V_min", "V_max": "V_max",
    "fraction_advancing": "fraction_advancing", "fraction_pinned": "fraction_pinned",
    "fraction_receding": "fraction_receding", "mean_theta": "mean_theta",
}

#: Config keys a restart may change (how the run executes and where it writes, not the physics).
RESTART_MUTABLE = {"output": {"path", "checkpoint", "checkpoint_every", "save_state"},
                   "runtime": {"threads", "progress"}}


def _check_restart_compatible(cfg: RunConfig, saved: RunConfig) -> None:
    from pendular.config import config_to_dict

    new, old = config_to_dict(cfg), config_to_dict(saved)
    for sec, keys in old.items():
        for k, v in keys.items():
            if new[sec][k] != v and k not in RESTART_MUTABLE.get(sec, set()):
                raise ConfigError(f"{sec}.{k} = {new[sec][k]!r} differs from the checkpoint's {v!r}; "
                                  f"a restart continues the same run (it may change only "
                                  f"output.path/checkpoint/checkpoint_every/save_state, runtime.threads/progress)")


def _set_threads(n: int) -> None:
    import numba

    numba.set_num_threads(min(int(n), numba.config.NUMBA_NUM_THREADS))


def _simulate(cfg: RunConfig, network: Any, times: np.ndarray, ptimes: np.ndarray,
              restart: Checkpoint | None, log: Log) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Call the engine; return (observables by results-variable name, run attributes)."""
    from pendular.bridge.tables import get_table
    from pendular.io.checkpoint import save_checkpoint
    from pendular.transport import IntegrationError, TransportParams, initial_state, simulate

    h, it = cfg.hysteresis, cfg.integrator
    params = TransportParams(theta_r=h.theta_r, theta_a=h.theta_a, C_meanfield=cfg.transport.conductance,
                             rtol=it.rtol, atol=it.atol if it.atol > 0 else None)
    _set_threads(cfg.runtime.threads)
    table = get_table(progress=cfg.runtime.progress)
    meta = {"config_toml": config_to_toml(cfg), "pendular_version": __version__}
    ck_path = cfg.output.checkpoint

    def checkpoint_cb(payload: dict[str, Any]) -> None:
        save_checkpoint(ck_path, payload, meta)

    if restart is None:
        state = initial_state(network, table, params, mean_volume=cfg.liquid.mean_volume,
                              seed=cfg.runtime.seed, backend=cfg.runtime.backend)
        resume = None
    else:
        state, resume = None, restart.data
        log(f"restart from t = {float(resume['state']['t']):.6g} T0")
    de = _effective_diffusion(cfg, network, table, params)
    if de is not None:
        log(f"D_e = {de[0]:.6g} R0^2/T0, tau_e = {de[1]:.6g} T0")
    try:
        res = simulate(network, state, params, table=table, model=cfg.transport.model,
                       integrator=it.name, t_end=it.t_end, output_times=times[1:], pdf_times=ptimes,
                       n_pdf_bins=cfg.output.n_volume_bins, n_initial_bins=cfg.output.n_initial_bins,
                       checkpoint_every=cfg.output.checkpoint_every if ck_path else None,
                       checkpoint_cb=checkpoint_cb if ck_path else None, resume=resume,
                       progress=cfg.runtime.progress, backend=cfg.runtime.backend)
    except IntegrationError as exc:
        where = f"; last good state in checkpoint {ck_path!r}" if ck_path else ""
        raise RunFailed(f"run stopped at t = {exc.t:.6g} T0, bridge {exc.index}: {exc.reason}{where}") from None
    obs: dict[str, np.ndarray] = {"time": res.t}
    for k, name in _SERIES.items():
        if k in res.series:
            obs[name] = res.series[k]
    edges, iedges = res.pdf_edges, res.init_edges
    obs.update({
        "pdf_time": res.pdf_t, "volume_edge": edges, "volume": np.sqrt(edges[1:] * edges[:-1]),
        "volume_pdf": res.pdf, "theta_vs_V": res.theta_mean, "theta_count": res.theta_count,
        "binned_mean_V": res.binned_V, "initial_bin_lo": iedges[:-1], "initial_bin_hi": iedges[1:],
        "initial_bin_count": res.init_count,
    })
    if cfg.output.save_state:
        st = res.state
        obs.update({"V": st.V, "beta": st.beta, "theta": st.theta, "mode": st.mode, "P": st.P})
    attrs = {k: v for k, v in res.stats.items() if isinstance(v, (int, float, str))}
    attrs["n_steps_total"] = int(res.state.n_steps)
    if de is not None:
        attrs["D_e"], attrs["tau_e"] = de
    return obs, attrs


def _effective_diffusion(cfg: RunConfig, network: Any, table: Any, params: Any) -> tuple[float, float] | None:
    """(D_e [R0^2/T0], tau_e [T0]) from the engine at V_inf = <V> (conserved), or None if unavailable."""
    try:
        from pendular.transport import effective_diffusion
    except ImportError:  # an engine without it: the run goes on, the file says so
        return None
    de = effective_diffusion(table, cfg.liquid.mean_volume, params.theta_r, params.theta_a,
                             N_c=network.mean_coordination(), d=3, C=cfg.transport.conductance)
    return float(de.D_e), float(de.tau_e)


class RunFailed(PendularError):
    """A run met NaN/inf or left the bridge table (message: where, when, the checkpoint kept)."""


# ---------------------------------------------------------------------------
# runs
# ---------------------------------------------------------------------------

def run_config(cfg: RunConfig, *, restart: Checkpoint | None = None, log: Log = _quiet,
               write: bool = True) -> xr.Dataset:
    """Run set-up B as configured and (by default) write the results file; returns the Dataset.

    ``restart``: a loaded checkpoint of an earlier run of the same physics to
    continue. Validation (output paths, integrator name) happens before any
    work; the network, D_e and tau_e are printed through ``log``.
    """
    check_output_writable(cfg.output.path)
    if cfg.output.checkpoint:
        check_output_writable(cfg.output.checkpoint, "output.checkpoint")
    if restart is not None:
        from pendular.config import config_from_toml

        _check_restart_compatible(cfg, config_from_toml(restart.meta["config_toml"]))
    t0 = _time.perf_counter()
    network = build_network(cfg)
    times, ptimes = output_times(cfg), pdf_times(cfg)
    log(f"set-up B: L = {cfg.network.L}, {network.n_bridges} bridges, model = {cfg.transport.model}, "
        f"integrator = {cfg.integrator.name}, theta_r = {cfg.hysteresis.theta_r_deg:g} deg, "
        f"theta_a = {cfg.hysteresis.theta_a_deg:g} deg, <V> = {cfg.liquid.mean_volume:g} R0^3")
    obs, run_attrs = _simulate(cfg, network, times, ptimes, restart, log)
    h = cfg.hysteresis
    attrs: dict[str, Any] = {
        "title": "pendular set-up B network run",
        "pendular_version": __version__,
        "config_toml": config_to_toml(cfg),
        "seed": cfg.runtime.seed,
        "model": cfg.transport.model,
        "integrator": cfg.integrator.name,
        "n_bridges": network.n_bridges,
        "n_beads": network.n_beads,
        "mean_coordination": network.mean_coordination(),
        "theta_r": h.theta_r,
        "theta_a": h.theta_a,
        "dtheta_deg": h.dtheta_deg,
        "mean_volume": cfg.liquid.mean_volume,
        "t_end": cfg.integrator.t_end,
        "units": "lengths R0, volumes R0^3, pressures gamma/R0, time T0, angles rad",
        "created": _time.strftime("%Y-%m-%dT%H:%M:%SZ", _time.gmtime()),
    }
    attrs.update(run_attrs)
    attrs.setdefault("setup_wall_s", _time.perf_counter() - t0 - float(attrs.get("wall_s", 0.0)))
    ds = make_dataset(obs, attrs)
    if write:
        write_results(ds, cfg.output.path)
        log(f"wrote {cfg.output.path}")
    return ds


def summary(ds: xr.Dataset) -> dict[str, Any]:
    """The JSON summary of a run (final values, counters, series) from its results Dataset.

    ``bridge_steps_per_s`` = n_bridges * rhs_evaluations / wall_s of the
    integration loop, as the engine reports it (set-up and table loading excluded).
    """
    a = ds.attrs
    wall = float(a.get("wall_s", float("nan")))
    n = int(a["n_bridges"])
    rhs = int(a.get("rhs_evaluations", 0))

    def last(name: str) -> float:
        return float(ds[name].values[-1])

    out: dict[str, Any] = {
        "n_bridges": n,
        "t_end": float(ds["time"].values[-1]),
        "sigma_v2": last("sigma_v2"),
        "sigma_p2": last("sigma_p2"),
        "volume_drift": last("volume_drift"),
        "fraction_advancing": last("fraction_advancing"),
        "fraction_pinned": last("fraction_pinned"),
        "fraction_receding": last("fraction_receding"),
        "rhs_evaluations": rhs,
        "wall_s": wall,
        # the engine's figure counts only this run's evaluations (a restart excludes the earlier part)
        "bridge_steps_per_s": float(a["bridge_steps_per_s"]) if "bridge_steps_per_s" in a
        else ((n * rhs / wall) if wall > 0 else float("nan")),
        "D_e": float(a.get("D_e", float("nan"))),
        "tau_e": float(a.get("tau_e", float("nan"))),
        "model": str(a.get("model", "")),
        "integrator": str(a.get("integrator", "")),
        "theta_r_deg": math.degrees(float(a["theta_r"])),
        "theta_a_deg": math.degrees(float(a["theta_a"])),
        "seed": int(a.get("seed", -1)),
        "series": {
            "t": ds["time"].values.tolist(),
            "sigma_v2": ds["sigma_v2"].values.tolist(),
            "sigma_p2": ds["sigma_p2"].values.tolist(),
        },
    }
    if "config_toml" in a:
        from pendular.config import config_from_toml

        out["out"] = config_from_toml(a["config_toml"]).output.path
    return out


def late_sigma_v2(ds: xr.Dataset, fraction: float = 0.0) -> float:
    """Late-time sigma_v^2: the value at t_end (fraction = 0) or the mean over the last grid fraction."""
    v = np.asarray(ds["sigma_v2"].values)
    if fraction <= 0.0:
        return float(v[-1])
    k = max(1, int(round(fraction * v.size)))
    return float(v[-k:].mean())


def run_sweep(base: RunConfig, dtheta_deg: Sequence[float], models: Sequence[str],
              out_dir: str | os.PathLike[str], *, log: Log = _quiet, **options: Any) -> dict[str, Any]:
    """Runs for each dtheta (theta_a = theta_r + dtheta) and model; writes files, figures, the fit.

    Returns a JSON-ready dict: dtheta_deg, late sigma_v2 per model, the fitted
    power law sigma_v2_late ~ dtheta^exponent (network runs, dtheta > 0) and the paths.
    """
    from pendular.analysis.plots import fit_power_law, plot_sweep, plot_variances

    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    names = integrator_names()
    cfg0 = replace_options(base, integrators=names, **options)
    theta_r = cfg0.hysteresis.theta_r_deg
    # Validate every run's configuration before the first one starts.
    cfgs = []
    for model in models:
        for dth in dtheta_deg:
            path = d / f"{model}_dtheta{dth:g}.nc"
            cfgs.append(replace_options(cfg0, integrators=names, theta_a=theta_r + dth, model=model,
                                        out=str(path)))
    for c in cfgs:
        check_output_writable(c.output.path)
    late: dict[str, list[float]] = {m: [] for m in models}
    datasets = []
    for c in cfgs:
        log(f"sweep: {c.transport.model} dtheta = {c.hysteresis.dtheta_deg:g} deg")
        ds = run_config(c, log=log)
        datasets.append(ds)
        late[c.transport.model].append(late_sigma_v2(ds))
    fit_model = "network" if "network" in late else models[0]
    result: dict[str, Any] = {"theta_r_deg": theta_r, "dtheta_deg": list(dtheta_deg),
                              "sigma_v2_late": late, "fit_model": fit_model,
                              "files": [c.output.path for c in cfgs]}
    fit = None
    try:
        fit = fit_power_law(dtheta_deg, late[fit_model])
        result.update(exponent=fit.exponent, exponent_stderr=fit.exponent_stderr,
                      prefactor=fit.prefactor, fit_points=fit.n_points)
        log(f"sweep: sigma_v2(late) ~ dtheta^{fit.exponent:.3f} +- {fit.exponent_stderr:.3f} "
            f"({fit.n_points} points, dtheta in deg)")
    except ValueError as exc:
        log(f"sweep: no power-law fit: {exc}")
    plot_variances(datasets, d / "variances.png")
    plot_sweep(dtheta_deg, late[fit_model], fit, d / "sigma_v2_late_vs_dtheta.png")
    result["figures"] = [str(d / "variances.png"), str(d / "sigma_v2_late_vs_dtheta.png")]
    return result


def bench(*, L: int = 100, repeats: int = 5, threads: int | None = None,
          integrator: str = "rkc", backend: str = "numba") -> dict[str, Any]:
    """The engine's throughput benchmark on the L^3 lattice (``pendular.transport.bench``).

    Keys include bridge_steps_per_s (full flux evaluation: hysteresis trial with
    table lookups + bead sums + stage update) and bytes_per_bridge.
    """
    from pendular.transport import bench as engine_bench

    if integrator not in integrator_names():
        from pendular.config import check_integrator

        check_integrator(integrator, integrator_names())
    return dict(engine_bench(L, repeats=repeats, integrator=integrator, backend=backend, threads=threads))
