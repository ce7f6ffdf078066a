"""Reading and writing run configurations: TOML files/text, nested dicts, flat CLI options.

Every problem becomes one :class:`pendular.errors.ConfigError` line naming the
key path, the value and what is allowed, prefixed by the file name when a
file is read. Writing uses tomli-w; ``config_from_toml(config_to_toml(c)) == c``.
"""

from __future__ import annotations

import os
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import ValidationError

from pendular.config.messages import to_config_error, value_text
from pendular.config.schema import (MAX_NAME, MAX_PATH, SECTIONS, RunConfig)
from pendular.errors import ConfigError

__all__ = [
    "config_from_dict", "config_from_toml", "load_config", "config_to_dict", "config_to_toml",
    "OPTION_KEYS", "OPTION_SETS", "config_from_options", "replace_options", "replace_sections",
    "load_experiment", "check_integrator", "check_output_writable",
]


def _context(integrators: Iterable[str] | None) -> dict[str, Any]:
    return {"integrators": None if integrators is None else tuple(integrators)}


def config_from_dict(data: Mapping[str, Any], integrators: Iterable[str] | None = None,
                     source: str | None = None) -> RunConfig:
    """Validate a nested mapping (a parsed TOML file) into a :class:`RunConfig`.

    ``integrators``: the registered integrator names that ``integrator.name``
    must be one of (None: ``schema.DEFAULT_INTEGRATORS``). ``source``: the file
    name put in front of error messages.
    """
    try:
        return RunConfig.model_validate(data, context=_context(integrators))
    except ValidationError as exc:
        raise to_config_error(exc, RunConfig, source) from None
    except RecursionError:
        raise ConfigError(f"{source or '<config>'}: the configuration is nested too deeply") from None


def config_from_toml(text: str, integrators: Iterable[str] | None = None,
                     source: str | None = None) -> RunConfig:
    """Parse TOML text and validate it (see :func:`config_from_dict`)."""
    where = source or "<string>"
    if not isinstance(text, str):
        raise ConfigError(f"{where}: a configuration must be TOML text, got {type(text).__name__}")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}: not valid TOML: {str(exc).splitlines()[0]}") from None
    except RecursionError:
        raise ConfigError(f"{where}: not valid TOML: nested too deeply") from None
    return config_from_dict(data, integrators, source=source)


def load_config(path: str | os.PathLike[str], integrators: Iterable[str] | None = None) -> RunConfig:
    """Read and validate a TOML configuration file (UTF-8)."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"config file {str(p)!r} cannot be read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"config file {str(p)!r} is not UTF-8 text (byte {exc.start}); "
                          f"is it a binary file?") from None
    if "\x00" in text:
        raise ConfigError(f"config file {str(p)!r} contains NUL bytes; is it a binary file?")
    return config_from_toml(text, integrators, source=str(p))


# ---------------------------------------------------------------------------
# serialisation
# ---------------------------------------------------------------------------

def config_to_dict(cfg: RunConfig) -> dict[str, dict[str, Any]]:
    """Nested plain dict (lists for tuples), TOML-ready; [sweep] only when set, its agitations sparse."""
    out: dict[str, dict[str, Any]] = {}
    for name in SECTIONS:
        sec = getattr(cfg, name)
        if sec is None:
            continue
        d = sec.model_dump(mode="python")
        if name == "sweep":
            d["agitation"] = [a.model_dump(exclude_none=True) for a in sec.agitation]
        out[name] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}
    return out


def config_to_toml(cfg: RunConfig) -> str:
    """TOML text of the full configuration (tomli-w); ``config_from_toml`` of it gives ``cfg`` back."""
    return tomli_w.dumps(config_to_dict(cfg))


# ---------------------------------------------------------------------------
# flat options (CLI) -> config
# ---------------------------------------------------------------------------

OPTION_KEYS: dict[str, str] = {
    "L": "network.L",
    "packing": "network.path",
    "bed": "network.path",
    "length_unit": "network.length_unit",
    "overlap_tolerance": "network.overlap_tolerance",
    "bridge_gap": "network.bridge_gap",
    "mean_volume": "liquid.mean_volume",
    "distribution": "liquid.distribution",
    "theta_r": "hysteresis.theta_r_deg",
    "theta_a": "hysteresis.theta_a_deg",
    "model": "transport.model",
    "conductance": "transport.conductance",
    "table": "table.preset",
    "integrator": "integrator.name",
    "rtol": "integrator.rtol",
    "t_end": "integrator.t_end",
    "rupture": "events.rupture",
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

#: Options that also set other keys: --packing FILE is network.source = "packing" + network.path = FILE.
OPTION_SETS: dict[str, dict[str, Any]] = {
    "packing": {"network.source": "packing"},
    "bed": {"network.source": "bed"},
}


def _set(data: dict[str, Any], dotted: str, value: Any) -> None:
    section, key = dotted.split(".")
    sec = data.setdefault(section, {})
    if not isinstance(sec, dict):  # pragma: no cover - config_to_dict gives dicts
        raise ConfigError(f"[{section}] is not a table")
    sec[key] = value


def _apply_options(data: dict[str, Any], options: Mapping[str, Any]) -> None:
    if options.get("packing") is not None and options.get("bed") is not None:
        raise ConfigError("options packing and bed exclude each other; give one network source")
    for opt, value in options.items():
        if value is None:
            continue
        if opt not in OPTION_KEYS:
            raise ConfigError(f"unknown option {opt} = {value_text(value)}; allowed: {', '.join(OPTION_KEYS)}")
        _set(data, OPTION_KEYS[opt], value)
        for dotted, v in OPTION_SETS.get(opt, {}).items():
            _set(data, dotted, v)


def replace_options(cfg: RunConfig, *, integrators: Iterable[str] | None = None, **options: Any) -> RunConfig:
    """``cfg`` with flat options (see :data:`OPTION_KEYS`) replaced and validated again; None = keep."""
    data = config_to_dict(cfg)
    _apply_options(data, options)
    return config_from_dict(data, integrators)


def config_from_options(*, integrators: Iterable[str] | None = None, **options: Any) -> RunConfig:
    """The default configuration with flat options applied (degrees for angles; None = default)."""
    data: dict[str, Any] = {}
    _apply_options(data, options)
    return config_from_dict(data, integrators)


def replace_sections(cfg: RunConfig, *, integrators: Iterable[str] | None = None,
                     **sections: Mapping[str, Any] | None) -> RunConfig:
    """``cfg`` with keys of whole sections replaced, e.g. ``prepare={"n_beads": 400}``; None values = keep."""
    data = config_to_dict(cfg)
    for name, keys in sections.items():
        if keys is None:
            continue
        if name not in SECTIONS:
            raise ConfigError(f"unknown section [{name}]; allowed sections: {', '.join(SECTIONS)}")
        sec = data.setdefault(name, {})
        sec.update({k: (list(v) if isinstance(v, tuple) else v) for k, v in keys.items() if v is not None})
    return config_from_dict(data, integrators)


def load_experiment(path: str | os.PathLike[str], *, integrators: Iterable[str] | None = None,
                    **sections: Mapping[str, Any] | None) -> RunConfig:
    """Read a set-up A experiment config: network.source = "prepare", the [sweep] lists (defaults if absent).

    ``sections``: overrides as in :func:`replace_sections` (e.g. ``prepare={"n_beads": 400, "cycles": None}``,
    ``sweep={"r_pol": [0.8]}``). The bed: ``cfg.prepare.to_prepare_config()``; the sweep: ``cfg.sweep``.
    """
    cfg = load_config(path, integrators)
    if cfg.network.source != "prepare":
        raise ConfigError(f"{str(path)}: network.source = {cfg.network.source!r}; a set-up A experiment "
                          f"needs network.source = 'prepare'")
    if cfg.sweep is None:
        sections = {"sweep": {}, **sections}
    try:
        return replace_sections(cfg, integrators=integrators, **sections)
    except ConfigError as exc:
        raise ConfigError(f"{str(path)} with overrides: {exc}") from None


def check_integrator(name: str, integrators: Iterable[str]) -> None:
    """Raise ConfigError unless ``name`` is one of the registered integrator names."""
    names = sorted(integrators)
    if name not in names:
        raise ConfigError(f"integrator.name = {name!r} is not a registered integrator; "
                          f"registered: {', '.join(map(repr, names)) or '(none)'}")


def check_output_writable(path: str | os.PathLike[str], key: str = "output.path") -> Path:
    """Raise ConfigError unless a file can be created at ``path`` (check it before the work).

    The name must not be too long (ENAMETOOLONG), the directory must exist and
    be writable (a probe file is created and removed next to the target), the
    target must not be a directory, and an existing file must be writable.
    """
    s = os.fspath(path)
    if not s:
        raise ConfigError(f"{key} = '': a file name is required")
    if len(s) > MAX_PATH or any(len(part) > MAX_NAME for part in s.replace("\\", "/").split("/")):
        raise ConfigError(f"{key} = {value_text(s)} cannot be written: the name is too long "
                          f"(at most {MAX_PATH} characters, {MAX_NAME} per path component)")
    p = Path(s)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise ConfigError(f"{key} = {s!r} is a directory; give a file name")
    if not parent.is_dir():
        raise ConfigError(f"{key} = {s!r}: directory {str(parent)!r} does not exist")
    probe = parent / f".{p.name[:200]}.pendular-probe-{os.getpid()}"
    try:
        with open(probe, "wb"):
            pass
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"{key} = {s!r} cannot be written: {exc.strerror or exc}") from None
    if p.exists() and not os.access(p, os.W_OK):
        raise ConfigError(f"{key} = {s!r} exists and is not writable")
    return p
