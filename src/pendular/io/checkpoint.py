"""Checkpoints of a running simulation: engine state arrays + metadata in one .npz file.

A checkpoint holds the per-bridge state and whatever scalars the engine needs
to continue (time, step size, counters), the observables recorded so far, and
the run's configuration TOML, so ``pendular run --restart FILE`` can continue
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
    """A loaded checkpoint: named arrays and a JSON-compatible metadata dict."""

    arrays: dict[str, np.ndarray]
    meta: dict[str, Any]


def save_checkpoint(path: str | os.PathLike[str], arrays: Mapping[str, np.ndarray],
                    meta: Mapping[str, Any]) -> Path:
    """Write arrays + metadata to ``path`` (.npz) atomically; refuses non-finite floats.

    ``meta`` must be JSON-serialisable (numbers, strings, lists, dicts). Array
    names must not start with ``__``.
    """
    p = Path(path)
    payload: dict[str, np.ndarray] = {}
    for name, arr in arrays.items():
        if name.startswith("__"):
            raise ConfigError(f"checkpoint array name {name!r} must not start with '__'")
        a = np.asarray(arr)
        if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
            bad = int(np.flatnonzero(~np.isfinite(a.ravel()))[0])
            raise DomainError(f"checkpoint array {name!r} is not finite at index {bad} "
                              f"(value {a.ravel()[bad]!r}); the previous checkpoint is kept")
        payload[name] = a
    meta_full = {"format": FORMAT, **dict(meta)}
    try:
        meta_text = json.dumps(meta_full, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"checkpoint metadata cannot be stored: {exc}") from None
    payload[_META_KEY] = np.frombuffer(meta_text.encode("utf-8"), dtype=np.uint8)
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
    """Read a checkpoint written by :func:`save_checkpoint`."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"checkpoint {str(p)!r} does not exist")
    try:
        with np.load(p, allow_pickle=False) as npz:
            arrays = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ConfigError(f"checkpoint {str(p)!r} cannot be read: {exc}") from None
    if _META_KEY not in arrays:
        raise ConfigError(f"checkpoint {str(p)!r} is not a pendular checkpoint (no metadata)")
    meta = json.loads(arrays.pop(_META_KEY).tobytes().decode("utf-8"))
    if meta.get("format") != FORMAT:
        raise ConfigError(f"checkpoint {str(p)!r} has format {meta.get('format')!r}; "
                          f"this version reads {FORMAT!r}")
    return Checkpoint(arrays=arrays, meta=meta)
