"""One way to write a file: all of it under its final name, or nothing.

Every file the package writes (results, checkpoints, prepared beds, table
caches, figures) goes through :func:`atomic_write`: the content is written to a
temporary file in the destination's directory, flushed and fsync'ed, then
renamed over the destination (``os.replace`` is atomic on POSIX within one
file system). On any failure, including KeyboardInterrupt, the temporary file
is removed and the old destination is left untouched.

A process killed outright (SIGKILL, the OOM killer, a power cut) cannot clean
up, so the temporary name carries the writer's pid, ``.NAME.<pid>.XXXXXXXX.tmp``,
and every write first removes the siblings ``.NAME.<pid>.*.tmp`` of the same
destination whose process no longer exists (never those of a live process,
which may be writing right now).

Errors of the file system become :class:`pendular.errors.OutputError` with one
line that names the path ("no space left writing PATH", "permission denied
writing PATH", ...), so the CLI prints it and exits with status 2.

Libraries that write through their own C code (HDF5) are not handed the
temporary path: they render into memory (``bytes``) and this module writes the
bytes, so a full disk is an ``OSError`` here and never a crash inside HDF5.
"""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from pendular.errors import OutputError

__all__ = ["atomic_write", "write_bytes_atomic", "describe_os_error", "TMP_SUFFIX", "remove_orphans"]

#: Suffix of the temporary files (``.NAME.<pid>.XXXXXXXX.tmp`` next to the destination).
TMP_SUFFIX = ".tmp"

_WHY = {
    errno.ENOSPC: "no space left",
    errno.EDQUOT: "disk quota exceeded",
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied",
    errno.EROFS: "read-only file system",
    errno.ENOENT: "directory does not exist",
    errno.ENOTDIR: "a parent is not a directory",
    errno.ENAMETOOLONG: "file name too long",
    errno.EISDIR: "is a directory",
}


def describe_os_error(exc: OSError, path: str | os.PathLike[str], action: str = "writing") -> str:
    """One line for an OSError met while writing ``path``: "no space left writing PATH"."""
    why = _WHY.get(exc.errno or -1, exc.strerror or type(exc).__name__)
    shown = str(path)
    if len(shown) > 200:
        shown = shown[:90] + "..." + shown[-90:]
    return f"{why} {action} {shown!r}"


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _tmp_prefix(name: str) -> str:
    return f".{name[:200]}."


def _pid_alive(pid: int) -> bool:
    """True unless no process ``pid`` exists (a process of another user counts as alive)."""
    if pid <= 0:
        return True   # not a pid we wrote: leave the file alone
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True
    return True


def remove_orphans(path: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files of ``path`` left by writers that died (``.NAME.<pid>.*.tmp``, pid gone).

    Files of live processes and files that do not follow the pattern are kept.
    Returns the removed paths. File-system errors are ignored (a later write retries).
    """
    p = Path(path)
    directory = p.parent if str(p.parent) else Path(".")
    prefix = _tmp_prefix(p.name)
    removed: list[Path] = []
    try:
        names = os.listdir(directory)
    except OSError:
        return removed
    for name in names:
        if not (name.startswith(prefix) and name.endswith(TMP_SUFFIX)):
            continue
        pid_text, dot, rest = name[len(prefix):].partition(".")
        if not (dot and pid_text.isdigit() and rest.endswith(TMP_SUFFIX) and len(rest) > len(TMP_SUFFIX)):
            continue
        if _pid_alive(int(pid_text)):
            continue
        try:
            os.unlink(directory / name)
            removed.append(directory / name)
        except OSError:
            pass
    return removed


def atomic_write(path: str | os.PathLike[str], write: Callable[[BinaryIO], None]) -> Path:
    """Write ``path`` atomically: ``write(fh)`` fills a temporary binary file, then it is renamed.

    ``write`` receives an open binary file object positioned at 0. Returns the
    destination path. Raises :class:`OutputError` (one line naming the path)
    for file-system errors; any other exception from ``write`` propagates
    after the temporary file is removed.
    """
    p = Path(path)
    directory = p.parent if str(p.parent) else Path(".")
    remove_orphans(p)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f"{_tmp_prefix(p.name)}{os.getpid()}.", suffix=TMP_SUFFIX,
                                   dir=directory)
    except OSError as exc:
        raise OutputError(describe_os_error(exc, p)) from None
    try:
        try:
            os.fchmod(fd, 0o666 & ~_umask())   # mkstemp makes 0600; a results file is as any other file
            with os.fdopen(fd, "wb") as fh:
                write(fh)
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, p)
        except OSError as exc:
            raise OutputError(describe_os_error(exc, p)) from None
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return p


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes | bytearray | memoryview) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""
    view = memoryview(data)

    def _write(fh: BinaryIO) -> None:
        fh.write(view)

    return atomic_write(path, _write)
