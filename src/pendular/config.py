"""Strict TOML run configurations for network runs (set-up B).

A run configuration is a tree of frozen dataclasses, one per TOML section.
Physics sections (``[network]``, ``[liquid]``, ``[hysteresis]``,
``[transport]``) are kept apart from numerical and runtime ones
(``[integrator]``, ``[output]``, ``[runtime]``). Validation is strict: an
unknown key at any level, a value of the wrong type, or a value outside its
allowed range raises :class:`pendular.errors.ConfigError` naming the key, the
value and what is allowed, before any work starts.

Angles are given in degrees *only here* (keys ending in ``_deg``); the
dataclasses expose radians through properties (``theta_r``, ``theta_a``) and
nothing downstream sees degrees.

Example::

    [network]
    kind = "cubic"
    L = 40
    [liquid]
    mean_volume = 0.02
    distribution = "exponential"
    [hysteresis]
    theta_r_deg = 7.0
    theta_a_deg = 32.0
    [transport]
    model = "network"          # or "meanfield"
    conductance = 1.0
    [integrator]
    name = "rkc"
    rtol = 1e-4
    t_end = 1.0
    [output]
    path = "run.nc"
    n_times = 60
    [runtime]
    threads = 2
    seed = 1
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pendular.errors import ConfigError

__all__ = [
    "NetworkConfig",
    "LiquidConfig",
    "HysteresisConfig",
    "TransportConfig",
    "IntegratorConfig",
    "OutputConfig",
    "RuntimeConfig",
    "RunConfig",
    "load_config",
    "config_from_toml",
    "config_from_dict",
    "config_from_options",
    "config_to_toml",
    "config_to_dict",
    "replace_options",
    "check_output_writable",
    "OPTION_KEYS",
]


def _p(*, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
       hi_open: bool = False, choices: tuple[str, ...] | None = None, unit: str = "",
       doc: str = "") -> dict[str, Any]:
    """Field metadata: allowed range or choices, unit and a one-line description."""
    return {"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open, "choices": choices,
            "unit": unit, "doc": doc}


@dataclass(frozen=True)
class NetworkConfig:
    """Bridge network: set-up B, a periodic simple cubic lattice of touching equal beads."""

    kind: str = field(default="cubic", metadata=_p(choices=("cubic",), doc="network builder"))
    L: int = field(default=20, metadata=_p(lo=3, hi=2000, doc="beads per side (3 L^3 bridges)"))

    @property
    def n_bridges(self) -> int:
        """Number of bridges of the periodic cubic lattice (3 per bead)."""
        return 3 * self.L ** 3


@dataclass(frozen=True)
class LiquidConfig:
    """Initial liquid distribution: exponential pdf ~ exp(-V/<V>), all bridges advancing."""

    mean_volume: float = field(default=0.02, metadata=_p(lo=0.0, hi=1.0, lo_open=True,
                                                         unit="R0^3", doc="mean bridge volume <V>"))
    distribution: str = field(default="exponential",
                              metadata=_p(choices=("exponential",), doc="initial volume pdf"))


@dataclass(frozen=True)
class HysteresisConfig:
    """Receding and advancing contact angles (degrees in the file, radians via properties)."""

    theta_r_deg: float = field(default=7.0, metadata=_p(lo=0.0, hi=85.0, unit="deg",
                                                        doc="receding contact angle"))
    theta_a_deg: float = field(default=32.0, metadata=_p(lo=0.0, hi=85.0, unit="deg",
                                                         doc="advancing contact angle"))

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


@dataclass(frozen=True)
class TransportConfig:
    """Liquid transport model: full network or mean field; uniform bond conductance C."""

    model: str = field(default="network", metadata=_p(choices=("network", "meanfield"),
                                                      doc="transport model"))
    conductance: float = field(default=1.0, metadata=_p(lo=0.0, hi=1e6, lo_open=True,
                                                        unit="(dimensionless: T0 absorbs the film prefactor)",
                                                        doc="bond conductance C"))


@dataclass(frozen=True)
class IntegratorConfig:
    """Time integration: scheme name (engine registry), tolerances and end time (T0)."""

    name: str = field(default="rkc", metadata=_p(doc="registered integrator name"))
    rtol: float = field(default=1e-4, metadata=_p(lo=1e-14, hi=0.5,
                                                  doc="relative tolerance"))
    atol: float = field(default=0.0, metadata=_p(lo=0.0, hi=1.0, unit="R0^3",
                                                 doc="absolute volume tolerance (0 = auto: 1e-3 rtol <V>)"))
    t_end: float = field(default=1.0, metadata=_p(lo=0.0, hi=1e12, lo_open=True, unit="T0",
                                                  doc="end time"))


@dataclass(frozen=True)
class OutputConfig:
    """What is written: results file, time grid, PDF times, checkpoints."""

    path: str = field(default="run.nc", metadata=_p(doc="results file (netCDF)"))
    n_times: int = field(default=60, metadata=_p(lo=2, hi=100000,
                                                 doc="points of the log-spaced time grid"))
    t_first: float = field(default=1e-5, metadata=_p(lo=0.0, hi=1e12, lo_open=True, unit="T0",
                                                     doc="first non-zero time of the grid"))
    pdf_times: tuple[float, ...] = field(default=(), metadata=_p(lo=0.0, hi=1e12, unit="T0",
                                         doc="times of volume PDFs and <theta>(V); empty = 5 grid times"))
    n_volume_bins: int = field(default=40, metadata=_p(lo=2, hi=10000,
                                                       doc="bins of volume PDFs and <theta>(V)"))
    n_initial_bins: int = field(default=8, metadata=_p(lo=1, hi=1000,
                                                       doc="initial-volume classes for binned <V>(t)"))
    save_state: bool = field(default=False, metadata=_p(doc="store the final per-bridge state"))
    checkpoint: str = field(default="", metadata=_p(doc="checkpoint file ('' = none)"))
    checkpoint_every: float = field(default=300.0, metadata=_p(lo=0.0, hi=1e9, lo_open=True,
                                                               unit="s (wall clock)",
                                                               doc="wall time between checkpoints"))


@dataclass(frozen=True)
class RuntimeConfig:
    """How the run executes; none of these change the physics."""

    threads: int = field(default=2, metadata=_p(lo=1, hi=1024, doc="numba threads"))
    backend: str = field(default="numba", metadata=_p(choices=("numba", "numpy"),
                                                      doc="kernel backend"))
    progress: bool = field(default=True, metadata=_p(doc="progress bar on stderr"))
    seed: int = field(default=1, metadata=_p(lo=0, hi=2 ** 63 - 1, doc="random seed"))


@dataclass(frozen=True)
class RunConfig:
    """A complete network run: physics sections, then numerical and runtime sections."""

    network: NetworkConfig = field(default_factory=NetworkConfig)
    liquid: LiquidConfig = field(default_factory=LiquidConfig)
    hysteresis: HysteresisConfig = field(default_factory=HysteresisConfig)
    transport: TransportConfig = field(default_factory=TransportConfig)
    integrator: IntegratorConfig = field(default_factory=IntegratorConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    runtime: RuntimeConfig = field(default_factory=RuntimeConfig)


_SECTION_TYPES = {
    "network": NetworkConfig, "liquid": LiquidConfig, "hysteresis": HysteresisConfig,
    "transport": TransportConfig, "integrator": IntegratorConfig, "output": OutputConfig,
    "runtime": RuntimeConfig,
}


# ---------------------------------------------------------------------------
# validation
# ---------------------------------------------------------------------------

def _range_text(meta: Mapping[str, Any]) -> str:
    lo, hi = meta["lo"], meta["hi"]
    lb = "(" if meta["lo_open"] else "["
    rb = ")" if meta["hi_open"] else "]"
    u = f" {meta['unit']}" if meta["unit"] else ""
    return f"{lb}{lo:g}, {hi:g}{rb}{u}"


def _check_value(key: str, value: Any, ftype: str, meta: Mapping[str, Any]) -> Any:
    """Type- and range-check one value; returns it normalised (float, int, tuple)."""
    def bad(why: str) -> ConfigError:
        return ConfigError(f"{key} = {value!r}: {why}")

    if ftype == "bool":
        if not isinstance(value, bool):
            raise bad("must be true or false")
        return value
    if ftype == "str":
        if not isinstance(value, str):
            raise bad("must be a string")
        if meta["choices"] is not None and value not in meta["choices"]:
            raise bad(f"must be one of {', '.join(repr(c) for c in meta['choices'])}")
        return value
    if ftype == "tuple[float, ...]":
        if not isinstance(value, (list, tuple)):
            raise bad("must be a list of numbers")
        return tuple(_check_value(f"{key}[{i}]", v, "float", meta) for i, v in enumerate(value))
    if ftype == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("must be an integer")
        v: float = value
    elif ftype == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad("must be a number")
        v = float(value)
        if not math.isfinite(v):
            raise bad("must be finite")
    else:  # pragma: no cover - a field type this module does not know is a programming error
        raise TypeError(f"unsupported config field type {ftype!r} for {key}")
    lo, hi = meta["lo"], meta["hi"]
    if lo is not None:
        if v < lo or v > hi or (meta["lo_open"] and v == lo) or (meta["hi_open"] and v == hi):
            raise bad(f"outside the allowed range {_range_text(meta)}")
    return v


def _build_section(name: str, cls: type, data: Any) -> Any:
    if not isinstance(data, Mapping):
        raise ConfigError(f"[{name}] must be a table of keys, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"unknown key {name}.{unknown[0]} = {data[unknown[0]]!r}; "
                          f"allowed keys in [{name}]: {', '.join(fields)}")
    kwargs = {k: _check_value(f"{name}.{k}", v, str(fields[k].type), fields[k].metadata)
              for k, v in data.items()}
    return cls(**kwargs)


def _cross_checks(cfg: RunConfig) -> None:
    """Checks that involve more than one key."""
    h = cfg.hysteresis
    if h.theta_a_deg < h.theta_r_deg:
        raise ConfigError(f"hysteresis.theta_a_deg = {h.theta_a_deg!r} is below hysteresis.theta_r_deg"
                          f" = {h.theta_r_deg!r}; need theta_r_deg <= theta_a_deg")
    o, t_end = cfg.output, cfg.integrator.t_end
    if o.t_first >= t_end:
        raise ConfigError(f"output.t_first = {o.t_first!r} must be below integrator.t_end = {t_end!r}")
    for i, tp in enumerate(o.pdf_times):
        if tp > t_end:
            raise ConfigError(f"output.pdf_times[{i}] = {tp!r} is outside the allowed range "
                              f"[0, integrator.t_end = {t_end:g}] T0")
    if not o.path:
        raise ConfigError("output.path = '': a results file path is required")


def config_from_dict(data: Mapping[str, Any], *,
                     integrators: Iterable[str] | None = None) -> RunConfig:
    """Build and validate a :class:`RunConfig` from a nested mapping (a parsed TOML file).

    ``integrators`` are the registered integrator names; when given, the
    integrator name is checked against them (see :func:`pendular.runs.integrator_names`).
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"a configuration must be a table of sections, got {data!r}")
    unknown = sorted(set(data) - set(_SECTION_TYPES))
    if unknown:
        raise ConfigError(f"unknown section [{unknown[0]}]; allowed sections: "
                          f"{', '.join(_SECTION_TYPES)}")
    sections = {name: _build_section(name, cls, data.get(name, {}))
                for name, cls in _SECTION_TYPES.items()}
    cfg = RunConfig(**sections)
    _cross_checks(cfg)
    if integrators is not None:
        check_integrator(cfg.integrator.name, integrators)
    return cfg


def check_integrator(name: str, integrators: Iterable[str]) -> None:
    """Raise ConfigError unless ``name`` is one of the registered integrator names."""
    names = sorted(integrators)
    if name not in names:
        raise ConfigError(f"integrator.name = {name!r} is not a registered integrator; "
                          f"registered: {', '.join(names) or '(none)'}")


def config_from_toml(text: str, *, integrators: Iterable[str] | None = None,
                     source: str = "<string>") -> RunConfig:
    """Parse TOML text and validate it (see :func:`config_from_dict`)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None
    return config_from_dict(data, integrators=integrators)


def load_config(path: str | os.PathLike[str], *,
                integrators: Iterable[str] | None = None) -> RunConfig:
    """Read and validate a TOML configuration file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"config file {str(p)!r} cannot be read: {exc.strerror}") from None
    return config_from_toml(text, integrators=integrators, source=str(p))


# ---------------------------------------------------------------------------
# flat options (CLI) -> config
# ---------------------------------------------------------------------------

OPTION_KEYS: dict[str, str] = {
    "L": "network.L",
    "mean_volume": "liquid.mean_volume",
    "theta_r": "hysteresis.theta_r_deg",
    "theta_a": "hysteresis.theta_a_deg",
    "model": "transport.model",
    "conductance": "transport.conductance",
    "integrator": "integrator.name",
    "rtol": "integrator.rtol",
    "t_end": "integrator.t_end",
    "out": "output.path",
    "n_times": "output.n_times",
    "checkpoint": "output.checkpoint",
    "checkpoint_every": "output.checkpoint_every",
    "save_state": "output.save_state",
    "threads": "runtime.threads",
    "backend": "runtime.backend",
    "progress": "runtime.progress",
    "seed": "runtime.seed",
}
"""Flat option names (CLI flags with '-' as '_'; angles in degrees) -> dotted config keys."""


def _apply(data: dict[str, dict[str, Any]], overrides: Mapping[str, Any]) -> None:
    for opt, value in overrides.items():
        if value is None:
            continue
        if opt not in OPTION_KEYS:
            raise ConfigError(f"unknown option {opt} = {value!r}; allowed: {', '.join(OPTION_KEYS)}")
        section, key = OPTION_KEYS[opt].split(".")
        data.setdefault(section, {})[key] = value


def replace_options(cfg: RunConfig, *, integrators: Iterable[str] | None = None,
                    **overrides: Any) -> RunConfig:
    """Return ``cfg`` with flat options (see :data:`OPTION_KEYS`) overridden; None = keep."""
    data = config_to_dict(cfg)
    _apply(data, overrides)
    return config_from_dict(data, integrators=integrators)


def config_from_options(*, integrators: Iterable[str] | None = None, **overrides: Any) -> RunConfig:
    """Default configuration with flat CLI options applied (degrees for angles; None = default)."""
    return replace_options(RunConfig(), integrators=integrators, **overrides)


# ---------------------------------------------------------------------------
# serialisation
# ---------------------------------------------------------------------------

def config_to_dict(cfg: RunConfig) -> dict[str, dict[str, Any]]:
    """Nested plain dict of the configuration (lists for tuples), TOML-ready."""
    out: dict[str, dict[str, Any]] = {}
    for name in _SECTION_TYPES:
        sec = getattr(cfg, name)
        out[name] = {f.name: (list(v) if isinstance(v := getattr(sec, f.name), tuple) else v)
                     for f in dataclasses.fields(sec)}
    return out


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v)  # shortest repr round-trips exactly
    if isinstance(v, str):
        esc = v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
        return f'"{esc}"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")  # pragma: no cover


def config_to_toml(cfg: RunConfig) -> str:
    """TOML text of the full configuration; ``config_from_toml`` of it gives ``cfg`` back."""
    lines: list[str] = []
    for name, sec in config_to_dict(cfg).items():
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in sec.items())
        lines.append("")
    return "\n".join(lines)


def describe_keys() -> str:
    """Human-readable list of all keys with defaults, ranges and descriptions (for --help)."""
    lines = []
    for name, cls in _SECTION_TYPES.items():
        lines.append(f"[{name}]")
        for f in dataclasses.fields(cls):
            m = f.metadata
            allowed = (" one of " + "/".join(m["choices"]) if m["choices"]
                       else (" in " + _range_text(m) if m["lo"] is not None else ""))
            default = f.default if f.default is not dataclasses.MISSING else None
            lines.append(f"  {f.name} = {_toml_value(default)}   # {m['doc']}{allowed}")
    return "\n".join(lines)


def check_output_writable(path: str | os.PathLike[str], what: str = "output.path") -> Path:
    """Raise ConfigError unless a file can be created at ``path`` (checked before any work).

    Creates and removes a probe file next to the target, so permission and
    missing-directory problems show up now, not after an hour of simulation.
    """
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise ConfigError(f"{what} = {str(p)!r} is a directory; give a file name")
    if not parent.is_dir():
        raise ConfigError(f"{what} = {str(p)!r}: directory {str(parent)!r} does not exist")
    probe = parent / f".{p.name}.pendular-probe-{os.getpid()}"
    try:
        with open(probe, "wb"):
            pass
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"{what} = {str(p)!r} cannot be written: {exc.strerror}") from None
    if p.exists() and not os.access(p, os.W_OK):
        raise ConfigError(f"{what} = {str(p)!r} exists and is not writable")
    return p
