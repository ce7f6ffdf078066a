"""CLI commands for network runs: ``run``, ``sweep``, ``plot``, ``bench``.

Angles on the command line are in degrees; volumes in R0^3, time in T0.
With ``--json`` a command prints exactly one JSON object on stdout and
nothing else; progress and the D_e / tau_e line go to stderr.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import click

from pendular.cli.common import echo_json, user_errors
from pendular.errors import PendularError

__all__ = ["register", "run", "sweep", "plot", "bench"]

DEFAULT_DTHETA = "0,4,8,15,25"


_user_errors = user_errors
_echo_json = echo_json


def _info(msg: str) -> None:
    click.echo(msg, err=True)


def _physics_options(fn):
    """Options shared by ``run`` and ``sweep`` (None = keep the config/default value)."""
    opts = [
        click.option("--L", "L", type=int, default=None, help="Beads per side of the cubic lattice [default 20]."),
        click.option("--mean-volume", type=float, default=None,
                     help="Mean initial bridge volume <V> of the exponential draw [R0^3; default 0.02]."),
        click.option("--theta-r", type=float, default=None, help="Receding contact angle [deg; default 7]."),
        click.option("--t-end", type=float, default=None,
                     help="End time [T0; default 1]; with --restart a later t_end extends the run."),
        click.option("--integrator", type=str, default=None,
                     help="Registered integrator: rkc (stabilised, default) or euler (the paper's reference)."),
        click.option("--rtol", type=float, default=None, help="Integrator relative tolerance [default 1e-4]."),
        click.option("--n-times", type=int, default=None, help="Points of the log-spaced output grid [default 60]."),
        click.option("--seed", type=int, default=None, help="Random seed of the initial volumes [default 1]."),
        click.option("--threads", type=int, default=None, help="Numba threads [default 2]."),
        click.option("--backend", type=click.Choice(["numba", "numpy"]), default=None, help="Kernel backend."),
        click.option("--table", type=click.Choice(["default", "fine"]), default=None,
                     help="Bridge table preset (P within 1e-4 / 1e-6 of the exact solver)."),
        click.option("--progress/--no-progress", default=None, help="Progress bar on stderr."),
    ]
    for o in reversed(opts):
        fn = o(fn)
    return fn


def _base_config(target: str | None):
    from pendular.config import RunConfig, load_config

    if target is None or target == "setup-b":
        return RunConfig()
    return load_config(target)


@click.command("run")
@click.argument("target", nargs=-1, metavar="[CONFIG.toml|setup-b]")
@_physics_options
@click.option("--theta-a", type=float, default=None, help="Advancing contact angle [deg; default 32].")
@click.option("--model", type=click.Choice(["network", "meanfield"]), default=None, help="Transport model.")
@click.option("--conductance", type=float, default=None, help="Film conductance C of every bead [default 1].")
@click.option("--packing", type=click.Path(dir_okay=False), default=None,
              help="Run on your own packing: CSV (x, y, z, r columns), LAMMPS/LIGGGHTS dump, or a pendular bed.")
@click.option("--bed", type=click.Path(dir_okay=False), default=None,
              help="Run on a bed from `pendular prepare` with its own bridge volumes and films (set-up A).")
@click.option("--length-unit", type=float, default=None,
              help="File length per R0 for --packing [default: the largest radius, the paper's R0 = R+].")
@click.option("--overlap-tolerance", type=float, default=None,
              help="Overlaps up to this fraction of the smaller radius are contacts [default 0.05].")
@click.option("--bridge-gap", type=float, default=None,
              help="Pairs with a surface gap up to this carry a bridge [R0; default 0: contacts only].")
@click.option("--rupture", type=click.Choice(["exact", "willett"]), default=None,
              help="Rupture criterion of gap bridges: exact Young-Laplace gap or Willett's S* [default exact].")
@click.option("--out", type=click.Path(dir_okay=False), default=None, help="Results file (netCDF) [default run.nc].")
@click.option("--figures", type=click.Path(file_okay=False), default=None,
              help="Write the standard figures (PNG) to this directory.")
@click.option("--checkpoint", type=click.Path(dir_okay=False), default=None, help="Checkpoint file written during the run.")
@click.option("--checkpoint-every", type=float, default=None, help="Wall-clock seconds between checkpoints [default 300].")
@click.option("--restart", type=click.Path(dir_okay=False), default=None,
              help="Continue the run saved in this checkpoint (a later --t-end extends it).")
@click.option("--save-state/--no-save-state", default=None, help="Store the final per-bridge state in the results.")
@click.option("--trajectory", multiple=True, type=click.Path(dir_okay=False),
              help="Run along a LAMMPS/LIGGGHTS dump trajectory: one multi-frame file, or several files "
                   "(--trajectory F1 F2 ...; frames ordered by TIMESTEP, beads tracked by id).")
@click.option("--dt", type=float, default=None,
              help="With --trajectory: seconds per unit of the dump's TIMESTEP (the DEM time step) [default 1].")
@click.option("--T0", "T0", type=float, default=None,
              help="With --trajectory: the model time unit T0 [s] (see `pendular timescales`; "
                   "default: from --h0 and --R0-m, else the paper's 2.1e5 s).")
@click.option("--h0", type=float, default=None,
              help="With --trajectory: wetting-film thickness [m] giving T0 as `pendular timescales` does.")
@click.option("--R0-m", "R0_m", type=float, default=None,
              help="With --h0: the bead radius R0 [m] (default: the dump's largest radius, its lengths in m).")
@click.option("--v-new", type=float, default=None,
              help="With --trajectory: formation volume scale, a new bridge holds >= v_new xi^3 [R0^3; default 1e-3].")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (summary + series) on stdout.")
@_user_errors
def run(target, figures, restart, as_json, trajectory, dt, T0, h0, R0_m, v_new, **options) -> None:
    """Run the network (or mean-field) model on a lattice, a packing or a prepared bed.

    TARGET is a TOML configuration file or ``setup-b`` (the built-in set-up B
    defaults, also used when TARGET is omitted); options override it. Prints D_e
    and tau_e (stderr) and a summary; with --json exactly one JSON object on
    stdout. Examples:

    \b
      pendular run setup-b --L 20 --theta-r 7 --theta-a 32 --mean-volume 0.02 \\
          --t-end 1 --out run.nc --figures figures
      pendular run --packing dump.liggghts --theta-r 7 --theta-a 32 --t-end 1 --json
      pendular run --bed bed.nc --theta-r 7 --theta-a 32 --t-end 1 --out bedrun.nc
      pendular run run.toml --checkpoint run.ckpt.npz --checkpoint-every 600
      pendular run --restart run.ckpt.npz --t-end 10
      pendular run --trajectory shear.dump --dt 1e-5 --T0 100 --json

    With --trajectory the liquid follows the beads of a DEM trajectory (further
    files may follow as arguments: --trajectory dump.0 dump.1000 ...); the run
    ends at the last frame (--t-end does not apply).

    Under ``mpiexec -n N`` (N > 1) the same run is integrated on N ranks (docs/mpi.md);
    rank 0 writes the results and prints.
    """
    traj_opts = {"dt": dt, "T0": T0, "h0": h0, "R0_m": R0_m, "v_new": v_new}
    if trajectory:
        configs = [t for t in target if t.endswith(".toml") or t == "setup-b"]
        if len(configs) > 1:
            raise click.BadParameter(f"one CONFIG.toml, got {len(configs)}: {' '.join(configs)}", param_hint="TARGET")
        files = list(trajectory) + [t for t in target if t not in configs]
        return _on_ranks(lambda: _run_trajectory(_base_config(configs[0] if configs else None), files, figures,
                                                 restart, as_json, **traj_opts, **options))
    given = [n for n, v in (("--dt", dt), ("--T0", T0), ("--h0", h0), ("--R0-m", R0_m), ("--v-new", v_new))
             if v is not None]
    if given and (not target or target[0] == "setup-b" or not target[0].endswith(".toml")):
        raise click.BadParameter(f"{', '.join(given)} apply only with --trajectory", param_hint=given[0])
    if len(target) > 1:
        raise click.BadParameter(f"one TARGET (a config file or setup-b), got {len(target)}: {' '.join(target)}",
                                 param_hint="TARGET")
    target = target[0] if target else None
    if target is not None and target.endswith(".toml") and restart is None:
        base = _base_config(target)
        if base.trajectory.files:     # [trajectory] files in the config: a trajectory run
            return _on_ranks(lambda: _run_trajectory(base, [], figures, restart, as_json, **traj_opts, **options))
        if given:
            raise click.BadParameter(f"{', '.join(given)} apply only with --trajectory or [trajectory] files",
                                     param_hint=given[0])
    return _on_ranks(lambda: _run(target, figures, restart, as_json, **options))


def _on_ranks(job):
    """``job()``; under MPI the other ranks print nothing: rank 0 reports errors and results."""
    from pendular.parallel.launch import launcher_rank

    if launcher_rank() == 0:
        return job()
    try:
        return job()
    except (PendularError, ValueError, OSError, click.ClickException):
        raise click.exceptions.Exit(2) from None


def _run(target, figures, restart, as_json, **options) -> None:
    from pendular import runs
    from pendular.config import check_output_writable, config_from_toml, replace_options

    names = runs.integrator_names()
    if options.get("packing") and options.get("bed"):
        raise click.BadParameter("give either --packing or --bed, not both", param_hint="--packing")
    src = "--packing" if options.get("packing") else ("--bed" if options.get("bed") else None)
    if src and options.get("L") is not None:
        raise click.BadParameter(f"--L applies to the lattice set-up, not to {src}", param_hint=src)
    ck = None
    if restart is not None:
        from pendular.io.checkpoint import load_checkpoint

        if target is not None:
            raise click.BadParameter("give either a CONFIG/setup-b or --restart, not both", param_hint="TARGET")
        ck = load_checkpoint(restart)
        toml = ck.meta.get("config_toml") if isinstance(ck.meta, dict) else None
        if not isinstance(toml, str):
            raise click.BadParameter(f"{restart!r} carries no run configuration; it was not written by "
                                     "`pendular run`", param_hint="--restart")
        base = config_from_toml(toml, integrators=names, source=str(restart))
    else:
        base = _base_config(target)
    if options.get("bed") and options.get("mean_volume") is None:
        options["distribution"] = "bed"   # set-up A: the bed's own volumes and films
    cfg = replace_options(base, integrators=names, **options)
    check_output_writable(cfg.output.path)
    if cfg.output.checkpoint:
        check_output_writable(cfg.output.checkpoint, "output.checkpoint")
    if figures is not None:
        _check_dir(figures, "--figures")
    res = runs.run_config(cfg, restart=ck, log=_info, restart_source=restart)
    from pendular.parallel.launch import launcher_rank

    if launcher_rank() != 0:
        return
    if figures is not None:
        for p in res.plot(figures):
            _info(f"wrote {p}")
    _print_summary(res.summary(), as_json)


#: ``pendular run`` options that do not apply to a trajectory run
_NOT_FOR_TRAJECTORY = {"L": "--L", "packing": "--packing", "bed": "--bed", "t_end": "--t-end",
                       "checkpoint": "--checkpoint", "checkpoint_every": "--checkpoint-every",
                       "save_state": "--save-state", "n_times": "--n-times"}


def _run_trajectory(base, files, figures, restart, as_json, *, dt, T0, h0, R0_m, v_new, **options) -> None:
    """``pendular run --trajectory FILE...`` or a config with [trajectory] files: the network model along a
    DEM trajectory. ``base``: the configuration (defaults or the TOML file); command-line options override
    its [trajectory] keys (--T0 replaces a file's h0_m / R0_m, --h0 its T0_s)."""
    from pendular import runs, units
    from pendular.config import check_output_writable, replace_options, replace_sections
    from pendular.io.trajectory import read_trajectory
    from pendular.simulation import ExponentialVolumes, Hysteresis
    from pendular.simulation.trajectory import TrajectoryRun

    bad = [flag for k, flag in _NOT_FOR_TRAJECTORY.items() if options.get(k) is not None]
    bad += [flag for flag, v in (("--restart", restart), ("--figures", figures)) if v is not None]
    if bad:
        raise click.BadParameter(f"{', '.join(bad)} do(es) not apply to a --trajectory run", param_hint=bad[0])
    if T0 is not None and h0 is not None:
        raise click.BadParameter("give --T0 or --h0, not both", param_hint="--T0")
    if T0 is not None:        # the command line's time unit replaces the file's
        h0, R0_m = (0.0, 0.0 if R0_m is None else R0_m)
    elif h0 is not None:
        T0 = 0.0
    names = runs.integrator_names()
    cfg = replace_sections(replace_options(base, integrators=names, **options), integrators=names,
                           trajectory={"files": list(files) or None, "dt_s": dt, "T0_s": T0, "h0_m": h0,
                                       "R0_m": R0_m, "v_new": v_new})
    comm = runs._mpi_world(cfg)    # under mpiexec: each interval on the ranks; rank 0 logs, writes and prints
    root = comm is None or comm.Get_rank() == 0
    info = _info if root else (lambda msg: None)
    check_output_writable(cfg.output.path)
    net, tc = cfg.network, cfg.trajectory
    traj = read_trajectory(list(tc.files), length_unit=net.length_unit if net.length_unit > 0 else None,
                           overlap_tolerance=net.overlap_tolerance)
    if tc.T0_s > 0:
        T0 = tc.T0_s
    elif tc.h0_m > 0:
        T0 = units.timescales(tc.R0_m if tc.R0_m > 0 else traj.R0, h0=tc.h0_m).T0
    else:
        T0 = cfg.output.T0_s
    h = cfg.hysteresis
    it = cfg.integrator
    tr = TrajectoryRun(traj, Hysteresis(h.theta_r, h.theta_a),
                       volumes=ExponentialVolumes(mean=cfg.liquid.mean_volume, seed=cfg.runtime.seed),
                       bridge_gap=net.bridge_gap, v_new=tc.v_new,
                       dt=tc.dt_s, T0=T0, rupture=cfg.events.rupture, model=cfg.transport.model,
                       integrator=it.name, table=runs._table(cfg), backend=cfg.runtime.backend, rtol=it.rtol,
                       atol=it.atol if it.atol > 0 else None, conductance=cfg.transport.conductance,
                       attrs={"seed": int(cfg.runtime.seed), "output_path": str(cfg.output.path),
                              **({} if comm is None else {"mpi_ranks": int(comm.Get_size())})})
    info(f"trajectory: {traj.n_frames} frames of {traj.n_beads} beads from {len(traj.paths)} file(s), "
          f"t = 0 .. {tr.times()[-1]:.6g} T0 (T0 = {T0:.6g} s)")
    res = tr.run(progress=cfg.runtime.progress and root, threads=cfg.runtime.threads, comm=comm)
    if not root:
        return
    res.write(cfg.output.path)
    _info(f"wrote {cfg.output.path}")
    _print_summary(res.summary(), as_json)


def _print_summary(summary: dict, as_json: bool) -> None:
    """The run's summary on stdout: one JSON object, or the human-readable lines."""
    if as_json:
        _echo_json(summary)
    else:
        click.echo(_human(summary))


def _check_dir(path: str, hint: str) -> None:
    """Create an output directory now (before the work), or fail with one line."""
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        from pendular.io.atomic import describe_os_error

        raise click.BadParameter(describe_os_error(exc, path, "creating"), param_hint=hint) from None
    import os

    if not os.access(path, os.W_OK):
        raise click.BadParameter(f"directory {path!r} is not writable", param_hint=hint)


def _human(s: dict[str, Any]) -> str:
    keys = ("model", "integrator", "n_bridges", "n_bridges_final", "t_end", "sigma_v2", "sigma_p2",
            "volume_drift", "fraction_advancing", "fraction_pinned", "fraction_receding", "n_ruptured",
            "D_e", "tau_e", "D_e_sliding_theta_r", "tau_e_sliding_theta_r", "D_e_pinned_beta_inf",
            "tau_e_pinned_beta_inf", "rhs_evaluations", "n_frames", "n_formed", "time_neighbours_s", "time_events_s",
            "time_flow_s", "wall_s", "bridge_steps_per_s", "compile_s", "R0", "out")
    return "\n".join(f"{k:20s} {s[k]:.6g}" if isinstance(s[k], float) else f"{k:20s} {s[k]}"
                     for k in keys if k in s)


def _parse_list(text: str, name: str) -> list[float]:
    try:
        vals = [float(x) for x in text.replace(" ", "").split(",") if x]
    except ValueError:
        raise click.BadParameter(f"{text!r} is not a comma-separated list of numbers", param_hint=name) from None
    if not vals or any(not math.isfinite(v) or v < 0 for v in vals):
        raise click.BadParameter(f"{text!r}: need one or more finite values >= 0", param_hint=name)
    return vals


@click.command("sweep")
@click.argument("config", required=False, type=click.Path(dir_okay=False), metavar="[CONFIG.toml]")
@_physics_options
@click.option("--dtheta", default=DEFAULT_DTHETA, show_default=True,
              help="Comma-separated hysteresis widths theta_a - theta_r [deg].")
@click.option("--models", type=click.Choice(["network", "meanfield", "both"]), default="network",
              show_default=True, help="Which transport model(s) to run for each dtheta.")
@click.option("--out-dir", type=click.Path(file_okay=False), required=True, help="Directory for runs and figures.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object (late sigma_v2 per dtheta, fit).")
@_user_errors
def sweep(config, dtheta, models, out_dir, as_json, **options) -> None:
    """Sweep the hysteresis width dtheta at fixed theta_r.

    Writes one results file per run, the sigma_v^2(t) / sigma_p^2(t) figure of
    all runs and the late-time sigma_v^2 against dtheta (log-log) with a fitted
    power law sigma_v^2 ~ dtheta^a (over dtheta > 0).
    """
    from pendular import runs

    dths = _parse_list(dtheta, "--dtheta")
    model_list = ["network", "meanfield"] if models == "both" else [models]
    base = _base_config(config)
    result = runs.run_sweep(base, dths, model_list, out_dir, log=_info, **options)
    if as_json:
        _echo_json(result)
    else:
        click.echo(json.dumps(result, indent=1))


@click.command("plot")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="figures", show_default=True,
              help="Directory for the PNG figures.")
@_user_errors
def plot(files, out_dir) -> None:
    """Draw the standard figures of one or more results files (PNG).

    sigma_v^2(t), sigma_p^2(t) (all files overlaid: network vs mean field),
    binned relaxation, fractions advancing/pinned/receding, volume PDFs and
    <theta> vs V.
    """
    from pendular.analysis.plots import plot_standard
    from pendular.io.results import open_results

    datasets = []
    for f in files:
        ds = open_results(f)
        _check_plottable(ds, f)
        datasets.append(ds)
    _check_dir(out_dir, "--out")
    for p in plot_standard(datasets, out_dir):
        click.echo(str(p))


def _check_plottable(ds, path: str) -> None:
    """A results file of `pendular run` with finite variances, or one line saying what it is not."""
    import numpy as np

    if ds.attrs.get("kind") == "pendular.PreparedBed":
        raise click.BadParameter(f"{path!r} is a prepared bed, not a results file; run it first "
                                 f"(pendular run --bed {path})", param_hint="FILES")
    missing = [v for v in ("time", "sigma_v2", "sigma_p2", "volume_pdf") if v not in ds.variables]
    if missing:
        raise click.BadParameter(f"{path!r} is not a pendular results file (no {', '.join(missing)})",
                                 param_hint="FILES")
    for v in ("sigma_v2", "sigma_p2"):
        if not np.isfinite(ds[v].values).any():
            raise click.BadParameter(f"{path!r}: {v} has no finite value; nothing to plot", param_hint="FILES")


@click.command("bench")
@click.option("--L", "L", type=int, default=100, show_default=True, help="Beads per side (3 L^3 bridges).")
@click.option("--packing", type=click.Path(dir_okay=False), default=None,
              help="Packing file (CSV, LAMMPS/LIGGGHTS dump, bed): bench its bridge network, and the "
                   "lattice of similar bridge count in the same call (ratio_to_lattice).")
@click.option("--bridge-gap", type=float, default=0.0, show_default=True,
              help="With --packing: largest surface gap that carries a bridge [R0].")
@click.option("--repeats", type=int, default=5, show_default=True, help="Timed repetitions of the step.")
@click.option("--threads", type=int, default=None, help="Numba threads.")
@click.option("--integrator", default="rkc", show_default=True, help="Integrator whose stage is timed.")
@click.option("--backend", type=click.Choice(["numba", "numpy"]), default="numba", show_default=True,
              help="Kernel backend.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@_user_errors
def bench(L, packing, bridge_gap, repeats, threads, integrator, backend, as_json) -> None:
    """Throughput of the network right-hand side + hysteresis update (bridge-steps/s).

    One bridge-step = one bridge through a full flux evaluation (hysteresis
    trial with table lookups, bead sums, stage update). Also bytes per bridge.
    With --packing, initial volumes exponential with mean 0.02 R0^3, theta_r =
    7 deg, theta_a = 32 deg, as on the lattice.
    """
    from pendular import runs

    if packing is not None and not Path(packing).is_file():
        raise click.BadParameter(f"{packing!r} is not a file", param_hint="--packing")
    res = runs.bench(L=L, repeats=repeats, threads=threads, integrator=integrator, backend=backend,
                     packing=packing, bridge_gap=bridge_gap)
    if as_json:
        _echo_json(res)
    else:
        for k, v in res.items():
            click.echo(f"{k:26s} {v}")


def register(group: click.Group) -> None:
    """Add this module's commands to the ``pendular`` group."""
    for cmd in (run, sweep, plot, bench):
        group.add_command(cmd)
