"""Checkpoints of a running simulation: the engine's resume payload + metadata in one .npz file.

A checkpoint holds the engine's nested resume payload (per-bridge state,
integrator scalars, the observables recorded so far) and the run's
configuration TOML, so ``pendular run --restart FILE`` can continue
a run without its original config file.

Files are written atomically (:func:`pendular.io.atomic.atomic_write`: a
full disk is an OutputError naming the path, the old file survives), and a state with NaN/inf is refused, so the file on disk is
always the last *good* checkpoint even when a run dies mid-write or blows up.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pendular.errors import ConfigError, DomainError
from pendular.io.atomic import atomic_write, describe_os_error

__all__ = ["Checkpoint", "save_checkpoint", "load_checkpoint", "validate_payload", "FORMAT"]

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

    def _write(fh) -> None:
        np.savez(fh, **payload)

    return atomic_write(p, _write)


_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
_DOC_KEYS = ("format", "meta", "data", "names")


def load_checkpoint(path: str | os.PathLike[str]) -> Checkpoint:
    """Read a checkpoint written by :func:`save_checkpoint` (arrays bit-exact).

    Any file that is not such a checkpoint (missing, empty, not an .npz
    archive, truncated, foreign or malformed metadata, another format) raises
    :class:`ConfigError` with one line naming the file. The payload's content
    is not checked here: see :func:`validate_payload`.
    """
    p = Path(path)
    name = repr(str(p))
    if not p.is_file():
        raise ConfigError(f"checkpoint {name} does not exist")
    try:
        with open(p, "rb") as fh:
            head = fh.read(4)
    except OSError as exc:
        raise ConfigError(f"checkpoint {name} cannot be read: {describe_os_error(exc, p, 'reading')}") from None
    if not head:
        raise ConfigError(f"checkpoint {name} cannot be read: the file is empty")
    if head not in _ZIP_MAGIC:
        raise ConfigError(f"checkpoint {name} cannot be read: not an .npz archive (a checkpoint is "
                          f"written by pendular run with output.checkpoint)")
    try:
        with np.load(p, allow_pickle=False) as npz:
            stored = {k: npz[k] for k in npz.files}
    except OSError as exc:
        raise ConfigError(f"checkpoint {name} cannot be read: {describe_os_error(exc, p, 'reading')}") from None
    except Exception as exc:  # BadZipFile, CRC/zlib errors, truncated members, pickled object arrays
        why = ("it holds pickled Python objects, which pendular never writes" if "pickle" in str(exc)
               else f"damaged or truncated .npz archive ({_why(exc)})")
        raise ConfigError(f"checkpoint {name} cannot be read: {why}") from None
    if _META_KEY not in stored:
        raise ConfigError(f"checkpoint {name} is not a pendular checkpoint (no metadata)")
    raw = stored.pop(_META_KEY)
    try:
        if not isinstance(raw, np.ndarray):
            raise ValueError("metadata is not a .npy array")
        if raw.dtype != np.uint8 or raw.ndim != 1:
            raise ValueError(f"metadata is a {raw.dtype} array of shape {raw.shape}, not bytes")
        doc = json.loads(raw.tobytes().decode("utf-8"))
    except (ValueError, RecursionError) as exc:  # UnicodeDecodeError, JSONDecodeError are ValueErrors
        raise ConfigError(f"checkpoint {name} is not a pendular checkpoint (unreadable metadata: "
                          f"{_why(exc)})") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"checkpoint {name} is not a pendular checkpoint (metadata is a "
                          f"{type(doc).__name__}, not an object)")
    if doc.get("format") != FORMAT:
        raise ConfigError(f"checkpoint {name} has format {_short(doc.get('format'))}; "
                          f"this version reads {FORMAT!r}")
    missing = [k for k in _DOC_KEYS if k not in doc]
    if missing:
        raise ConfigError(f"checkpoint {name} is damaged: its metadata lacks {', '.join(missing)}")
    names, meta = doc["names"], doc["meta"]
    if not isinstance(meta, dict):
        raise ConfigError(f"checkpoint {name} is damaged: meta is a {type(meta).__name__}, not an object")
    if not (isinstance(names, dict) and all(isinstance(v, str) for v in names.values())):
        raise ConfigError(f"checkpoint {name} is damaged: names is not an object of array names")
    absent = [v for v in names.values() if v not in stored]
    if absent:
        raise ConfigError(f"checkpoint {name} is damaged: array {absent[0]!r} is missing")
    foreign = [k for k, v in stored.items() if not isinstance(v, np.ndarray)]
    if foreign:  # np.load hands back the raw bytes of members that are not .npy arrays
        raise ConfigError(f"checkpoint {name} is damaged: member {_short(foreign[0])} is not a .npy array")
    arrays = {path_: stored[member] for path_, member in names.items()}
    try:
        data = _unpack(doc["data"], arrays)
    except (KeyError, TypeError, ValueError, AttributeError, RecursionError) as exc:
        raise ConfigError(f"checkpoint {name} is damaged: malformed payload ({_why(exc)})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"checkpoint {name} is damaged: the payload is a {type(data).__name__}, not an object")
    return Checkpoint(data=data, meta=meta)


def _why(exc: BaseException) -> str:
    """An exception as a short one-line text."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 160 else text[:157] + "..."


def _short(v: Any) -> str:
    """repr of a value on one line, at most 80 characters (2-d arrays print on several)."""
    text = " ".join(repr(v).split())
    return text if len(text) <= 80 else text[:77] + "..."


# --------------------------------------------------------------------------- resume payloads

def _num(x: Any) -> str:
    """A numpy scalar as the plain Python repr (0.5, not np.float64(0.5))."""
    return repr(x.item() if isinstance(x, np.generic) else x)


_STATE_FLOAT = ("V", "beta", "theta", "P")
_STATE_COUNTERS = ("n_steps", "n_rejected", "n_rhs", "n_trials", "rho_age")
#: the step controller's memory (optional: a payload without them starts the controller afresh)
_STATE_CONTROLLER = ("rho", "err_old", "h_old")
_THETA_SLACK = 1e-9   # rad: round-off allowed at the hysteresis bounds


def validate_payload(data: Any, *, n_bridges: int | None = None, table: Any = None,
                     t_end: float | None = None, theta_r: float | None = None,
                     theta_a: float | None = None, S: Any = 0.0, xi: Any = 1.0,
                     source: str = "checkpoint") -> dict[str, Any]:
    """Check a loaded resume payload before the engine adopts it; returns ``data``.

    The layout is the engine's (``{"state": TransportState.to_dict(), "recorder",
    "integrator", "model", "atol", "grid", "t_end"}``); only ``state`` is
    required. Checked: ``state`` has V, beta, theta, P (float64) and mode
    (int8) as 1-d arrays of one length (``n_bridges`` if given), all finite,
    V > 0, 0 < beta <= pi/2, 0 <= theta < pi/2 and within [theta_r, theta_a]
    where given (angles in rad), mode in {-1, 0, 1}; t and h finite numbers,
    0 <= t (< t_end where given), h >= 0; counters non-negative integers; the step
    controller's rho, err_old, h_old finite and >= 0 and rho_interval >= 1 where present; where
    present, a finite positive t_end and atol (or None), a strictly increasing
    finite grid, string integrator/model. With ``table``: P agrees with the
    table's sliding pressure at (V, S, theta) within 1e-3 relative (Derjaguin
    scaled by ``xi``; S = 0, xi = 1 is the touching lattice).

    Every failure raises :class:`ConfigError` with one line naming ``source``,
    the key in the file (``state/theta[3]``) and the value.
    """
    where = source

    def bad(key: str, what: str) -> ConfigError:
        return ConfigError(f"{where}: {key} {what}")

    if not isinstance(data, Mapping):
        raise bad("payload", f"is a {type(data).__name__}, not a mapping of the engine's resume data")
    st = data.get("state")
    if st is None:
        raise bad("state", "is missing (not a resume checkpoint of pendular run)")
    if not isinstance(st, Mapping):
        raise bad("state", f"is a {type(st).__name__}, not a mapping")
    for key in (*_STATE_FLOAT, "mode", "t", "h"):
        if key not in st:
            raise bad(f"state/{key}", "is missing")
    arrays: dict[str, np.ndarray] = {}
    for key in (*_STATE_FLOAT, "mode"):
        a = st[key]
        want = np.int8 if key == "mode" else np.float64
        if not isinstance(a, np.ndarray):
            raise bad(f"state/{key}", f"= {_short(a)} is not an array")
        if a.dtype != want:
            raise bad(f"state/{key}", f"has dtype {a.dtype}, expected {np.dtype(want)}")
        if a.ndim != 1:
            raise bad(f"state/{key}", f"has shape {a.shape}, expected a 1-d array")
        arrays[key] = a
    n = arrays["V"].shape[0]
    for key, a in arrays.items():
        if a.shape[0] != n:
            raise bad(f"state/{key}", f"has shape {a.shape}; state/V has {arrays['V'].shape}")
    if n == 0:
        raise bad("state/V", "is empty (no bridges)")
    if n_bridges is not None and n != int(n_bridges):
        raise bad("state/V", f"has {n} bridges; the network has {int(n_bridges)}")
    for key in _STATE_FLOAT:
        a = arrays[key]
        fin = np.isfinite(a)
        if not fin.all():
            i = int(np.flatnonzero(~fin)[0])
            raise bad(f"state/{key}[{i}]", f"= {_num(a[i])} is not finite")

    def first(key: str, mask: np.ndarray, allowed: str) -> None:
        if mask.any():
            i = int(np.flatnonzero(mask)[0])
            raise bad(f"state/{key}[{i}]", f"= {_num(arrays[key][i])} is outside the allowed range {allowed}")

    V, beta, theta, mode, P = (arrays[k] for k in ("V", "beta", "theta", "mode", "P"))
    first("V", ~(V > 0.0), "(0, inf) R0^3")
    first("beta", ~((beta > 0.0) & (beta <= np.pi / 2)), "(0, pi/2] rad")
    first("theta", ~((theta >= 0.0) & (theta < np.pi / 2)), "[0, pi/2) rad")
    if theta_r is not None or theta_a is not None:
        lo = 0.0 if theta_r is None else float(theta_r)
        hi = np.pi / 2 if theta_a is None else float(theta_a)
        first("theta", (theta < lo - _THETA_SLACK) | (theta > hi + _THETA_SLACK),
              f"[theta_r, theta_a] = [{lo:.6g}, {hi:.6g}] rad")
    first("mode", ~np.isin(mode, (-1, 0, 1)), "{-1, 0, 1} (receding, pinned, advancing)")

    def number(key: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise bad(key, f"= {_short(value)} is not a number")
        try:
            v = float(value)
        except OverflowError:
            v = math.inf
        if not math.isfinite(v):
            raise bad(key, f"= {v!r} is not finite")
        return v

    t = number("state/t", st["t"])
    if t < 0.0:
        raise bad("state/t", f"= {t!r} T0 is outside the allowed range [0, inf)")
    if t_end is not None and not t < float(t_end):
        raise bad("state/t", f"= {t!r} T0 is outside the allowed range [0, t_end = {float(t_end):g}) "
                             f"(the run already reached t_end)")
    h = number("state/h", st["h"])
    if h < 0.0:
        raise bad("state/h", f"= {h!r} T0 is outside the allowed range [0, inf)")
    for key in _STATE_COUNTERS:
        if key in st:
            c = st[key]
            if isinstance(c, bool) or not isinstance(c, (int, np.integer)) or c < 0:
                raise bad(f"state/{key}", f"= {_short(c)} is not a non-negative integer")
    for key in _STATE_CONTROLLER:
        if key in st and number(f"state/{key}", st[key]) < 0.0:
            raise bad(f"state/{key}", f"= {_short(st[key])} is outside the allowed range [0, inf)")
    if "rho_interval" in st:
        c = st["rho_interval"]
        if isinstance(c, bool) or not isinstance(c, (int, np.integer)) or c < 1:
            raise bad("state/rho_interval", f"= {_short(c)} is not an integer >= 1")
    if "t_end" in data:
        te = number("t_end", data["t_end"])
        if te <= 0.0:
            raise bad("t_end", f"= {te!r} T0 is outside the allowed range (0, inf)")
    if "atol" in data and data["atol"] is not None:
        at = number("atol", data["atol"])
        if at <= 0.0:
            raise bad("atol", f"= {at!r} R0^3 is outside the allowed range (0, inf)")
    if "grid" in data:
        g = data["grid"]
        if not (isinstance(g, np.ndarray) and g.dtype.kind == "f" and g.ndim == 1 and g.size > 0):
            raise bad("grid", f"= {_short(g)} is not a non-empty 1-d float array")
        if not np.all(np.isfinite(g)) or np.any(np.diff(g) <= 0):
            raise bad("grid", "is not finite and strictly increasing")
    for key in ("integrator", "model"):
        if key in data and not isinstance(data[key], str):
            raise bad(key, f"= {_short(data[key])} is not a name")
    if "recorder" in data and not isinstance(data["recorder"], Mapping):
        raise bad("recorder", f"is a {type(data['recorder']).__name__}, not a mapping")
    if table is not None:
        _check_pressure(V, theta, P, table, S, xi, bad)
    return dict(data) if not isinstance(data, dict) else data


#: bridges per block of the resume pressure check: its (block,) temporaries stay a few MB
#: instead of ~60 B per bridge of a whole-state check (a resumed L = 200 lattice has 2.4e7)
_CHECK_BLOCK = 1 << 18


def _check_pressure(V, theta, P, table, S, xi, bad) -> None:
    """P of every bridge against the table's sliding pressure at its (V, S, theta), 1e-3 relative.

    Block by block; the bridge named is the worst of the first block with a disagreement.
    """
    from pendular.bridge.tables import pscale, sliding_lookup_many

    n = V.shape[0]
    xi_all = np.broadcast_to(np.asarray(xi, dtype=np.float64), (n,))
    S_all = np.broadcast_to(np.asarray(S, dtype=np.float64), (n,))
    for lo in range(0, n, _CHECK_BLOCK):
        hi = min(n, lo + _CHECK_BLOCK)
        x, Vb, Pb, tb = xi_all[lo:hi], V[lo:hi], P[lo:hi], theta[lo:hi]
        V0, S0 = np.ascontiguousarray(Vb / x ** 3), np.ascontiguousarray(S_all[lo:hi] / x)
        P0, _, status = sliding_lookup_many(table, V0, S0, np.ascontiguousarray(tb))
        off = status != 0
        if off.any():
            k = int(np.flatnonzero(off)[0])
            raise bad(f"state/V[{lo + k}]", f"= {_num(Vb[k])} with theta = {_num(tb[k])} rad has no bridge in the "
                                            f"table (status {int(status[k])})")
        Pt = P0 / x
        scale = np.maximum(np.abs(Pt), 1.0 / (x * pscale(V0, S0)))
        err = np.abs(Pb - Pt) / scale
        if np.any(err > 1e-3):
            k = int(np.argmax(err))
            raise bad(f"state/P[{lo + k}]", f"= {_num(Pb[k])} disagrees with the table's {_num(Pt[k])} at V = "
                                            f"{_num(Vb[k])}, theta = {_num(tb[k])} rad (relative {err[k]:.2g} > 1e-3)")
