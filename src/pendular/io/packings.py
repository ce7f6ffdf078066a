"""Bead packings in: CSV tables, LAMMPS/LIGGGHTS text dumps, prepared beds; CSV out.

Every source ends in a :class:`Packing` in R0 units (docs/SPEC.md: R0 = the
largest bead radius R+): centres shifted so the box starts at the origin,
wrapped into the box along periodic axes, and checked (finite centres,
positive radii, a periodic box larger than a bead, overlaps within
``overlap_tolerance`` of the smaller radius). ``length_unit=None`` divides all
lengths by the largest radius in the file; a number is the file's length per
R0 (e.g. 1e-3 for a dump in metres of beads with R0 = 1 mm).

Overlaps: soft-sphere DEM packings overlap a little at every contact (a
settled LIGGGHTS pour: median 0.3 %, largest ~2 % of the radius). Overlaps up
to ``overlap_tolerance`` (default 5 %) are contacts, gap 0, for the network
builders; a larger one is an error naming the two beads (ids from the file,
and their lines), the overlap and the limit.

Every problem with the input is one :class:`~pendular.errors.DomainError`
line naming the file and, where it applies, the line number
("pour.dump, line 2051: radius = -0.0009 (bead id 2040) must be > 0");
problems with the options (unknown format, length_unit <= 0) and unreadable
files are :class:`~pendular.errors.ConfigError`.

The prepared-bed netCDF (``write_prepared``, ``read_prepared``/``read_bed``,
``packing_of``) lives in :mod:`pendular.io.beds`; the old names here still work.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from pendular.errors import ConfigError, DomainError

__all__ = ["Packing", "read_packing", "detect_format", "check_packing", "read_csv", "read_lammps_dump",
           "write_csv", "FORMATS", "write_prepared", "read_prepared", "read_bed", "packing_of"]

#: accepted values of ``format``
FORMATS = ("auto", "csv", "lammps", "bed")

_LAMMPS_SUFFIXES = (".dump", ".lammpstrj", ".lammps", ".liggghts", ".lmp", ".atom")
_BED_SUFFIXES = (".nc", ".h5", ".hdf5", ".nc4")
_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"


@dataclass(frozen=True, eq=False)
class Packing:
    """Beads in R0 units: centres (n, 3) in [0, box) along periodic axes, radii (n,), box (3,) lengths
    from the origin, periodic (3 bools).

    R0: the length, in the file's unit, that became 1 (e.g. 0.001 for a dump in
    metres of beads whose largest radius is 1 mm; 1.0 for files already in R0).
    source: the file it came from ("" if built in memory). ids: int64 (n,) bead
    ids from the file (LAMMPS ``id``, a CSV ``id`` column) or 0..n-1.
    """

    centres: np.ndarray
    radii: np.ndarray
    box: np.ndarray
    periodic: tuple[bool, bool, bool]
    R0: float = 1.0
    source: str = ""
    ids: np.ndarray | None = field(default=None)
    #: (centres, a, b): the pairs (a, b) of ``network.packing.candidate_pairs(centres, box, periodic,
    #: 2 max(radii))`` that the reader's overlap check found, for the centres array it checked (valid while
    #: that is ``self.centres`` itself, so a ``dataclasses.replace`` of the centres drops them); else None.
    #: A trajectory's contact search reuses them instead of searching again.
    candidates: tuple[np.ndarray, np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "periodic", tuple(bool(p) for p in self.periodic))
        if self.ids is None:
            object.__setattr__(self, "ids", np.arange(np.asarray(self.radii).size, dtype=np.int64))

    @property
    def n_beads(self) -> int:
        return self.radii.size


# ---------------------------------------------------------------- messages, text, numbers

def _where(src: str, line: int | None) -> str:
    return f"{src}, line {line}" if line else src


def _err(src: str, line: int | None, msg: str) -> DomainError:
    return DomainError(f"{_where(src, line)}: {msg}")


def _read_lines(path: Path, what: str) -> list[str]:
    """The file's lines as text; one error line for unreadable files and non-UTF-8 bytes."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {str(path)!r}: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        col = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise _err(str(path), line, f"byte 0x{data[exc.start]:02x} at column {col} is not UTF-8 text "
                                    f"(a binary file? a {what} must be text)") from None
    if text.startswith("\ufeff"):
        text = text[1:]
    k = text.find("\x00")
    if k >= 0:
        raise _err(str(path), text.count("\n", 0, k) + 1, f"NUL byte: a binary file, not a {what}")
    # split on newlines only (str.splitlines also splits on \f, \v, \x1c, ..., which would shift line numbers)
    return [ln[:-1] if ln.endswith("\r") else ln for ln in text.split("\n")]


def _numbers(rows: list[list[str]], lines: Sequence[int], cols: Sequence[int], names: Sequence[str],
             src: str) -> np.ndarray:
    """float64 (len(rows), len(cols)) from the given columns; one error naming the line and column."""
    flat = [row[c] for row in rows for c in cols]
    try:
        return np.array(flat, dtype=np.float64).reshape(len(rows), len(cols))
    except ValueError:
        pass
    for row, ln in zip(rows, lines):
        for c in cols:
            try:
                float(row[c])
            except ValueError:
                raise _err(src, ln, f"{names[c]} = {row[c]!r} is not a number") from None
    # numpy refused a spelling that Python's float accepts (e.g. "1_000"): convert one by one
    return np.array([float(t) for t in flat], dtype=np.float64).reshape(len(rows), len(cols))


def _integers(values: np.ndarray, lines: Sequence[int], name: str, src: str) -> np.ndarray:
    bad = np.flatnonzero(~np.isfinite(values) | (values != np.round(values)) | (np.abs(values) > 2.0 ** 62))
    if bad.size:
        k = int(bad[0])
        raise _err(src, lines[k], f"{name} = {float(values[k])!r} is not an integer")
    return values.astype(np.int64)


# ---------------------------------------------------------------- the common check

#: Largest distance of a centre from the packing's middle, in smallest radii (double precision keeps
#: contacts resolved to about 1e-4 of a radius up to this).
MAX_SPAN = 1e12


def check_packing(centres: np.ndarray, radii: np.ndarray, box: np.ndarray, periodic: Sequence[bool], *,
                  max_overlap: float = 0.05, source: str = "packing", ids: np.ndarray | None = None,
                  lines: Sequence[int] | None = None) -> dict[str, float]:
    """Raise DomainError naming the first problem: bad centres or radii, a periodic box smaller than a bead,
    an overlap beyond ``max_overlap`` x the smaller radius (the pair named by ``ids`` and ``lines``).

    Lengths in any one unit; centres may lie anywhere (periodic axes use the
    minimum image). Returns the overlap statistics of the pairs in contact:
    ``n_beads``, ``n_overlaps`` (pairs with a negative gap), ``median_overlap``,
    ``max_overlap`` (relative to the smaller radius, 0 if none).
    """
    return _check_packing(centres, radii, box, periodic, max_overlap=max_overlap, source=source, ids=ids,
                          lines=lines)[0]


def _check_packing(centres, radii, box, periodic, *, max_overlap: float = 0.05, source: str = "packing",
                   ids=None, lines=None) -> tuple[dict[str, float], tuple[np.ndarray, np.ndarray] | None]:
    """:func:`check_packing` and the candidate pairs of its overlap search: (stats, (a, b)); the pairs
    are those of ``candidate_pairs`` at reach 2 max(radii) on the centres (periodic axes wrapped)."""
    centres = np.asarray(centres, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    box = np.asarray(box, dtype=np.float64).reshape(3)
    n = radii.size
    ids = np.arange(n) if ids is None else np.asarray(ids)

    def who(k: int) -> str:
        s = f"bead id {int(ids[k])}"
        return s + (f" (line {lines[k]})" if lines is not None else "")

    if centres.shape != (n, 3):
        raise DomainError(f"{source}: centres have shape {centres.shape}, expected ({n}, 3)")
    if n == 0:
        raise DomainError(f"{source}: no beads")
    bad = np.flatnonzero(~np.isfinite(centres).all(axis=1))
    if bad.size:
        k = int(bad[0])
        raise _err(source, None if lines is None else lines[k],
                   f"centre {tuple(float(v) for v in centres[k])} of {who(k)} is not finite")
    bad = np.flatnonzero(~(np.isfinite(radii) & (radii > 0)))
    if bad.size:
        k = int(bad[0])
        raise _err(source, None if lines is None else lines[k], f"radius = {float(radii[k]):g} of {who(k)} "
                   "must be finite and > 0")
    if not (np.isfinite(max_overlap) and 0 <= max_overlap < 1):
        raise ConfigError(f"overlap_tolerance = {max_overlap!r} is outside the allowed range [0, 1) "
                          "(a fraction of the smaller radius)")
    d = 2 * float(radii.max())
    # a coordinate far beyond the others (a wrong exponent, 1e300): contacts at bead scale cannot be resolved
    # in double precision there, and the neighbour search would overflow computing squared distances
    off = np.abs(centres - np.median(centres, axis=0)).max(axis=1)
    k = int(np.argmax(off))
    if off[k] > MAX_SPAN * float(radii.min()):
        raise _err(source, None if lines is None else lines[k],
                   f"centre {tuple(float(v) for v in centres[k])} of {who(k)} lies {off[k]:.3g} from the middle "
                   f"of the packing, more than {MAX_SPAN:g} times the smallest radius {float(radii.min()):g}: "
                   f"is a number wrong?")
    for ax, name in enumerate("xyz"):
        if periodic[ax] and box[ax] > MAX_SPAN * float(radii.min()):
            raise DomainError(f"{source}: periodic box length L{name} = {box[ax]:g} is more than {MAX_SPAN:g} times "
                              f"the smallest radius {float(radii.min()):g}: is a number wrong?")
        if periodic[ax] and not (np.isfinite(box[ax]) and box[ax] > d):
            raise DomainError(f"{source}: periodic box length L{name} = {box[ax]:g} is smaller than a bead "
                              f"(largest diameter {d:g})")
    from pendular.network.packing import candidate_pairs

    per = np.array([bool(p) for p in periodic])
    X = centres.copy()
    for ax in range(3):
        if per[ax]:
            X[:, ax] = np.mod(X[:, ax], box[ax])
    a, b = candidate_pairs(X, box, per, d)
    stats = {"n_beads": float(n), "n_overlaps": 0.0, "median_overlap": 0.0, "max_overlap": 0.0}
    if a.size == 0:
        return stats, (a, b)
    dv = X[b] - X[a]
    for ax in range(3):
        if per[ax]:
            dv[:, ax] -= box[ax] * np.round(dv[:, ax] / box[ax])
    ov = (radii[a] + radii[b] - np.sqrt(np.einsum("ij,ij->i", dv, dv))) / np.minimum(radii[a], radii[b])
    pos = ov[ov > 0]
    if pos.size:
        stats.update(n_overlaps=float(pos.size), median_overlap=float(np.median(pos)),
                     max_overlap=float(pos.max()))
    k = int(np.argmax(ov))
    if ov[k] > max_overlap:
        nbad = int((ov > max_overlap).sum())
        raise DomainError(f"{source}: {who(a[k])} and {who(b[k])} overlap by {ov[k]:.4g} of the smaller radius "
                          f"({100 * ov[k]:.3g} %); allowed overlap_tolerance = {max_overlap:g} "
                          f"({100 * max_overlap:g} %); {nbad} pair(s) over the limit")
    return stats, (a, b)


def _finish(centres, radii, ids, lines, lo, L, periodic, overlap_tolerance, src, length_unit) -> Packing:
    """Wrap periodic axes, shift to the origin, scale to R0, check; the Packing."""
    centres = np.asarray(centres, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    periodic = tuple(bool(p) for p in periodic)
    _check_beads(centres, radii, ids, lines, src)   # per-bead checks first: they name the line
    if length_unit is None:
        R0 = float(radii.max())
    else:
        try:
            R0 = float(length_unit)
        except (TypeError, ValueError):
            raise ConfigError(f"{src}: length_unit = {length_unit!r} must be a number (the file's length per "
                              "R0) or None (the largest radius)") from None
        if not (math.isfinite(R0) and R0 > 0):
            raise ConfigError(f"{src}: length_unit = {length_unit!r} is outside the allowed range (0, inf) "
                              "(the file's length per R0; None = the largest radius)")
    lo = np.asarray(lo, dtype=np.float64)
    L = np.asarray(L, dtype=np.float64)
    for ax, name in enumerate("xyz"):
        if periodic[ax] and not (math.isfinite(L[ax]) and L[ax] > 0):
            raise DomainError(f"{src}: periodic box length L{name} = {L[ax]:g} must be > 0")
    c = centres - lo
    for ax in range(3):
        if periodic[ax]:
            c[:, ax] = np.mod(c[:, ax], L[ax])
    c = c / R0
    box = L / R0
    for ax in range(3):
        if periodic[ax]:
            col = c[:, ax]
            col[col >= box[ax]] -= box[ax]     # np.mod of a tiny negative can round to L itself
            col[col < 0] = 0.0
    r = radii / R0
    _, pairs = _check_packing(c, r, box, periodic, max_overlap=overlap_tolerance, source=src, ids=ids, lines=lines)
    # the check's wrap of c is the identity (c is in [0, box) on periodic axes), so its pairs are c's
    return Packing(c, r, box, periodic, R0=R0, source=src, ids=np.asarray(ids, dtype=np.int64), candidates=(c, *pairs))


def _check_beads(centres, radii, ids, lines, src) -> None:
    if radii.size == 0:
        raise DomainError(f"{src}: no beads")
    bad = np.flatnonzero(~np.isfinite(centres).all(axis=1))
    if bad.size:
        k = int(bad[0])
        raise _err(src, lines[k], f"centre ({', '.join(f'{v:g}' for v in centres[k])}) of bead id {int(ids[k])} "
                                  "is not finite")
    bad = np.flatnonzero(~(np.isfinite(radii) & (radii > 0)))
    if bad.size:
        k = int(bad[0])
        raise _err(src, lines[k], f"radius = {float(radii[k]):g} (bead id {int(ids[k])}) must be finite and > 0")
    order = np.argsort(ids, kind="stable")
    dup = np.flatnonzero(np.diff(ids[order]) == 0)
    if dup.size:
        k1, k2 = int(order[dup[0]]), int(order[dup[0] + 1])
        raise _err(src, lines[k2], f"bead id {int(ids[k2])} repeats the id of line {lines[k1]}")


def _box_from(box, periodic, centres, radii, src):
    """Given box (3,) lengths from the origin, or (2, 3) [lo, hi], or None (the beads' bounding box)."""
    if box is None:
        if any(periodic):
            raise ConfigError(f"{src}: periodic axes need a box: pass box=(Lx, Ly, Lz) or "
                              "((xlo, ylo, zlo), (xhi, yhi, zhi)) in the file's length unit")
        lo = (centres - radii[:, None]).min(0)
        hi = (centres + radii[:, None]).max(0)
        return lo, hi - lo
    try:
        b = np.asarray(box, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"box = {box!r}: give (Lx, Ly, Lz) or ((xlo, ylo, zlo), (xhi, yhi, zhi))") from None
    if b.shape == (3,):
        lo, L = np.zeros(3), b
    elif b.shape == (2, 3):
        lo, L = b[0], b[1] - b[0]
    else:
        raise ConfigError(f"box has shape {b.shape}; give (Lx, Ly, Lz) or ((xlo, ylo, zlo), (xhi, yhi, zhi))")
    if not (np.isfinite(L).all() and (L > 0).all()):
        raise ConfigError(f"box = {box!r}: the lengths must be finite and > 0")
    return lo, L


def _periodic_arg(periodic) -> tuple[bool, bool, bool] | None:
    if periodic is None:
        return None
    try:
        p = tuple(bool(v) for v in periodic)
    except TypeError:
        raise ConfigError(f"periodic = {periodic!r}: give three booleans (x, y, z)") from None
    if len(p) != 3:
        raise ConfigError(f"periodic = {periodic!r}: give three booleans (x, y, z)")
    return p


def _frame_arg(frame) -> int:
    if isinstance(frame, bool) or int(frame) != frame:
        raise ConfigError(f"frame = {frame!r} must be an integer (0 = first, -1 = last)")
    return int(frame)


# ---------------------------------------------------------------- CSV

_RADIUS_NAMES = (("r", 1.0), ("radius", 1.0), ("rad", 1.0), ("diameter", 0.5), ("d", 0.5), ("diam", 0.5))
_BOX_COMMENT = re.compile(r"^#\s*box\s+(\S+)\s+(\S+)\s+(\S+)\s+periodic\s+([01])\s+([01])\s+([01])")


def read_csv(path: str | Path, *, box=None, periodic=None, length_unit=None,
             overlap_tolerance: float = 0.05) -> Packing:
    """Read centres and radii (and the box, if written by :func:`write_csv`) from a CSV file.

    Columns x, y, z and r (or radius, diameter, d) named in a header line (any
    order, extra columns ignored and may hold text, an ``id`` column gives the
    bead ids); comma, semicolon or whitespace separated; lines starting with
    ``#`` are comments; without a header the first four columns are x, y, z, r.
    box: (3,) lengths from the origin or (2, 3) [lo, hi] in the file's unit;
    None: the ``# box ... periodic ...`` comment of :func:`write_csv`, else the
    beads' bounding box (not periodic). periodic: three booleans; None: from
    the comment, else (True, True, False) when a box is given, else all False.
    length_unit None: the largest radius, except for a file of :func:`write_csv`
    (its comment says "lengths in R0": then 1). Beads keep the file's order.
    """
    path = Path(path)
    src = str(path)
    periodic = _periodic_arg(periodic)
    raw = _read_lines(path, "packing file")
    file_box = file_per = None
    file_in_R0 = False
    for k, ln in enumerate(raw):
        m = _BOX_COMMENT.match(ln.strip())
        if m:
            try:
                file_box = np.array([float(v) for v in m.groups()[:3]])
            except ValueError:
                raise _err(src, k + 1, f"box comment {ln.strip()!r} has a length that is not a number") from None
            file_per = tuple(v == "1" for v in m.groups()[3:])
            file_in_R0 = "(lengths in R0)" in ln
            break
    content = [(k + 1, ln) for k, ln in enumerate(raw) if ln.strip() and not ln.lstrip().startswith("#")]
    if not content:
        raise DomainError(f"{src}: empty packing file (no header and no data rows)")
    first = content[0][1]
    sep = "," if "," in first else (";" if ";" in first else None)

    def split(ln: str) -> list[str]:
        return [t.strip().strip('"').strip("'") for t in ln.split(sep)]

    tokens0 = split(first)
    try:
        [float(t) for t in tokens0]
        header = None
    except ValueError:
        header = [t.lower() for t in tokens0]
    head_line = content[0][0]
    body = content[1:] if header is not None else content
    if not body:
        raise _err(src, head_line, "a header but no data rows")
    rows = [split(ln) for _, ln in body]
    lines = [k for k, _ in body]
    ncol = len(header) if header is not None else len(rows[0])
    for row, ln in zip(rows, lines):
        if len(row) != ncol:
            ref = f"the header on line {head_line}" if header is not None else f"line {lines[0]}"
            raise _err(src, ln, f"{len(row)} value{'s' if len(row) != 1 else ''}, but {ref} has {ncol} columns")
    if header is None:
        if ncol < 4:
            raise _err(src, lines[0], f"{ncol} columns without a header; expected x, y, z, r (or a header line)")
        names = ["x", "y", "z", "r"] + [f"column {c + 1}" for c in range(4, ncol)]
        cols, scale_r, id_col = {"x": 0, "y": 1, "z": 2, "r": 3}, 1.0, None
    else:
        names = header
        cols, scale_r, id_col = _pick_columns(header, src, head_line)
    use = [cols["x"], cols["y"], cols["z"], cols["r"]] + ([id_col] if id_col is not None else [])
    data = _numbers(rows, lines, use, names, src)
    centres = data[:, :3]
    radii = data[:, 3] * scale_r
    ids = (_integers(data[:, 4], lines, "id", src) if id_col is not None
           else np.arange(len(rows), dtype=np.int64))
    _check_beads(centres, radii, ids, lines, src)
    if box is None and file_box is not None:
        box = file_box
        if periodic is None:
            periodic = file_per
    if periodic is None:
        periodic = (True, True, False) if box is not None else (False, False, False)
    if length_unit is None and file_in_R0:
        length_unit = 1.0      # written by write_csv: the file says its lengths are in R0
    lo, L = _box_from(box, periodic, centres, radii, src)
    return _finish(centres, radii, ids, lines, lo, L, periodic, overlap_tolerance, src, length_unit)


def _pick_columns(names: list[str], src: str, line: int) -> tuple[dict[str, int], float, int | None]:
    seen: dict[str, int] = {}
    for k, n in enumerate(names):
        if n in seen and n in ("x", "y", "z", "id") + tuple(nm for nm, _ in _RADIUS_NAMES):
            raise _err(src, line, f"column {n!r} appears twice (columns {seen[n] + 1} and {k + 1})")
        seen.setdefault(n, k)
    out: dict[str, int] = {}
    for c in ("x", "y", "z"):
        if c not in seen:
            raise _err(src, line, f"missing column {c!r} (columns: {', '.join(names)})")
        out[c] = seen[c]
    for name, scale in _RADIUS_NAMES:
        if name in seen:
            out["r"] = seen[name]
            return out, scale, seen.get("id")
    raise _err(src, line, f"missing column 'radius' (or r, diameter, d) (columns: {', '.join(names)})")


def write_csv(packing: Packing, path: str | Path) -> None:
    """Write ``id,x,y,z,radius`` (R0 units) with comment lines giving the box, periodicity and R0 (atomic)."""
    from pendular.io.atomic import write_bytes_atomic

    out = [f"# box {' '.join(f'{v:.17g}' for v in packing.box)} periodic "
           f"{' '.join(str(int(p)) for p in packing.periodic)} (lengths in R0)",
           f"# R0 = {packing.R0:.17g} (length unit of the source {packing.source or '-'} per R0)",
           "id,x,y,z,radius"]
    for i, (x, y, z), r in zip(packing.ids, packing.centres, packing.radii):
        out.append(f"{int(i)},{x:.17g},{y:.17g},{z:.17g},{r:.17g}")
    write_bytes_atomic(path, ("\n".join(out) + "\n").encode())


# ---------------------------------------------------------------- LAMMPS / LIGGGHTS dumps

_COORDS = ((("x", "y", "z"), False), (("xu", "yu", "zu"), False), (("xs", "ys", "zs"), True),
           (("xsu", "ysu", "zsu"), True))
_FLAG = re.compile(r"^(pp|[fsm][fsm])$")


def read_lammps_dump(path: str | Path, *, frame: int = -1, box=None, periodic=None, length_unit=None,
                     overlap_tolerance: float = 0.05) -> Packing:
    """Read one frame of a LAMMPS/LIGGGHTS text dump (``ITEM: ATOMS id type x y z radius ...``).

    Columns: coordinates x y z (or unwrapped xu yu zu, or scaled xs ys zs /
    xsu ysu zsu) and radius (or diameter) are required, ``id`` optional (bead
    ids; atoms are sorted by id), any other columns (type, vx, fx, omegax, ...)
    are ignored. The box and its periodicity come from ``ITEM: BOX BOUNDS``
    (``pp`` = periodic; ``ff``, ``fm``, ``ss``, ``sm``, ... = open) unless
    ``box`` / ``periodic`` are given. Triclinic boxes are refused. Beads
    outside a periodic box are wrapped. frame: index of the frame (0 = first,
    -1 = last). Items other than TIMESTEP, NUMBER OF ATOMS, BOX BOUNDS and
    ATOMS (UNITS, TIME, ...) are skipped.
    """
    path = Path(path)
    src = str(path)
    frame = _frame_arg(frame)
    periodic = _periodic_arg(periodic)
    text = _read_lines(path, "dump file")
    starts = [k for k, ln in enumerate(text) if ln.startswith("ITEM: TIMESTEP")]
    if not starts:
        filled = [k for k, ln in enumerate(text) if ln.strip()]
        if not filled:
            raise DomainError(f"{src}: empty dump file")
        raise _err(src, filled[0] + 1, f"not a LAMMPS dump: no 'ITEM: TIMESTEP' line (this line reads "
                                       f"{text[filled[0]][:60]!r})")
    for k in range(starts[0]):
        if text[k].strip():
            if not text[k].startswith("ITEM:"):
                raise _err(src, k + 1, f"not a LAMMPS dump: {text[k][:60]!r} before the first 'ITEM: TIMESTEP'")
            break
    nfr = len(starts)
    if not -nfr <= frame < nfr:
        raise DomainError(f"{src}: frame = {frame} but the dump has {nfr} frame(s) "
                          f"(0..{nfr - 1}, or -1 for the last)")
    fi = frame % nfr
    s, e = starts[fi], (starts[fi + 1] if fi + 1 < nfr else len(text))
    hint = " (a truncated last frame? pass frame=-2 for the one before)" if fi == nfr - 1 and nfr > 1 else ""
    return parse_dump_frame(text, s, e, src, hint=hint, box=box, periodic=periodic, length_unit=length_unit,
                            overlap_tolerance=overlap_tolerance)[1]


class _Block:
    """The atom rows of a dump frame, checked to hold ``ncols`` whitespace-separated values each."""

    def __init__(self, rows: list[str]):
        self.rows = rows

    def numbers(self, cols: Sequence[int]) -> np.ndarray | None:
        """float64 (n, len(cols)) of the given columns (np.loadtxt, C speed); None where it refuses a value
        (the caller's generic conversion then names the line)."""
        import warnings

        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                out = np.loadtxt(self.rows, dtype=np.float64, usecols=tuple(cols), comments=None, ndmin=2)
        except ValueError:
            return None
        return out if out.shape == (len(self.rows), len(cols)) else None


_WHITE = np.zeros(256, bool)
_WHITE[[9, 10, 11, 12, 13, 32]] = True


def _atoms_block(text, j0: int, j1: int, n: int, ncols: int) -> _Block | None:
    """The n atom rows ``text[j0:j0 + n]`` as a :class:`_Block` if they are exactly n plain ASCII lines of
    ``ncols`` values each (no blank or ITEM: line among them); else None (the generic line-by-line path).
    Vectorised: the values of each row are counted on the bytes of the joined block."""
    if j1 - j0 != n:
        return None
    try:
        rows = text[j0:j1]
    except (TypeError, KeyError, IndexError):
        return None
    if not isinstance(rows, list) or len(rows) != n:
        return None
    blob = "\n".join(rows)
    if "ITEM:" in blob:
        return None
    try:
        b = np.frombuffer(blob.encode("ascii"), np.uint8)
    except UnicodeEncodeError:
        return None
    white = _WHITE[b]
    starts = np.flatnonzero(~white & np.concatenate(([True], white[:-1])))     # the first byte of each value
    row = np.searchsorted(np.flatnonzero(b == 10), starts)
    if starts.size != n * ncols or not np.array_equal(np.bincount(row, minlength=n), np.full(n, ncols)):
        return None
    return _Block(rows)


def parse_dump_frame(text, s: int, e: int, src: str, *, hint: str = "", box=None, periodic=None,
                     length_unit=None, overlap_tolerance: float = 0.05) -> tuple[int | None, Packing]:
    """(TIMESTEP value or None, Packing) of the dump frame in lines ``text[s:e]`` (0-based line indices).

    ``text`` is indexed by file line index (messages name line k + 1); it may be any object
    with ``__getitem__`` over [s, e), so a reader can hand over one frame of a large file.
    ``periodic`` must already be a tuple of 3 bools or None. Used by :func:`read_lammps_dump`
    and :mod:`pendular.io.trajectory`.
    """
    timestep = None
    n = None
    bounds = flags = None
    atoms = None
    k = s
    while k < e:
        ln = text[k]
        if not ln.strip():
            k += 1
            continue
        if not ln.startswith("ITEM:"):
            raise _err(src, k + 1, f"expected an 'ITEM:' line, got {ln[:60]!r}" + hint)
        item = ln[5:].strip()
        if item.startswith("TIMESTEP"):
            if k + 1 >= e or not text[k + 1].strip().lstrip("-").isdigit():
                raise _err(src, k + 2, "the TIMESTEP value must be an integer" + hint)
            timestep = int(text[k + 1].strip())
            k += 2
        elif item.startswith("NUMBER OF ATOMS"):
            v = text[k + 1].strip() if k + 1 < e else ""
            if not v.isdigit():
                raise _err(src, k + 2, f"NUMBER OF ATOMS = {v!r} must be a non-negative integer" + hint)
            n = int(v)
            if n == 0:
                raise _err(src, k + 2, "NUMBER OF ATOMS = 0: the frame has no beads")
            k += 2
        elif item.startswith("BOX BOUNDS"):
            flags, bounds = _box_bounds(text, k, e, src, hint)
            k += 4
        elif item.startswith("ATOMS"):
            if n is None:
                raise _err(src, k + 1, "ITEM: ATOMS before ITEM: NUMBER OF ATOMS")
            names = item.split()[1:]
            if not names:
                raise _err(src, k + 1, "ITEM: ATOMS names no columns (expected e.g. 'id type x y z radius')")
            block = _atoms_block(text, k + 1, min(k + 1 + n, e), n, len(names))
            if block is not None:       # n plain rows of len(names) values right after the header
                atoms = (k + 1, names, block)
                k += 1 + n
                continue
            rows_at = []
            j = k + 1
            while j < e and len(rows_at) < n and not text[j].startswith("ITEM:"):
                if text[j].strip():       # blank lines (a file's last newline) are no atoms
                    rows_at.append(j)
                j += 1
            if len(rows_at) < n:
                raise _err(src, k + 1, f"NUMBER OF ATOMS = {n} but only {len(rows_at)} atom lines follow" + hint)
            atoms = (k + 1, names, rows_at)
            k = j
        else:   # UNITS, TIME, or anything newer: skip its value lines
            k += 1
            while k < e and not text[k].startswith("ITEM:"):
                k += 1
    if n is None or bounds is None or atoms is None:
        miss = [nm for nm, v in (("NUMBER OF ATOMS", n), ("BOX BOUNDS", bounds), ("ATOMS", atoms)) if v is None]
        raise _err(src, s + 1, f"the frame starting here lacks ITEM: {', '.join(miss)}" + hint)
    head, names, rows_at = atoms
    block = None
    if isinstance(rows_at, _Block):     # the fast path: rows checked, converted below by np.loadtxt
        block, rows_at = rows_at, range(head, head + len(rows_at.rows))
        lines = np.arange(head + 1, head + 1 + len(block.rows), dtype=np.int64)
    else:
        rows = [text[j].split() for j in rows_at]
        lines = [j + 1 for j in rows_at]
        for row, ln in zip(rows, lines):
            if len(row) != len(names):
                raise _err(src, ln, f"{len(row)} value{'s' if len(row) != 1 else ''}, but ITEM: ATOMS on line "
                                    f"{head} names {len(names)} columns")
    idx: dict[str, int] = {}
    for c, nm in enumerate(names):
        idx.setdefault(nm, c)
    coord = next(((cand, scaled) for cand, scaled in _COORDS if all(c in idx for c in cand)), None)
    if coord is None:
        raise _err(src, head, "missing coordinate columns x y z (or xu yu zu, xs ys zs); "
                              f"columns: {' '.join(names)}")
    if "radius" in idx:
        rcol, rscale = idx["radius"], 1.0
    elif "diameter" in idx:
        rcol, rscale = idx["diameter"], 0.5
    else:
        raise _err(src, head, f"missing column 'radius' (or 'diameter'); columns: {' '.join(names)}")
    use = [idx[c] for c in coord[0]] + [rcol] + ([idx["id"]] if "id" in idx else [])
    data = None if block is None else block.numbers(use)
    if data is None:
        if block is not None:           # a value np.loadtxt refused: the generic path names its line
            rows = [r.split() for r in block.rows]
        data = _numbers(rows, lines, use, names, src)
    xyz = data[:, :3]
    if coord[1]:
        xyz = bounds[:, 0] + xyz * (bounds[:, 1] - bounds[:, 0])
    radii = data[:, 3] * rscale
    ids = _integers(data[:, 4], lines, "id", src) if "id" in idx else np.arange(n, dtype=np.int64)
    order = np.argsort(ids, kind="stable")
    xyz, radii, ids = xyz[order], radii[order], ids[order]
    lines = lines[order] if isinstance(lines, np.ndarray) else [lines[i] for i in order]
    _check_beads(xyz, radii, ids, lines, src)
    if periodic is None:
        periodic = flags
    if box is None:
        lo, L = bounds[:, 0], bounds[:, 1] - bounds[:, 0]
    else:
        lo, L = _box_from(box, periodic, xyz, radii, src)
    return timestep, _finish(xyz, radii, ids, lines, lo, L, periodic, overlap_tolerance, src, length_unit)


def _box_bounds(text: list[str], k: int, e: int, src: str, hint: str):
    """Flags (3 bools, periodic) and bounds (3, 2) of the ITEM: BOX BOUNDS at line index k."""
    words = text[k].split()[3:]
    if any(w in ("xy", "xz", "yz", "abc", "origin") for w in words):
        raise _err(src, k + 1, f"triclinic box ({text[k].strip()!r}) is not supported: pendular needs an "
                               "orthogonal box (x, y, z axes)")
    if len(words) not in (0, 3) or not all(_FLAG.match(w) for w in words):
        raise _err(src, k + 1, f"BOX BOUNDS flags {' '.join(words)!r}: expected three of pp (periodic), "
                               "ff, fs, fm, ss, sm, ... (open), e.g. 'ITEM: BOX BOUNDS pp pp ff'")
    if not words:
        raise _err(src, k + 1, "BOX BOUNDS without boundary flags: the periodicity is unknown; "
                               "pass periodic=(px, py, pz)")
    flags = tuple(w == "pp" for w in words)
    bounds = np.zeros((3, 2))
    for a in range(3):
        j = k + 1 + a
        t = text[j].split() if j < e else []
        if j >= e or text[j].startswith("ITEM:"):
            raise _err(src, j + 1, f"BOX BOUNDS needs 3 lines 'lo hi' (x, y, z); line {a + 1} is missing" + hint)
        if len(t) != 2:
            what = "a triclinic tilt factor (3 values)" if len(t) == 3 else f"{len(t)} values"
            raise _err(src, j + 1, f"BOX BOUNDS line {text[j].strip()!r} has {what}; expected 'lo hi'")
        try:
            lo, hi = float(t[0]), float(t[1])
        except ValueError:
            raise _err(src, j + 1, f"BOX BOUNDS line {text[j].strip()!r} is not two numbers") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
            raise _err(src, j + 1, f"BOX BOUNDS {'xyz'[a]}: lo = {lo:g}, hi = {hi:g}; need finite lo < hi")
        bounds[a] = lo, hi
    return flags, bounds


# ---------------------------------------------------------------- dispatch

def detect_format(path: str | Path) -> str:
    """'bed' (netCDF-4/HDF5), 'lammps' (a text file whose first line starts with ``ITEM:``) or 'csv';
    by content first, then by extension."""
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            head = fh.read(4096)
    except OSError as exc:
        raise ConfigError(f"cannot read packing file {str(p)!r}: {exc.strerror or exc}") from None
    if head.startswith(_HDF5_MAGIC) or head[:3] == b"CDF":
        return "bed"
    first = next((ln for ln in head.decode("utf-8", "replace").lstrip("\ufeff").splitlines() if ln.strip()), "")
    if first.startswith("ITEM:"):
        return "lammps"
    suffix = p.suffix.lower()
    if suffix in _BED_SUFFIXES:
        return "bed"
    if suffix in _LAMMPS_SUFFIXES:
        return "lammps"
    return "csv"


def read_packing(path: str | Path, *, format: str = "auto", length_unit=None, overlap_tolerance: float = 0.05,
                 frame: int = -1, box=None, periodic=None) -> Packing:
    """Read a bead packing from a CSV table, a LAMMPS/LIGGGHTS dump or a prepared bed; lengths in R0.

    format: "auto" (by content, then extension: see :func:`detect_format`),
    "csv", "lammps" or "bed". length_unit: None = the largest radius in the
    file (R0 = R+); a number = the file's length per R0. overlap_tolerance:
    the largest overlap accepted as a contact, as a fraction of the smaller
    radius. frame: dump frame (-1 = last). box, periodic: override the file's
    (CSV, dumps). A prepared bed is already in R0 and carries its own box.
    """
    fmt = str(format).lower()
    if fmt not in FORMATS:
        raise ConfigError(f"format = {format!r}; allowed: {', '.join(FORMATS)}")
    if fmt == "auto":
        fmt = detect_format(path)
    if fmt == "bed":
        given = [nm for nm, v in (("length_unit", length_unit), ("box", box), ("periodic", periodic))
                 if v is not None] + (["frame"] if _frame_arg(frame) != -1 else [])
        if given:
            raise ConfigError(f"{path}: {', '.join(given)} do(es) not apply to a prepared bed (already in R0, "
                              "with its own box)")
        from pendular.io.beds import packing_of, read_bed

        return packing_of(read_bed(path, overlap_tolerance=overlap_tolerance), source=str(path))
    if fmt == "lammps":
        return read_lammps_dump(path, frame=frame, box=box, periodic=periodic, length_unit=length_unit,
                                overlap_tolerance=overlap_tolerance)
    if _frame_arg(frame) != -1:
        raise ConfigError(f"frame = {frame} applies only to LAMMPS dumps; {path} is read as CSV")
    return read_csv(path, box=box, periodic=periodic, length_unit=length_unit, overlap_tolerance=overlap_tolerance)


_MOVED = ("write_prepared", "read_prepared", "read_bed", "packing_of", "write_bed")


def __getattr__(name: str):
    # the prepared-bed netCDF moved to io/beds.py (which imports this module); old paths keep working
    if name in _MOVED:
        from pendular.io import beds

        return getattr(beds, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
