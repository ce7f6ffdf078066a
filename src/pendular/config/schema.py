"""The one run-configuration schema (pydantic v2): one frozen model per TOML section.

Physics sections (``[network]``, ``[liquid]``, ``[hysteresis]``, ``[transport]``)
are kept apart from numerical and runtime ones (``[table]``, ``[integrator]``,
``[events]``, ``[output]``, ``[runtime]``); ``[prepare]`` holds the bed
preparation of set-up A, ``[trajectory]`` a run along DEM dump frames (the
``pendular run --trajectory`` options) and ``[sweep]`` (optional) the parameter
lists of the experiment scripts, which ``pendular run`` ignores.

Validation is strict: unknown keys are errors, a string never passes as a
number and a bool never as a number or string (an integer passes as a float),
numbers must be finite and inside their range. Ranges, units and one-line
descriptions live on the fields (``json_schema_extra``) so that the error
messages (:mod:`pendular.config.errors`) and the documentation
(:func:`schema_markdown`) are generated from the same place.

Angles are degrees only in ``*_deg`` keys; the models expose radians through
properties (``HysteresisConfig.theta_r``, ``.theta_a``).

This module imports only pydantic (no numpy, no numba).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import (BaseModel, ConfigDict, Field, ValidationInfo, create_model, field_validator,
                      model_validator)
from pydantic_core import PydanticCustomError

__all__ = [
    "DEFAULT_INTEGRATORS", "SECTIONS", "NetworkConfig", "LiquidConfig", "HysteresisConfig", "TransportConfig",
    "TableConfig", "IntegratorConfig", "EventsConfig", "OutputConfig", "RuntimeConfig", "PrepareSection",
    "AgitationOverride", "SweepConfig", "TrajectoryConfig", "RunConfig", "MAX_PATH", "MAX_NAME", "L_MAX",
]

#: Integrator names accepted when the caller passes no registry (``integrators=None``).
DEFAULT_INTEGRATORS: tuple[str, ...] = ("euler", "rkc")

#: Longest accepted file path and path component (Linux PATH_MAX / NAME_MAX).
MAX_PATH = 4096
MAX_NAME = 255

_SEED_MAX = 2 ** 63 - 1
#: Largest lattice side: the network indexes bridges with int32, so 3 L^3 <= 2^31 - 1.
L_MAX = 894
_G_SI = 9.81  # m/s^2, as pendular.particles.dynamics.G_SI


def num(default: Any, *, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
        hi_open: bool = False, unit: str = "", doc: str) -> Any:
    """A numeric field with range [lo, hi] (open ends as flagged), unit and description."""
    kw: dict[str, Any] = {}
    if lo is not None:
        kw["gt" if lo_open else "ge"] = lo
    if hi is not None:
        kw["lt" if hi_open else "le"] = hi
    extra = {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open, "unit": unit}
    return Field(default, description=doc, json_schema_extra=extra, **kw)


def item_range(*, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
               hi_open: bool = False) -> Any:
    """Range constraint of the items of a list field (the range text lives on the list's field)."""
    kw: dict[str, Any] = {}
    if lo is not None:
        kw["gt" if lo_open else "ge"] = lo
    if hi is not None:
        kw["lt" if hi_open else "le"] = hi
    return Field(**kw)


def lst(default: tuple[Any, ...], *, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
        hi_open: bool = False, unit: str = "", doc: str) -> Any:
    """A list field (TOML array; a tuple inside so the config stays hashable); range of its items."""
    extra = {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open, "unit": unit, "items": True}
    # strict=False only for the list -> tuple conversion; items stay strict (model config)
    return Field(default, description=doc, json_schema_extra=extra, strict=False)


def txt(default: Any, *, doc: str, unit: str = "") -> Any:
    """A string / choice / bool field with a description."""
    return Field(default, description=doc, json_schema_extra={"unit": unit})


def custom_error(msg: str) -> PydanticCustomError:
    """A problem of one key; rendered as ``key = value <msg>``."""
    return PydanticCustomError("pendular_value", msg)


def cross_error(msg: str) -> PydanticCustomError:
    """A problem involving several keys; ``msg`` names them all and is rendered as it is."""
    return PydanticCustomError("pendular_cross", msg)


def check_path_length(value: str) -> str:
    """ENAMETOOLONG before any work: at most MAX_PATH characters, MAX_NAME per component."""
    if len(value) > MAX_PATH:
        raise custom_error(f"is too long: the name has {len(value)} characters (at most {MAX_PATH})")
    for part in value.replace("\\", "/").split("/"):
        if len(part) > MAX_NAME:
            raise custom_error(f"is too long: the file name component of {len(part)} characters exceeds "
                               f"{MAX_NAME} characters")
    if "\x00" in value:
        raise custom_error("contains a NUL character")
    return value


class Section(BaseModel):
    """Base of every section: frozen, unknown keys forbidden, strict types, finite numbers."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False,
                              validate_default=True)


# ---------------------------------------------------------------------------
# physics
# ---------------------------------------------------------------------------

class NetworkConfig(Section):
    """Bridge network: a periodic cubic lattice, a packing file, a prepared bed, or a bed prepared now."""

    source: Literal["lattice", "packing", "bed", "prepare"] = txt(
        "lattice", doc="where the network comes from: lattice (set-up B), packing file, prepared bed file, "
                       "or prepare (set-up A: prepare the bed from [prepare])")
    L: int = num(20, lo=3, hi=L_MAX, doc="lattice beads per side (3 L^3 bridges, int32-indexed: L <= 894); "
                                        "source = lattice only")
    path: str = txt("", doc="packing file (source = packing) or prepared-bed file (source = bed); "
                            "for source = prepare the bed file written and reused ('' = none)")
    format: Literal["auto", "csv", "lammps", "bed"] = txt("auto", doc="packing file format (auto: from the "
                                                                      "file name)")
    length_unit: float = num(0.0, lo=0.0, hi=1e12, unit="file length unit per R0",
                             doc="R0 in the packing file's unit (0 = auto: the largest radius)")
    overlap_tolerance: float = num(0.05, lo=0.0, hi=0.5, unit="R0",
                                   doc="largest bead overlap accepted (and treated as contact, S = 0)")
    bridge_gap: float = num(0.0, lo=0.0, hi=1e6, unit="R0",
                            doc="bridges at every bead pair with surface gap <= bridge_gap")
    frame: int = num(-1, lo=-(2 ** 31), hi=2 ** 31 - 1, doc="frame of a multi-frame packing file (-1 = last)")

    @field_validator("path")
    @classmethod
    def _path_length(cls, v: str) -> str:
        return check_path_length(v)

    @model_validator(mode="after")
    def _path_needed(self) -> "NetworkConfig":
        if self.source in ("packing", "bed") and not self.path:
            what = "packing file" if self.source == "packing" else "prepared-bed file"
            raise cross_error(f"network.source = {self.source!r} needs network.path (the {what}); got ''")
        return self

    @property
    def kind(self) -> str:
        """Compatibility name of the old schema: 'cubic' for the lattice, else the source."""
        return "cubic" if self.source == "lattice" else self.source

    @property
    def n_bridges(self) -> int | None:
        """Bridges of the periodic cubic lattice (3 per bead); None for other sources (known after reading)."""
        return 3 * self.L ** 3 if self.source == "lattice" else None


class LiquidConfig(Section):
    """Initial liquid: exponential pdf ~ exp(-V/<V>) (all bridges advancing), or the bed's own volumes."""

    mean_volume: float = num(0.02, lo=0.0, hi=1.0, lo_open=True, unit="R0^3", doc="mean bridge volume <V>")
    distribution: Literal["exponential", "bed"] = txt(
        "exponential", doc="initial volumes: exponential pdf, or bed (the agitation volumes of the bed; "
                           "source = bed or prepare)")


class HysteresisConfig(Section):
    """Receding and advancing contact angles (degrees in the file, radians through the properties)."""

    theta_r_deg: float = num(7.0, lo=0.0, hi=85.0, unit="deg", doc="receding contact angle theta_r")
    theta_a_deg: float = num(32.0, lo=0.0, hi=85.0, unit="deg", doc="advancing contact angle theta_a "
                                                                    "(>= theta_r)")

    @model_validator(mode="after")
    def _ordered(self) -> "HysteresisConfig":
        if self.theta_a_deg < self.theta_r_deg:
            raise cross_error(f"hysteresis.theta_a_deg = {self.theta_a_deg!r} is below hysteresis.theta_r_deg = "
                              f"{self.theta_r_deg!r}; need theta_r_deg <= theta_a_deg")
        return self

    @property
    def theta_r(self) -> float:
        """Receding contact angle in radians."""
        return math.radians(self.theta_r_deg)

    @property
    def theta_a(self) -> float:
        """Advancing contact angle in radians."""
        return math.radians(self.theta_a_deg)

    @property
    def dtheta_deg(self) -> float:
        """Hysteresis width theta_a - theta_r in degrees."""
        return self.theta_a_deg - self.theta_r_deg


class TransportConfig(Section):
    """Liquid transport model: full network or mean field; uniform bond conductance C."""

    model: Literal["network", "meanfield"] = txt("network", doc="transport model")
    conductance: float = num(1.0, lo=0.0, hi=1e6, lo_open=True, unit="(T0 absorbs the film prefactor)",
                             doc="bond conductance C")


# ---------------------------------------------------------------------------
# numerics
# ---------------------------------------------------------------------------

class TableConfig(Section):
    """Bridge table (V, S, theta) -> (P, S*, ...) used by the engine."""

    preset: Literal["default", "fine"] = txt("default", doc="table resolution preset")


class IntegratorConfig(Section):
    """Time integration: scheme (registered name), tolerances, end time."""

    name: str = txt("rkc", doc="registered integrator name (pendular.transport registry)")
    rtol: float = num(1e-4, lo=1e-14, hi=0.5, doc="relative tolerance")
    atol: float = num(0.0, lo=0.0, hi=1e6, unit="R0^3", doc="absolute volume tolerance (0 = auto)")
    t_end: float = num(1.0, lo=0.0, hi=1e12, lo_open=True, unit="T0", doc="end time")

    @field_validator("name")
    @classmethod
    def _registered(cls, v: str, info: ValidationInfo) -> str:
        ctx = info.context or {}
        names = ctx.get("integrators")
        names = sorted(DEFAULT_INTEGRATORS if names is None else names)
        if v not in names:
            raise custom_error(f"is not a registered integrator; registered: {', '.join(map(repr, names))}")
        return v


class EventsConfig(Section):
    """Discrete events of the engine."""

    rupture: Literal["exact", "willett"] = txt(
        "exact", doc="rupture distance of bridges at gaps S > 0, before and during the run: exact (the "
                     "table's Young-Laplace rupture gap, where the stable bridge ceases to exist) or willett "
                     "(Willett's S* = xi (1 + theta/2) (V/xi^3)^(1/3) when that comes first, checked after "
                     "every step: the paper's approximate criterion, the one set-up A's agitation uses); "
                     "bridges at S = 0 never rupture")
    beyond: Literal["rupture", "error"] = txt("rupture", doc="a bridge beyond its rupture distance at the "
                                                             "start: rupture it, or stop with an error")


class OutputConfig(Section):
    """What is written: results file, time grid, PDFs, checkpoints."""

    path: str = txt("run.nc", doc="results file (netCDF)")
    n_times: int = num(60, lo=2, hi=100000, doc="points of the time grid: 0 and n_times-1 log-spaced")
    t_first: float = num(1e-5, lo=0.0, hi=1e12, lo_open=True, unit="T0",
                         doc="first non-zero grid time (clipped to t_end)")
    pdf_times: tuple[Annotated[float, item_range(lo=0.0)], ...] = lst(
        (), lo=0.0, hi=None, unit="T0", doc="extra times of volume PDFs and <theta>(V), each <= t_end "
                                            "(empty: 5 grid times)")
    n_volume_bins: int = num(40, lo=2, hi=10000, doc="bins of volume PDFs and <theta>(V)")
    n_initial_bins: int = num(10, lo=1, hi=1000, doc="initial-volume classes of the binned <V>(t)")
    theta_class_deg: float = num(2.0, lo=0.0, hi=45.0, lo_open=True, unit="deg",
                                 doc="width of the contact-angle classes near theta_a and near theta_r "
                                     "(the paper's Fig. 5c)")
    save_state: bool = txt(False, doc="store the final per-bridge state in the results file")
    checkpoint: str = txt("", doc="checkpoint file ('' = none)")
    checkpoint_every: float = num(300.0, lo=0.0, hi=1e9, lo_open=True, unit="s (wall clock)",
                                  doc="wall time between checkpoints (with checkpoint only)")
    T0_s: float = num(2.1e5, lo=0.0, hi=1e15, lo_open=True, unit="s",
                      doc="time unit T0 in seconds (for the time_s coordinate)")

    @field_validator("path")
    @classmethod
    def _path(cls, v: str) -> str:
        if not v:
            raise custom_error("is empty; a results file path is required")
        return check_path_length(v)

    @field_validator("checkpoint")
    @classmethod
    def _checkpoint(cls, v: str) -> str:
        return check_path_length(v)


class RuntimeConfig(Section):
    """How the run executes; none of these change the physics."""

    threads: int = num(2, lo=1, hi=1024, doc="numba threads")
    backend: Literal["numba", "numpy"] = txt("numba", doc="kernel backend")
    progress: bool = txt(True, doc="progress bar on stderr")
    seed: int = num(1, lo=0, hi=_SEED_MAX, doc="random seed (initial volumes)")


# ---------------------------------------------------------------------------
# set-up A preparation and experiment sweeps
# ---------------------------------------------------------------------------

def _wall_step_problem(amplitude_m: float, gamma: float, frequency_hz: float, R_plus_m: float,
                       steps_per_cycle: int, cycles: int, where: str = "prepare") -> str | None:
    """PrepareConfig's CD check: the wall may move at most 0.1 R+ per step (None if fine)."""
    if cycles <= 0:
        return None
    if amplitude_m > 0:
        amp = amplitude_m / R_plus_m
    else:
        om2 = (2 * math.pi * frequency_hz) ** 2
        amp = gamma * _G_SI / om2 / R_plus_m if om2 > 0 else (math.inf if gamma > 0 else 0.0)
    step_move = 2 * math.pi * amp / steps_per_cycle
    if step_move > 0.1:
        fix = (f"use steps_per_cycle >= {math.ceil(2 * math.pi * amp / 0.1)}" if amp < 1e15
               else "raise frequency_hz or lower gamma")
        return (f"{where}.steps_per_cycle = {steps_per_cycle} lets the wall move {step_move:.3g} R+ per step "
                f"(allowed <= 0.1 R+); {fix}")
    return None


class PrepareSection(Section):
    """Set-up A bed preparation (pendular.particles.prepare.PrepareConfig; used by source = prepare)."""

    n_beads: int = num(2500, lo=1, hi=10 ** 7, doc="number of beads")
    r_pol: float = num(0.8, lo=0.0, hi=1.0, lo_open=True, doc="polydispersity R-/R+")
    R_plus_m: float = num(280e-6, lo=1e-7, hi=1.0, unit="m", doc="largest radius R+ (= R0)")
    density: float = num(2500.0, lo=0.0, hi=1e5, lo_open=True, unit="kg/m^3", doc="bead density")
    W: float = num(0.02, lo=0.0, hi=0.3, lo_open=True, hi_open=True, doc="liquid content (liquid / sample "
                                                                          "volume)")
    theta_a_deg: float = num(32.0, lo=0.0, hi=85.0, unit="deg", doc="advancing angle of new bridges")
    mu: float = num(0.3, lo=0.0, hi=10.0, doc="friction coefficient (bead-bead and bead-wall)")
    gamma: float = num(3.0, lo=0.0, hi=100.0, doc="wall acceleration A (2 pi f)^2 / g")
    frequency_hz: float = num(50.0, lo=0.0, hi=1e5, lo_open=True, unit="Hz", doc="wall frequency")
    amplitude_m: float = num(0.0, lo=0.0, hi=1.0, unit="m", doc="wall amplitude (> 0 replaces gamma)")
    cycles: int = num(20, lo=0, hi=10 ** 6, doc="wall periods of agitation")
    seed: int = num(1, lo=0, hi=_SEED_MAX, doc="random seed of the deposit")
    box_xy: float = num(0.0, lo=0.0, hi=1e5, unit="R0", doc="lateral box size (0: bed about as high as wide)")
    steps_per_cycle: int = num(200, lo=10, hi=10 ** 6, doc="Contact Dynamics steps per wall period")
    tol: float = num(1e-3, lo=0.0, hi=0.1, lo_open=True, doc="Gauss-Seidel tolerance")
    max_iter: int = num(300, lo=1, hi=10 ** 7, doc="Gauss-Seidel iteration limit")
    v_new: float = num(1e-3, lo=0.0, hi=1.0, lo_open=True, unit="R0^3",
                       doc="minimum volume of a new bridge, times xi^3 (1e-3: the bead films' liquid at a new "
                           "contact at W = 0.02; scales as W^2)")
    settle_ke: float = num(1e-6, lo=0.0, hi=1.0, lo_open=True, unit="m+ g R+",
                           doc="kinetic energy per bead below which the bed has settled")
    max_settle_s: float = num(2.0, lo=0.0, hi=1e4, lo_open=True, unit="s", doc="limit of simulated settling "
                                                                                "time")
    ordering: Literal["key", "slabs"] = txt("key", doc="Gauss-Seidel sweep order: key (the serial contact-key "
                                                        "order) or slabs (x slabs, parallel on several threads, "
                                                        "the same bed on any thread count; only for idle cores)")
    flow: Literal["none", "coupled"] = txt("none", doc="liquid flow while shaken and settling: none (the paper's "
                                                        "set-up A, events only) or coupled (the network model's "
                                                        "flow between the CD steps)")
    T0_s: float = num(2.1e5, lo=0.0, hi=1e30, lo_open=True, unit="s",
                      doc="flow time unit T0 of flow = coupled (pendular timescales; 2.1e5 s: the paper's)")
    theta_r_deg: float = num(7.0, lo=0.0, hi=85.0, unit="deg",
                             doc="receding angle of the flowing bridges (flow = coupled; <= theta_a_deg)")
    flow_every: int = num(10, lo=1, hi=10 ** 6, doc="CD steps per flow segment (flow = coupled)")

    @model_validator(mode="after")
    def _wall_step(self) -> "PrepareSection":
        msg = _wall_step_problem(self.amplitude_m, self.gamma, self.frequency_hz, self.R_plus_m,
                                 self.steps_per_cycle, self.cycles)
        if msg:
            raise cross_error(msg)
        if self.theta_r_deg > self.theta_a_deg:
            raise cross_error(f"prepare.theta_r_deg = {self.theta_r_deg:g} is outside the allowed range "
                              f"[0, {self.theta_a_deg:g}] deg (<= prepare.theta_a_deg)")
        return self

    def to_prepare_config(self) -> Any:
        """The :class:`pendular.particles.prepare.PrepareConfig` of this section (imports particles)."""
        from pendular.particles.prepare import PrepareConfig

        return PrepareConfig(**self.model_dump())

    @classmethod
    def from_prepare_config(cls, pc: Any) -> "PrepareSection":
        """The section of a PrepareConfig dataclass."""
        from dataclasses import asdict

        return cls.model_validate(asdict(pc))


def _optional(name: str) -> Any:
    """Field of AgitationOverride: the PrepareSection field's type and range, default None (= keep)."""
    f = PrepareSection.model_fields[name]
    extra = dict(f.json_schema_extra or {})  # type: ignore[arg-type]
    kw: dict[str, Any] = {}
    if extra.get("lo") is not None:
        kw["gt" if extra["lo_open"] else "ge"] = extra["lo"]
    if extra.get("hi") is not None:
        kw["lt" if extra["hi_open"] else "le"] = extra["hi"]
    return (Annotated[f.annotation, Field(**kw)] | None,  # type: ignore[name-defined]
            Field(None, description=f.description, json_schema_extra=extra))


class _AgitationBase(Section):
    """One agitation of a set-up A sweep: [prepare] keys that differ for this bed (absent = as [prepare])."""

    def merged(self, base: PrepareSection) -> PrepareSection:
        """``base`` with this entry's keys replaced."""
        return base.model_copy(update=self.model_dump(exclude_none=True))


#: [[sweep.agitation]] entry: every PrepareSection key, optional (None = as [prepare]), same ranges.
AgitationOverride = create_model(  # type: ignore[call-overload]
    "AgitationOverride", __base__=_AgitationBase, __module__=__name__,
    **{name: _optional(name) for name in PrepareSection.model_fields})
AgitationOverride.__doc__ = _AgitationBase.__doc__


class SweepConfig(Section):
    """Parameter lists of the experiment scripts (set-up A sweeps); ``pendular run`` ignores this section."""

    dtheta_deg: tuple[Annotated[float, item_range(lo=0.0, hi=85.0)], ...] = lst(
        (25.0, 0.0), lo=0.0, hi=85.0, unit="deg", doc="hysteresis widths theta_a - theta_r, each <= 85 - "
                                                      "theta_r_deg")
    models: tuple[Literal["network", "meanfield"], ...] = lst(("network", "meanfield"),
                                                              doc="transport models, each network or meanfield")
    r_pol: tuple[Annotated[float, item_range(lo=0.0, hi=1.0, lo_open=True)], ...] = lst(
        (0.5, 0.6, 0.8, 1.0), lo=0.0, hi=1.0, lo_open=True, doc="polydispersities R-/R+ (one bed each)")
    agitation: tuple[AgitationOverride, ...] = lst(
        (), doc="beds prepared with other agitations: [[sweep.agitation]] tables of [prepare] keys")


# ---------------------------------------------------------------------------
# DEM trajectories (issue 15)
# ---------------------------------------------------------------------------

class TrajectoryConfig(Section):
    """A run along a DEM trajectory (LAMMPS/LIGGGHTS dumps); empty files = not a trajectory run."""

    files: tuple[str, ...] = lst(
        (), doc="dump files: one multi-frame file or several (frames ordered by TIMESTEP, beads tracked by "
                "id); the bridges come from the frames, network.source stays lattice (as --trajectory)")
    dt_s: float = num(1.0, lo=0.0, hi=1e12, lo_open=True, unit="s per TIMESTEP unit",
                      doc="seconds per unit of the dump's TIMESTEP, the DEM time step (as --dt)")
    T0_s: float = num(0.0, lo=0.0, hi=1e15, unit="s",
                      doc="the model time unit T0 (as --T0); 0 = from h0_m when given, else output.T0_s")
    h0_m: float = num(0.0, lo=0.0, hi=1.0, unit="m",
                      doc="wetting-film thickness giving T0 as `pendular timescales` does (as --h0; 0 = not given)")
    R0_m: float = num(0.0, lo=0.0, hi=1e3, unit="m",
                      doc="with h0_m: the bead radius R0 (as --R0-m; 0 = the dump's largest radius, its lengths in m)")
    v_new: float = num(1e-3, lo=0.0, hi=1.0, lo_open=True, unit="R0^3",
                       doc="formation volume scale: a new bridge holds >= v_new xi^3 where its beads have it "
                           "(as --v-new)")

    @field_validator("files")
    @classmethod
    def _file_names(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        for f in v:
            if not f:
                raise custom_error("holds an empty file name")
            check_path_length(f)
        return v

    @model_validator(mode="after")
    def _one_time_unit(self) -> "TrajectoryConfig":
        if self.T0_s > 0 and self.h0_m > 0:
            raise cross_error(f"trajectory.T0_s = {self.T0_s!r} and trajectory.h0_m = {self.h0_m!r}: give one "
                              f"of them (T0 directly, or from the film thickness), not both")
        if self.R0_m > 0 and not self.h0_m > 0:
            raise cross_error(f"trajectory.R0_m = {self.R0_m!r} applies only with trajectory.h0_m > 0")
        return self

    @property
    def active(self) -> bool:
        """Whether this configuration is a trajectory run (files given)."""
        return bool(self.files)


# ---------------------------------------------------------------------------
# the whole configuration
# ---------------------------------------------------------------------------

def _section(cls: type[Section], doc: str) -> Any:
    return Field(default_factory=cls, description=doc)


class RunConfig(BaseModel):
    """A complete run: physics sections, then numerical, output and runtime sections."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)

    network: NetworkConfig = _section(NetworkConfig, "the bridge network")
    liquid: LiquidConfig = _section(LiquidConfig, "the initial liquid")
    hysteresis: HysteresisConfig = _section(HysteresisConfig, "contact angle hysteresis")
    transport: TransportConfig = _section(TransportConfig, "transport model")
    table: TableConfig = _section(TableConfig, "bridge table")
    integrator: IntegratorConfig = _section(IntegratorConfig, "time integration")
    events: EventsConfig = _section(EventsConfig, "rupture events")
    output: OutputConfig = _section(OutputConfig, "results file and time grid")
    runtime: RuntimeConfig = _section(RuntimeConfig, "execution")
    prepare: PrepareSection = _section(PrepareSection, "set-up A bed preparation")
    trajectory: TrajectoryConfig = _section(TrajectoryConfig, "a run along a DEM trajectory")
    sweep: SweepConfig | None = Field(None, description="experiment parameter lists (optional)")

    @model_validator(mode="after")
    def _cross_checks(self) -> "RunConfig":
        if self.liquid.distribution == "bed" and self.network.source not in ("bed", "prepare"):
            raise cross_error(f"liquid.distribution = 'bed' needs network.source = 'bed' or 'prepare'; "
                              f"got network.source = {self.network.source!r}")
        t_end = self.integrator.t_end
        for i, tp in enumerate(self.output.pdf_times):
            if tp > t_end:
                raise cross_error(f"output.pdf_times[{i}] = {tp!r} is outside the allowed range "
                                  f"[0, integrator.t_end = {t_end:g}] T0")
        if self.sweep is not None:
            top = 85.0 - self.hysteresis.theta_r_deg
            for i, d in enumerate(self.sweep.dtheta_deg):
                if d > top:
                    raise cross_error(f"sweep.dtheta_deg[{i}] = {d!r} is outside the allowed range "
                                      f"[0, 85 - hysteresis.theta_r_deg = {top:g}] deg")
            for i, a in enumerate(self.sweep.agitation):
                p = a.merged(self.prepare)
                msg = _wall_step_problem(p.amplitude_m, p.gamma, p.frequency_hz, p.R_plus_m, p.steps_per_cycle,
                                         p.cycles, where=f"sweep.agitation[{i}]")
                if msg:
                    raise cross_error(msg)
        if self.trajectory.files and self.network.source != "lattice":
            raise cross_error(f"trajectory.files and network.source = {self.network.source!r}: a trajectory run "
                              f"takes its beads from the dump frames; leave network.source at 'lattice'")
        return self

    def agitations(self) -> list[PrepareSection]:
        """The [prepare] section of every [[sweep.agitation]] ([prepare] itself if there are none)."""
        if self.sweep is None or not self.sweep.agitation:
            return [self.prepare]
        return [a.merged(self.prepare) for a in self.sweep.agitation]


#: Section name -> model, in file order.
SECTIONS: dict[str, type[Section]] = {
    "network": NetworkConfig, "liquid": LiquidConfig, "hysteresis": HysteresisConfig,
    "transport": TransportConfig, "table": TableConfig, "integrator": IntegratorConfig,
    "events": EventsConfig, "output": OutputConfig, "runtime": RuntimeConfig, "prepare": PrepareSection,
    "trajectory": TrajectoryConfig, "sweep": SweepConfig,
}
