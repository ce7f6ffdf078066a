"""Runs from a configuration: config -> network source -> :class:`Simulation` -> results file.

This is the only code between a :class:`pendular.config.RunConfig` (from a TOML
file or CLI options) and the engine; the CLI and the experiments call
:func:`run_config`. Every kind of network goes the same way: the set-up B
lattice, an imported packing (CSV, LAMMPS/LIGGGHTS dump), a prepared bed file
and a bed prepared on the fly from the ``[prepare]`` section.

Bridges on a packing: every pair of beads whose surfaces are closer than
``network.bridge_gap`` (default 0: touching, or overlapping within
``network.overlap_tolerance`` of the smaller radius) carries a bridge with its
own gap S = max(gap, 0) and Derjaguin factor xi. Initial volumes are drawn
from the exponential pdf (``liquid.mean_volume``, ``runtime.seed``), every
contact line advancing at theta_a; bridges whose volume is too small to span
their gap rupture before the run with the paper's liquid rule (counted in
``n_ruptured``). A prepared bed brings its own bridges, volumes and films
(``liquid.distribution = "bed"``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from pendular.errors import ConfigError, DomainError
from pendular.simulation import ExponentialVolumes, Hysteresis, OutputGrid, Results, RunFailed, Simulation

__all__ = ["build_source", "prepared_bed", "bed_attrs", "output_grid", "simulation_from_config",
           "simulation_from_checkpoint", "run_config", "run_sweep", "late_sigma_v2", "bench", "integrator_names",
           "RESTART_MUTABLE", "RunFailed"]

Log = Callable[[str], None]


def _quiet(_: str) -> None:
    return None


def integrator_names() -> list[str]:
    """Names of the integrators registered in the transport engine."""
    from pendular.transport import INTEGRATORS

    return sorted(INTEGRATORS)


#: Config keys a restart may change (where it writes and how it executes, and a later t_end).
RESTART_MUTABLE = {"output": {"path", "checkpoint", "checkpoint_every", "save_state"},
                   "runtime": {"threads", "progress"}, "integrator": {"t_end"}}


#: Resident bytes per bridge of a lattice run (state, network, integrator work, recorder; the L = 200
#: run peaks at 97 B per bridge today, see the performance issue) used to refuse runs that cannot fit.
BYTES_PER_BRIDGE = 100


def _available_memory() -> int | None:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def check_memory(n_bridges: int, what: str) -> None:
    """Refuse a run whose estimated memory exceeds the available memory, naming both."""
    need = n_bridges * BYTES_PER_BRIDGE
    avail = _available_memory()
    if avail is not None and need > avail:
        L_fit = int((avail / BYTES_PER_BRIDGE / 3) ** (1 / 3))
        raise DomainError(f"{what} needs about {need / 1e9:.3g} GB ({n_bridges:.3g} bridges at about "
                          f"{BYTES_PER_BRIDGE} B each); {avail / 1e9:.3g} GB are available here "
                          f"(a lattice up to about L = {L_fit} fits)")


# ---------------------------------------------------------------------------------- sources
def build_source(cfg, *, log: Log = _quiet, bed=None) -> dict[str, Any]:
    """The network of ``cfg`` and what comes with it.

    ``bed``: an already prepared bed to use for ``network.source`` = "bed"/"prepare" (a sweep
    runs several configurations on one bed) instead of reading or preparing it again.

    Returns a dict with ``network``, ``volumes`` (None: draw), ``films`` (None or (beads,)),
    ``attrs`` (source, R0, ... for the results file) and ``bed`` (a PreparedBed or None).
    """
    net_cfg = cfg.network
    src = net_cfg.source
    attrs: dict[str, Any] = {"network_source": src}
    if src not in ("bed", "prepare"):
        bed = None      # a bed is the network only for those sources
    if src == "lattice":
        from pendular.network import cubic_lattice

        check_memory(3 * net_cfg.L ** 3, f"L = {net_cfg.L}")
        network = cubic_lattice(net_cfg.L, conductance=cfg.transport.conductance)
        attrs["L"] = int(net_cfg.L)
        log(f"set-up B: cubic lattice L = {net_cfg.L}, {network.n_bridges} bridges")
    elif src == "packing":
        from pendular.io.packings import read_packing
        from pendular.network import network_from_packing

        pk = read_packing(net_cfg.path, format=net_cfg.format,
                          length_unit=net_cfg.length_unit if net_cfg.length_unit > 0 else None,
                          overlap_tolerance=net_cfg.overlap_tolerance, frame=net_cfg.frame)
        network = network_from_packing(pk, bridge_gap=net_cfg.bridge_gap, conductance=cfg.transport.conductance)
        attrs.update({"source": str(net_cfg.path), "R0": float(pk.R0)})
        log(f"packing {net_cfg.path}: {pk.n_beads} beads, {network.n_bridges} bridges "
            f"(gap <= {net_cfg.bridge_gap:g} R0), lengths in R0 = {pk.R0:g} file units")
    elif src in ("bed", "prepare"):
        bed = _bed(cfg, log) if bed is None else bed
        network = bed.to_network(conductance=cfg.transport.conductance)
        attrs["source"] = str(net_cfg.path) if net_cfg.path else "prepare"
        attrs.update(bed_attrs(bed))
        log(f"bed {attrs['source']}: {bed.n_beads} beads, {bed.n_bridges} bridges")
    else:  # pragma: no cover - the schema allows only the four
        raise ConfigError(f"network.source = {src!r} is not one of lattice, packing, bed, prepare")
    volumes = films = None
    if cfg.liquid.distribution == "bed":
        if bed is None:
            raise ConfigError("liquid.distribution = 'bed' needs network.source = 'bed' or 'prepare'")
        volumes, films = bed.V, bed.film
    return {"network": network, "volumes": volumes, "films": films, "attrs": attrs, "bed": bed}


def bed_attrs(bed) -> dict[str, Any]:
    """Results-file attributes of a prepared bed: R0 [m], bed_config_json and prepare_<stat> (its statistics)."""
    import json

    attrs: dict[str, Any] = {}
    if "R0_m" in getattr(bed, "stats", {}):
        attrs["R0"] = float(bed.stats["R0_m"])
    attrs["bed_config_json"] = json.dumps(bed.config, default=str)
    for k, v in bed.stats.items():
        if isinstance(v, (bool, int, float, np.floating, np.integer)):
            attrs[f"prepare_{k}"] = v
    return attrs


def _bed(cfg, log: Log):
    """The prepared bed of ``cfg``: read from network.path, or prepared (and cached there)."""
    from pendular.io.beds import read_bed

    path = cfg.network.path
    if cfg.network.source == "bed":
        return read_bed(path)
    return prepared_bed(cfg.prepare, path or None, progress=cfg.runtime.progress, log=log)


def prepared_bed(cfg, path: str | os.PathLike[str] | None = None, *, progress: bool = False,
                 log: Log = _quiet):
    """The bed that ``cfg`` prepares: read from ``path`` if that file exists and was made with the same
    configuration, else prepared (and written to ``path`` if given).

    ``cfg``: a :class:`pendular.particles.prepare.PrepareConfig`, a ``[prepare]`` section
    (:class:`pendular.config.schema.PrepareSection`) or a :class:`RunConfig` (its ``[prepare]``).
    A file made with another configuration is replaced.
    """
    from dataclasses import asdict

    from pendular.io.beds import read_bed
    from pendular.particles.prepare import prepare

    if hasattr(cfg, "prepare") and hasattr(cfg, "network"):   # a RunConfig
        cfg = cfg.prepare
    pcfg = cfg.to_prepare_config() if hasattr(cfg, "to_prepare_config") else cfg
    if path and Path(path).is_file():
        bed = read_bed(path)
        if bed.config == asdict(pcfg):
            log(f"using the prepared bed {path} (same [prepare] section)")
            return bed
        log(f"the bed {path} was prepared with another configuration; preparing it again")
    log(f"preparing a bed of {pcfg.n_beads} beads ({pcfg.cycles} cycles)")
    bed = prepare(pcfg, progress=progress)
    if path:
        bed.save(path)
    return bed


def output_grid(cfg) -> OutputGrid:
    """The :class:`OutputGrid` of ``cfg``'s ``[output]`` section."""
    o = cfg.output
    return OutputGrid(n_times=o.n_times, t_first=o.t_first, pdf_times=tuple(o.pdf_times),
                      n_volume_bins=o.n_volume_bins, n_initial_bins=o.n_initial_bins,
                      theta_class=math.radians(o.theta_class_deg))


# ---------------------------------------------------------------------------------- engine
def _table(cfg):
    from pendular.bridge.tables import PRESETS, get_table

    return get_table(PRESETS[cfg.table.preset], progress=cfg.runtime.progress)


def simulation_from_config(cfg, *, log: Log = _quiet, table=None, bed=None,
                           attrs: dict[str, Any] | None = None) -> Simulation:
    """The :class:`Simulation` that ``cfg`` describes (before any step).

    ``table``: a loaded table (default: ``cfg.table.preset``); ``bed``: see :func:`build_source`;
    ``attrs``: extra results-file attributes, applied last.
    """
    from pendular.config import config_to_toml

    source = build_source(cfg, log=log, bed=bed)
    volumes = source["volumes"]
    if volumes is None:
        volumes = ExponentialVolumes(mean=cfg.liquid.mean_volume, seed=cfg.runtime.seed)
    h = cfg.hysteresis
    it = cfg.integrator
    all_attrs = dict(source["attrs"])
    all_attrs.update({"config_toml": config_to_toml(cfg), "seed": int(cfg.runtime.seed),
                      "output_path": str(cfg.output.path), "t_end": float(it.t_end)})
    all_attrs.update(attrs or {})
    return Simulation(source["network"], Hysteresis(h.theta_r, h.theta_a), volumes=volumes,
                      films=source["films"], model=cfg.transport.model, integrator=it.name,
                      table=table if table is not None else _table(cfg), backend=cfg.runtime.backend,
                      rtol=it.rtol, atol=it.atol if it.atol > 0 else None, rupture=cfg.events.rupture,
                      beyond=cfg.events.beyond, T0=cfg.output.T0_s, attrs=all_attrs)


def _check_restart_compatible(cfg, saved) -> None:
    from pendular.config import config_to_dict

    new, old = config_to_dict(cfg), config_to_dict(saved)
    for sec, keys in old.items():
        if not isinstance(keys, dict):
            continue
        for k, v in keys.items():
            nv = new.get(sec, {}).get(k)
            if nv != v and k not in RESTART_MUTABLE.get(sec, set()):
                raise ConfigError(f"{sec}.{k} = {nv!r} differs from the checkpoint's {v!r}; a restart continues "
                                  f"the same run (it may change only output.path/checkpoint/checkpoint_every/"
                                  f"save_state, runtime.threads/progress and a later integrator.t_end)")


def simulation_from_checkpoint(path, cfg=None, *, log: Log = _quiet, table=None, source: str | None = None):
    """(Simulation continued from a checkpoint file or loaded Checkpoint, its config): the config stored in it,
    or ``cfg`` if given (it must describe the same physics, see :data:`RESTART_MUTABLE`)."""
    from pendular.config import config_from_toml
    from pendular.io.checkpoint import Checkpoint, load_checkpoint

    ck = path if isinstance(path, Checkpoint) else load_checkpoint(path)
    try:
        saved = config_from_toml(ck.meta["config_toml"], integrators=integrator_names(), source=str(path))
    except (KeyError, TypeError):
        raise ConfigError(f"checkpoint {str(path)!r} carries no run configuration (config_toml); "
                          f"it was not written by `pendular run`") from None
    if cfg is None:
        cfg = saved
    else:
        _check_restart_compatible(cfg, saved)
    sim = simulation_from_config(cfg, log=log, table=table)
    sim.resume(ck.data, source=f"checkpoint {source or str(path)!r}")
    log(f"restart from t = {float(sim.state.t):.6g} T0 ({sim.recorder.n_recorded} output times recorded)")
    return sim, cfg


def diffusion_line(D_e: float, tau_e: float) -> str:
    """The log line of the continuum diffusion constant D_e = C (N_c / 2d) dP/dV and tau_e.

    D_e < 0 is physics, not a failure: dP/dV < 0 at the final mean volume. At large
    contact angles (about 70-85 deg, V ~ 0.02) the bridge bulges (P > 0) and, as for
    a soap bubble, its pressure falls as it grows: a bridge that gains liquid has a
    lower pressure and draws in more. The uniform state is then unstable, the liquid
    coarsens instead of relaxing, and tau_e is no relaxation time.
    """
    if D_e < 0:
        return (f"D_e = {D_e:.6g} R0^2/T0 < 0: dP/dV < 0 at the final mean volume (bulging bridges whose "
                f"pressure falls as they grow), so the uniform state is unstable and the liquid coarsens "
                f"instead of relaxing; tau_e is not a relaxation time")
    return f"D_e = {D_e:.6g} R0^2/T0, tau_e = {tau_e:.6g} T0"


_TRANSPORT_COMPILE_S = 70
"""Rough wall time [s] of compiling the transport kernels on one core (a first run; for the notice).

Measured (session 9, numba 0.68, 2-core EPYC VM): the README's quick start compiled 71 s CPU of
kernels after the table was built (the network and lattice kernels, the fast-path tables, dP/dV
for D_e); compiling is serial, so that is its wall time on an idle machine."""


def _compile_notice(cfg, log: Log) -> None:
    """One log line before each group of numba kernels that is not in numba's cache yet (a first run).

    The exact solver is compiled (or loaded) when its module is imported, and says so itself through
    ``bridge._export``'s notice, sent here to ``log``; then the transport kernels, compiled by the
    run's first step.
    """
    if getattr(getattr(cfg, "runtime", None), "backend", "numba") != "numba":
        return
    from pendular.bridge import _export

    _export.set_notice(log)
    from pendular.backends.numba_kernels import kernels_cold

    if kernels_cold():
        log(f"pendular: compiling the numba kernels once for this install (the transport kernels, about "
            f"{_TRANSPORT_COMPILE_S} s on one core, at the first step; later runs load them from numba's cache)...")
    network = getattr(cfg, "network", None)
    if getattr(network, "source", "lattice") != "lattice":
        from pendular.backends import gap_kernels

        if gap_kernels.kernels_cold():   # a packing's bridges across gaps run on the gap law
            log("pendular: compiling the numba kernels once for this install (the gap-law kernels, if the "
                "packing has bridges across gaps; later runs load them from numba's cache)...")


def run_config(cfg, *, restart=None, log: Log = _quiet, write: bool = True,
               restart_source: str | None = None) -> Results:
    """Run ``cfg`` (or continue the checkpoint ``restart``, a path or a loaded Checkpoint) and write the results.

    Output paths are checked before any work. A restart may extend ``integrator.t_end``;
    restarting a finished run writes the results it owes.
    """
    from pendular.config import check_output_writable, config_to_toml
    from pendular import __version__
    from pendular.transport import IntegrationError

    comm = _mpi_world(cfg)
    root = comm is None or comm.Get_rank() == 0
    if not root:          # rank 0 logs, writes and shows progress; the others only compute
        log, write = _quiet, False
    if write:
        check_output_writable(cfg.output.path)
    if cfg.output.checkpoint:
        check_output_writable(cfg.output.checkpoint, "output.checkpoint")
    _compile_notice(cfg, log)
    if restart is not None:
        sim, cfg = simulation_from_checkpoint(restart, cfg, log=log, source=restart_source)
        if cfg.integrator.t_end < sim.state.t:
            raise DomainError(f"t_end = {cfg.integrator.t_end:g} T0 is outside the allowed range "
                              f"[{sim.state.t:g}, inf) T0: the checkpoint is at t = {sim.state.t:g}")
    else:
        sim = simulation_from_config(cfg, log=log)
    if comm is not None:
        from pendular.parallel.launch import Ranks

        sim.ranks = Ranks(comm, sim._net, cfg.transport.model)
        sim.attrs["mpi_ranks"] = int(comm.Get_size())
        log(f"MPI: {comm.Get_size()} ranks, rank 0 owns {sim.ranks.plan.n_own} bridges "
            f"(+{sim.ranks.plan.n_ghost} ghosts)")
    sim.attrs["config_toml"] = config_to_toml(cfg)
    sim.attrs["output_path"] = str(cfg.output.path)
    h = cfg.hysteresis
    log(f"{sim.network.n_bridges} bridges, model = {cfg.transport.model}, integrator = {cfg.integrator.name}, "
        f"theta_r = {h.theta_r_deg:g} deg, theta_a = {h.theta_a_deg:g} deg")
    if getattr(sim, "n_redrawn", 0) and restart is None:
        log(f"{sim.n_redrawn} of {sim.network.n_bridges} initial draws above the table's V_max = "
            f"{math.exp(sim.table.x_max):.4g} R0^3 were redrawn (the pdf is truncated there)")
    if sim.n_ruptured_beyond:
        log(f"{sim.n_ruptured_beyond} bridges started beyond their rupture gap and ruptured "
            f"(liquid given to their neighbours)")
    o = cfg.output
    grid = output_grid(cfg)
    meta = {"config_toml": config_to_toml(cfg), "pendular_version": __version__}
    try:
        res = sim.run(cfg.integrator.t_end, output=grid, checkpoint=o.checkpoint or None,
                      checkpoint_every=o.checkpoint_every, checkpoint_meta=meta,
                      progress=cfg.runtime.progress and root, threads=cfg.runtime.threads, save_state=o.save_state)
    except IntegrationError as exc:
        where = f"; last good state in checkpoint {o.checkpoint!r}" if o.checkpoint else ""
        raise RunFailed(f"run stopped at t = {exc.t:.6g} T0, bridge {exc.index}: {exc.reason}{where}") from None
    a = res.dataset.attrs
    if "D_e" in a:
        log(diffusion_line(float(a["D_e"]), float(a["tau_e"])))
    if write:
        res.write(cfg.output.path)
        log(f"wrote {cfg.output.path}")
    return res


def _mpi_world(cfg):
    """MPI.COMM_WORLD when launched by MPI with several ranks (mpi4py imported only then), else None.

    Under MPI: the numba backend only (one line otherwise).
    """
    from pendular.parallel.launch import world

    comm = world()
    if comm is None:
        return None
    if cfg.runtime.backend != "numba":
        raise ConfigError(f"runtime.backend = {cfg.runtime.backend!r} under MPI: only 'numba' runs on ranks")
    return comm


# ---------------------------------------------------------------------------------- sweeps, bench
def late_sigma_v2(ds, fraction: float = 0.0) -> float:
    """Late-time sigma_v^2: the value at t_end (fraction = 0) or the mean over the last grid fraction."""
    v = np.asarray(ds["sigma_v2"].values)
    if fraction <= 0.0:
        return float(v[-1])
    k = max(1, int(round(fraction * v.size)))
    return float(v[-k:].mean())


def run_sweep(base, dtheta_deg: Sequence[float], models: Sequence[str], out_dir: str | os.PathLike[str], *,
              log: Log = _quiet, **options: Any) -> dict[str, Any]:
    """Runs for each dtheta (theta_a = theta_r + dtheta) and model; writes files, figures, the fit.

    Returns a JSON-ready dict: dtheta_deg, late sigma_v2 per model, the fitted power law
    sigma_v2_late ~ dtheta^exponent (network runs, dtheta > 0) and the paths.
    """
    from pendular.analysis.plots import fit_power_law, plot_sweep, plot_variances
    from pendular.config import check_output_writable, replace_options

    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    names = integrator_names()
    cfg0 = replace_options(base, integrators=names, **options)
    theta_r = cfg0.hysteresis.theta_r_deg
    cfgs = []
    for model in models:
        for dth in dtheta_deg:
            path = d / f"{model}_dtheta{dth:g}.nc"
            cfgs.append(replace_options(cfg0, integrators=names, theta_a=theta_r + dth, model=model, out=str(path)))
    for c in cfgs:   # every run's configuration and output checked before the first starts
        check_output_writable(c.output.path)
    late: dict[str, list[float]] = {m: [] for m in models}
    datasets = []
    for c in cfgs:
        log(f"sweep: {c.transport.model} dtheta = {c.hysteresis.dtheta_deg:g} deg")
        ds = run_config(c, log=log).dataset
        datasets.append(ds)
        late[c.transport.model].append(late_sigma_v2(ds))
    fit_model = "network" if "network" in late else models[0]
    result: dict[str, Any] = {"theta_r_deg": theta_r, "dtheta_deg": list(dtheta_deg), "sigma_v2_late": late,
                              "fit_model": fit_model, "files": [c.output.path for c in cfgs]}
    fit = None
    try:
        fit = fit_power_law(dtheta_deg, late[fit_model])
        result.update(exponent=fit.exponent, exponent_stderr=fit.exponent_stderr, prefactor=fit.prefactor,
                      fit_points=fit.n_points)
        log(f"sweep: sigma_v2(late) ~ dtheta^{fit.exponent:.3f} +- {fit.exponent_stderr:.3f} "
            f"({fit.n_points} points, dtheta in deg)")
    except ValueError as exc:
        log(f"sweep: no power-law fit: {exc}")
    plot_variances(datasets, d / "variances.png")
    plot_sweep(dtheta_deg, late[fit_model], fit, d / "sigma_v2_late_vs_dtheta.png")
    result["figures"] = [str(d / "variances.png"), str(d / "sigma_v2_late_vs_dtheta.png")]
    return result


def bench(*, L: int = 100, repeats: int = 5, threads: int | None = None, integrator: str = "rkc",
          backend: str = "numba", packing: str | os.PathLike | None = None,
          bridge_gap: float = 0.0) -> dict[str, Any]:
    """The engine's throughput benchmark on the L^3 lattice (``pendular.transport.bench``).

    With ``packing`` (a packing file): the same figures on its bridge network
    (``bridge_gap`` [R0]) and, measured in the same call, on the lattice of similar
    bridge count (``transport.bench.bench_packing``; L then follows from the packing).
    """
    from pendular.transport import bench as engine_bench
    from pendular.transport import get_integrator

    get_integrator(integrator)
    if packing is not None:
        from pendular.transport.bench import bench_packing

        return dict(bench_packing(packing, bridge_gap=bridge_gap, repeats=repeats, integrator=integrator,
                                  backend=backend, threads=threads))
    return dict(engine_bench(L, repeats=repeats, integrator=integrator, backend=backend, threads=threads))
