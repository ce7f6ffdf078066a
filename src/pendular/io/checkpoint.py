"""Checkpoints of a running simulation: the engine's resume payload + metadata in one .npz file.

A checkpoint holds the engine's nested resume payload (per-bridge state,
integrator scalars, the observables recorded so far) and the run's
configuration TOML, so ``pendular run --restart FILE`` can continue
a run without its original config file.

Files are written atomically (temporary file in the same directory, then
``os.replace``), and a state with NaN/inf is refused, so the file on disk is
always the last *good* checkpoint even when a run dies mid-write or blows up.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pendular.errors import ConfigError, DomainError

__all__ = ["Checkpoint", "save_checkpoint", "load_checkpoint", "FORMAT"]

FORMAT = "pendular-checkpoint-1"
_META_KEY = "__meta_json__"


@dataclass(frozen=True)
class Checkpoint:
    """A loaded checkpoint: the engine's nested payload and the run layer's metadata."""

    data: dict[str, Any]
    meta: dict[str, Any]


def _pack(obj: Any, path: str, arrays: dict[str, np.ndarray]) -> Any:
    """JSON skeleton of a nested structure; arrays go to ``arrays`` under their path."""
    if isinstance(obj, np.ndarray):
        arrays[path] = obj
        return {"__array__": path}
    if isinstance(obj, Mapping):
        for k in obj:
            if not isinstance(k, str) or k.startswith("__"):
                raise ConfigError(f"checkpoint key {path}/{k!r} must be a string not starting with '__'")
        return {k: _pack(v, f"{path}/{k}", arrays) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return {"__list__": [_pack(v, f"{path}/{i}", arrays) for i, v in enumerate(obj)],
                "__tuple__": isinstance(obj, tuple)}
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        # JSON has no NaN/inf; keep them exact through a tagged string
        return f if np.isfinite(f) else {"__float__": repr(f)}
    if obj is None or isinstance(obj, str):
        return obj
    raise ConfigError(f"checkpoint value at {path} has unsupported type {type(obj).__name__}")


def _unpack(skel: Any, arrays: Mapping[str, np.ndarray]) -> Any:
    if isinstance(skel, dict):
        if "__array__" in skel:
            return arrays[skel["__array__"]]
        if "__list__" in skel:
            items = [_unpack(v, arrays) for v in skel["__list__"]]
            return tuple(items) if skel.get("__tuple__") else items
        if "__float__" in skel:
            return float(skel["__float__"])
        return {k: _unpack(v, arrays) for k, v in skel.items()}
    return skel


def _check_finite(obj: Any, path: str) -> None:
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind == "f" and not np.all(np.isfinite(obj)):
            bad = int(np.flatnonzero(~np.isfinite(obj.ravel()))[0])
            raise DomainError(f"checkpoint array {path} is not finite at index {bad} "
                              f"(value {obj.ravel()[bad]!r}); the previous checkpoint is kept")
    elif isinstance(obj, Mapping):
        for k, v in obj.items():
            _check_finite(v, f"{path}/{k}")
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            _check_finite(v, f"{path}/{i}")
    elif isinstance(obj, (float, np.floating)) and not np.isfinite(obj):
        raise DomainError(f"checkpoint value {path} = {obj!r} is not finite; the previous checkpoint is kept")


def save_checkpoint(path: str | os.PathLike[str], data: Mapping[str, Any],
                    meta: Mapping[str, Any] | None = None,
                    require_finite: tuple[str, ...] = ("state",)) -> Path:
    """Write a nested payload + metadata to ``path`` (.npz) atomically.

    ``data``: nested dicts/lists of numpy arrays, numbers, strings (the engine's
    resume payload); arrays are stored natively (exact dtype and bits), the rest
    as JSON. ``meta``: JSON-compatible run-layer metadata (e.g. ``config_toml``).
    Everything under the top-level keys ``require_finite`` must be finite: a
    NaN/inf state is refused and the file on disk (the last good checkpoint)
    is left untouched.
    """
    p = Path(path)
    for key in require_finite:
        if key in data:
            _check_finite(data[key], key)
    arrays: dict[str, np.ndarray] = {}
    skeleton = _pack(dict(data), "", arrays)
    # npz member names are plain "a<i>"; the JSON document maps them back to their paths
    doc = {"format": FORMAT, "meta": dict(meta or {}), "data": skeleton,
           "names": {k: f"a{i}" for i, k in enumerate(arrays)}}
    try:
        text = json.dumps(doc, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"checkpoint metadata cannot be stored: {exc}") from None
    payload = {f"a{i}": a for i, a in enumerate(arrays.values())}
    payload[_META_KEY] = np.frombuffer(text.encode("utf-8"), dtype=np.uint8)
    directory = p.parent if str(p.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=directory)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **payload)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return p


def load_checkpoint(path: str | os.PathLike[str]) -> Checkpoint:
    """Read a checkpoint written by :func:`save_checkpoint` (arrays bit-exact)."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"checkpoint {str(p)!r} does not exist")
    try:
        with np.load(p, allow_pickle=False) as npz:
            stored = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"checkpoint {str(p)!r} cannot be read: {exc}") from None
    if _META_KEY not in stored:
        raise ConfigError(f"checkpoint {str(p)!r} is not a pendular checkpoint (no metadata)")
    doc = json.loads(stored.pop(_META_KEY).tobytes().decode("utf-8"))
    if doc.get("format") != FORMAT:
        raise ConfigError(f"checkpoint {str(p)!r} has format {doc.get('format')!r}; "
                          f"this version reads {FORMAT!r}")
    arrays = {path_: stored[name] for path_, name in doc["names"].items()}
    return Checkpoint(data=_unpack(doc["data"], arrays), meta=doc["meta"])
