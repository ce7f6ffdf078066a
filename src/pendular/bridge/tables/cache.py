"""The on-disk cache of tables: paths, verified save and load, the build lock, :func:`get_table`."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from pendular.bridge.tables.grid import _crossing_band, _interleave, _sstar_axes
from pendular.bridge.tables.spec import TABLE_FORMAT, BridgeTable, SolverFns, TableSpec
from pendular.errors import DomainError


def cache_dir() -> Path:
    """Folder of cached tables: $PENDULAR_CACHE_DIR/tables, else platformdirs' user cache."""
    root = os.environ.get("PENDULAR_CACHE_DIR")
    if not root:
        import platformdirs
        root = platformdirs.user_cache_dir("pendular")
    return Path(root) / "tables"


def cache_path(spec: TableSpec, solver_version: str) -> Path:
    """File of the table for ``spec`` built by solver ``solver_version``."""
    key = json.dumps({"spec": dataclasses.asdict(spec), "format": TABLE_FORMAT, "solver": solver_version},
                     sort_keys=True)
    h = hashlib.sha256(key.encode()).hexdigest()[:16]
    return cache_dir() / f"bridge_table_{h}.npz"


_FLOAT_FIELDS = [f for f in BridgeTable._fields if f not in ("p", "b", "s", "p0", "b0", "band_lo", "band_hi", "pb")]

_STALE_TMP_S = 3600.0
"""Temporary files of a cache write older than this [s] are left over from a killed process."""


class TableCacheWarning(UserWarning):
    """A cached table was unusable (and is rebuilt) or could not be written (the table is used uncached)."""


class TableCacheError(DomainError):
    """A table file is not a usable table (damaged, truncated, empty, foreign); one line naming it."""


def _checksum(p, b, s, floats) -> str:
    """sha256 over the shapes and float64 bytes of the stored arrays (the integrity check of a cache file)."""
    h = hashlib.sha256()
    for a in (p, b, s, floats):
        a = np.ascontiguousarray(a, dtype=np.float64)
        h.update(repr(a.shape).encode())
        h.update(memoryview(a).cast("B"))
    return h.hexdigest()


def save_table(tab: BridgeTable, path: Path, spec: TableSpec, solver_version: str) -> None:
    """Write ``tab`` to ``path`` atomically (:func:`pendular.io.atomic.atomic_write`) with a sha256 checksum.

    Raises :class:`~pendular.errors.OutputError` (one line naming the path) when
    the folder cannot be made or the file cannot be written; an older file is then kept.
    """
    from pendular.io.atomic import atomic_write, describe_os_error
    from pendular.errors import OutputError

    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(describe_os_error(exc, path.parent, "creating")) from None
    floats = np.array([getattr(tab, k) for k in _FLOAT_FIELDS], dtype=np.float64)
    digest = _checksum(tab.p, tab.b, tab.s, floats)

    def _write(f) -> None:
        np.savez(f, p=tab.p, b=tab.b, s=tab.s, floats=floats,
                 float_names=np.array(_FLOAT_FIELDS), format=np.array(TABLE_FORMAT),
                 spec=np.array(json.dumps(dataclasses.asdict(spec))), solver=np.array(solver_version),
                 sha256=np.array(digest))

    atomic_write(path, _write)


def load_table(path: Path, spec: TableSpec | None = None) -> BridgeTable:
    """Read a table written by :func:`save_table` and verify it.

    Raises :class:`TableCacheError` (a DomainError, one line naming the file) on a
    foreign format, an empty, truncated or damaged file, a checksum mismatch,
    non-finite values, or arrays whose shapes do not fit the stored spec (or
    ``spec``, where given). Files of this format written before checksums were
    stored are verified by finiteness and shape only.
    """
    path = Path(path)
    try:
        if path.stat().st_size == 0:
            raise TableCacheError(f"table file {str(path)!r} is empty")
        with np.load(path, allow_pickle=False) as z:
            if not hasattr(z, "files"):
                raise TableCacheError(f"table file {str(path)!r} is not an .npz archive")
            fmt = str(z["format"])
            if fmt != TABLE_FORMAT:
                raise TableCacheError(f"table file {str(path)!r} has format {fmt[:60]!r}, expected {TABLE_FORMAT!r}")
            names = [str(n) for n in z["float_names"]]
            if names != _FLOAT_FIELDS:
                raise TableCacheError(f"table file {str(path)!r} has fields {names}, expected {_FLOAT_FIELDS}")
            raw_floats = z["floats"]
            p, b, s = (z[k] for k in ("p", "b", "s"))
            stored_spec = TableSpec(**json.loads(str(z["spec"])))
            digest = str(z["sha256"]) if "sha256" in z.files else None
    except TableCacheError:
        raise
    except Exception as exc:  # BadZipFile, CRC and zlib errors, EOF, a missing member, a bad spec
        text = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise TableCacheError(f"table file {str(path)!r} cannot be read ({type(exc).__name__}: {text})") from None
    for name, a in (("p", p), ("b", b), ("s", s), ("floats", raw_floats)):
        if a.dtype != np.float64:
            raise TableCacheError(f"table file {str(path)!r}: array {name} has dtype {a.dtype}, expected float64")
    if digest is not None and _checksum(p, b, s, raw_floats) != digest:
        raise TableCacheError(f"table file {str(path)!r} is corrupt (sha256 checksum mismatch)")
    for name, a in (("p", p), ("b", b), ("s", s)):
        if not np.all(np.isfinite(a)):
            raise TableCacheError(f"table file {str(path)!r} is corrupt (array {name} is not finite)")
    for want in (stored_spec,) if spec is None else (stored_spec, spec):
        shapes = {"p": (want.nx, want.nq, want.ntheta), "b": (want.nx, want.nq, want.ntheta),
                  "s": tuple(a.size for a in _sstar_axes(want))}
        for name, a in (("p", p), ("b", b), ("s", s)):
            if a.shape != shapes[name]:
                raise TableCacheError(f"table file {str(path)!r}: array {name} has shape {a.shape}, "
                                      f"its spec needs {shapes[name]}")
    if spec is not None and stored_spec != spec:
        raise TableCacheError(f"table file {str(path)!r} holds a table of another spec")
    p, b, s = (np.ascontiguousarray(a, dtype=np.float64) for a in (p, b, s))
    floats = dict(zip(names, (float(v) for v in raw_floats)))
    lo, hi = _crossing_band(s, stored_spec)
    return BridgeTable(p=p, b=b, s=s, p0=np.ascontiguousarray(p[:, 0, :]), b0=np.ascontiguousarray(b[:, 0, :]),
                       band_lo=lo, band_hi=hi, pb=_interleave(p, b), **floats)


@contextlib.contextmanager
def _cache_lock(path: Path):
    """Hold an exclusive flock on ``PATH.lock`` (next to the cache file) while a table is built.

    A second process building the same table waits here and then loads the
    first one's file. The lock file is removed on release; a waiter that then
    holds the lock of a removed file retries on the new one (same inode
    check), so removal never lets two builders in. Where no lock can be taken
    (no fcntl, read-only folder) the build goes on unlocked.
    """
    try:
        import fcntl
    except ImportError:  # not POSIX
        yield
        return
    lock = path.with_name(path.name + ".lock")
    fd = None
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
            fcntl.flock(fd, fcntl.LOCK_EX)
            try:
                same = os.path.samestat(os.fstat(fd), os.stat(lock))
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
            fd = None
    except OSError:
        if fd is not None:
            os.close(fd)
        fd = None
    except BaseException:
        if fd is not None:
            os.close(fd)
        raise
    try:
        yield
    finally:
        if fd is not None:
            try:
                os.unlink(lock)
            except OSError:
                pass
            os.close(fd)


def _remove_stale_tmp(folder: Path, max_age_s: float = _STALE_TMP_S) -> None:
    """Delete temporary files of table writes that a killed process left behind (older than ``max_age_s``)."""
    now = time.time()
    try:
        # .NAME.XXXXXX.tmp from atomic_write; NAMEXXXXXX.tmp.npz from the writer before it
        candidates = [*folder.glob(".bridge_table_*.tmp"), *folder.glob("bridge_table_*.tmp.npz")]
    except OSError:
        return
    for f in candidates:
        try:
            if now - f.stat().st_mtime > max_age_s:
                f.unlink()
        except OSError:
            pass


def _try_load(path: Path, spec: TableSpec) -> tuple[BridgeTable | None, str | None]:
    """(table, None) from a good cache file; (None, None) if there is none; (None, why) if it is unusable."""
    if not path.exists():
        return None, None
    try:
        return load_table(path, spec), None
    except TableCacheError as exc:
        return None, str(exc)


def _warn(msg: str) -> None:
    warnings.warn(msg, TableCacheWarning, stacklevel=3)


# Wall time of a build on 2 cores, t = _BUILD_FIXED_S + _BUILD_NODE_S (nx nq ntheta + _FOLD_COST n_S*).
# _BUILD_NODE_S: the difference of the default and fine tables' build_time_s (97 s, 243 s; session 7).
# _BUILD_FIXED_S: the first build of an install, which compiles the build kernels (7 s) and the serial
# check lookups of measure_errors (26 s); the exact solver is compiled before, at its import, and
# announced apart. Session 9, from CPU seconds on a loaded 2-core EPYC VM: 34 s of compiling (serial)
# and 35 s of solving on 2 threads (about 18 s of wall), less the node term's 11.5 s.
_BUILD_FIXED_S = 40.0
_BUILD_NODE_S = 3.7e-5
_FOLD_COST = 5.0  # one S* node (a fold by continuation, or a full solve) in sliding solves


def build_minutes(spec: TableSpec) -> int:
    """Rough wall time of building ``spec`` [min, rounded up]: for the notice before a build."""
    n_fold = math.prod(a.size for a in _sstar_axes(spec))
    t = _BUILD_FIXED_S + _BUILD_NODE_S * (spec.nx * spec.nq * spec.ntheta + _FOLD_COST * n_fold)
    return max(1, math.ceil(t / 60.0))


def _stderr_line(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def get_table(spec: TableSpec | str | None = None, *, progress: bool = True,
              solver: SolverFns | None = None, rebuild: bool = False, log=None) -> BridgeTable:
    """Load the cached table for ``spec`` (a TableSpec or preset name; default "default") or build and cache it.

    The cache file is verified on load (checksum, finiteness, shapes): a damaged,
    truncated or empty one is reported in one line and rebuilt. Builds of the
    same table by several processes are serialised by a lock file next to the
    cache file, so the work is done once and the others load its result. A cache
    that cannot be written (full disk, read-only folder) is reported and the
    built table is returned uncached. Reports go to ``log(msg)`` if given, else
    they are :class:`TableCacheWarning` warnings. Before a build one line says so,
    how long it takes and where the table will be cached: to ``log`` if given, else
    to stderr if ``progress`` (with the progress bar), else nowhere.
    """
    from pendular.bridge import tables as pkg
    from pendular.errors import OutputError

    # PRESETS, build_table and _default_solver are read from the package at call time, so
    # that replacing them there (tests, experiments) reaches this function
    presets = pkg.PRESETS
    spec = presets["default"] if spec is None else spec
    if isinstance(spec, str):
        if spec not in presets:
            raise DomainError(f"table preset {spec!r} is not one of {sorted(presets)}")
        spec = presets[spec]
    say = log or _warn
    solver = solver or pkg._default_solver()
    path = cache_path(spec, solver.version)
    if not rebuild:
        tab, _ = _try_load(path, spec)
        if tab is not None:
            return tab
    with _cache_lock(path):
        if not rebuild:
            tab, problem = _try_load(path, spec)  # again: another process may have built it meanwhile
            if tab is not None:
                return tab
            if problem:
                say(f"{problem}; rebuilding it")
        _remove_stale_tmp(path.parent)
        note = log if log is not None else (_stderr_line if progress else None)
        if note is not None:
            note(f"pendular: building the bridge table once (about {build_minutes(spec)} min); "
                 f"it will be cached at {path}")
        tab = pkg.build_table(spec, progress=progress, solver=solver)
        try:
            save_table(tab, path, spec, solver.version)
        except OutputError as exc:
            say(f"table not cached: {exc}")
    return tab
