"""DEM trajectories in: a sequence of LAMMPS/LIGGGHTS dump frames, beads tracked by id.

A trajectory is one multi-frame text dump or several dump files (one or more
frames each). :func:`read_trajectory` reads only an index at first: where each
frame starts and its TIMESTEP; frames are parsed one at a time when iterated
(:meth:`Trajectory.frame`, ``for f in traj``), with the per-frame parser of
:func:`pendular.io.packings.read_lammps_dump`, so a large trajectory is never
held in memory whole.

Rules (each violation is one :class:`~pendular.errors.DomainError` line naming the
file and the TIMESTEP):

* Order: frames are taken in TIMESTEP order. Several files may be given in any
  order (a shell glob sorts ``dump.1000`` before ``dump.200``); the frames inside
  one file must have increasing TIMESTEPs, and no TIMESTEP may appear twice.
* Beads: every frame holds the same set of bead ids (beads are matched by id,
  not by line). Beads that leave or enter the domain through an open boundary
  (LAMMPS drops lost atoms, pour inserts new ones) are refused, naming the frame
  and the ids: pendular needs a fixed set of beads.
* Box: each frame has its own box and periodicity (a box that changes from frame
  to frame is fine: gaps are measured by minimum image in the frame's box).
  Triclinic boxes are refused, as by ``read_lammps_dump``.
* Lengths: R0 is fixed by the first frame (its largest radius, or ``length_unit``
  = the file length per R0) and used for every frame.

Lengths R0.
"""

from __future__ import annotations

import mmap
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pendular.errors import ConfigError, DomainError
from pendular.io.packings import Packing, _periodic_arg, parse_dump_frame

__all__ = ["Frame", "Trajectory", "read_trajectory"]

_MARK = b"ITEM: TIMESTEP"


@dataclass(frozen=True, eq=False)
class Frame:
    """One frame: its index in the trajectory, TIMESTEP, the packing (beads sorted by id, R0 units)."""

    index: int
    timestep: int
    packing: Packing

    @property
    def source(self) -> str:
        return self.packing.source


@dataclass(frozen=True)
class _Entry:
    path: str
    offset: int      # byte offset of the frame's "ITEM: TIMESTEP" line
    end: int         # byte offset where the frame ends
    line0: int       # 0-based line index of that line in the file
    timestep: int


class _Lines:
    """File lines [line0, line0 + len(lines)) addressed by their line index in the file."""

    def __init__(self, lines: list[str], line0: int):
        self._lines, self._line0 = lines, line0

    def __getitem__(self, k):
        if isinstance(k, slice):    # lines [start, stop) of the file (the fast ATOMS path takes a block)
            return self._lines[k.start - self._line0:k.stop - self._line0]
        return self._lines[k - self._line0]


class Trajectory:
    """An indexed DEM trajectory: frames parsed lazily, in TIMESTEP order, beads tracked by id.

    ``timesteps`` (n_frames,) int64; ``paths`` the files; ``ids`` (n_beads,) the bead ids
    (ascending; bead index i of every frame's packing is bead id ``ids[i]``); ``R0`` the
    file length per R0 (fixed by the first frame). Iterate for the frames (each parsed
    when reached; only the one in hand is held).
    """

    def __init__(self, entries: Sequence[_Entry], *, length_unit, overlap_tolerance: float, periodic):
        self._entries = list(entries)
        self._overlap = float(overlap_tolerance)
        self._periodic = periodic
        self.paths: tuple[str, ...] = tuple(dict.fromkeys(e.path for e in self._entries))
        self.timesteps = np.array([e.timestep for e in self._entries], dtype=np.int64)
        first = self._parse(0, length_unit)
        self.R0 = float(first.packing.R0)
        self.ids = first.packing.ids.copy()
        self._first = first

    @property
    def n_frames(self) -> int:
        return len(self._entries)

    @property
    def n_beads(self) -> int:
        return int(self.ids.size)

    def __len__(self) -> int:
        return self.n_frames

    def _parse(self, k: int, length_unit) -> Frame:
        e = self._entries[k]
        with open(e.path, "rb") as fh:
            fh.seek(e.offset)
            data = fh.read(e.end - e.offset)
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            raise DomainError(f"{e.path}: the frame at TIMESTEP {e.timestep} is not UTF-8 text") from None
        lines = text.split("\n")
        if "\r" in text:
            lines = [ln[:-1] if ln.endswith("\r") else ln for ln in lines]
        ts, pk = parse_dump_frame(_Lines(lines, e.line0), e.line0, e.line0 + len(lines), e.path,
                                  periodic=self._periodic, length_unit=length_unit,
                                  overlap_tolerance=self._overlap)
        return Frame(k, e.timestep if ts is None else ts, pk)

    def frame(self, k: int) -> Frame:
        """Frame ``k`` (0 = first; negative from the end), parsed now, its ids checked against frame 0."""
        n = self.n_frames
        if isinstance(k, bool) or int(k) != k or not -n <= int(k) < n:
            raise DomainError(f"frame = {k!r} is outside the allowed range 0..{n - 1} (or -{n}..-1)")
        k = int(k) % n
        if k == 0:
            return self._first
        f = self._parse(k, self.R0)
        ids = f.packing.ids
        if not np.array_equal(ids, self.ids):
            gone = np.setdiff1d(self.ids, ids)
            new = np.setdiff1d(ids, self.ids)

            def some(a: np.ndarray) -> str:
                return ", ".join(str(int(v)) for v in a[:5]) + (f" (+{a.size - 5} more)" if a.size > 5 else "")

            parts = ([f"{gone.size} bead id(s) of the first frame are missing ({some(gone)})"] if gone.size else []) \
                + ([f"{new.size} new bead id(s) appear ({some(new)})"] if new.size else [])
            raise DomainError(f"{f.source}: frame at TIMESTEP {f.timestep}: {'; '.join(parts)}; a trajectory needs "
                              "the same beads in every frame (beads leaving or entering through open boundaries "
                              "are not supported)")
        return f

    def __iter__(self) -> Iterator[Frame]:
        for k in range(self.n_frames):
            yield self.frame(k)


def _index_file(path: str) -> list[_Entry]:
    """The frames of one dump file: byte offsets, line indices and TIMESTEPs."""
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise ConfigError(f"cannot read dump file {path!r}: {exc.strerror or exc}") from None
    with fh:
        size = os.fstat(fh.fileno()).st_size
        if size == 0:
            raise DomainError(f"{path}: empty dump file")
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            starts = []
            pos = 0
            while True:
                k = mm.find(_MARK, pos)
                if k < 0:
                    break
                if k == 0 or mm[k - 1] == 0x0A:       # at the start of a line
                    starts.append(k)
                pos = k + len(_MARK)
            if not starts:
                head = mm[:200].decode("utf-8", "replace").strip().splitlines()
                raise DomainError(f"{path}, line 1: not a LAMMPS dump: no 'ITEM: TIMESTEP' line (the file begins "
                                  f"{(head[0] if head else '')[:60]!r})")
            out = []
            line = mm[:starts[0]].count(b"\n")
            for j, s in enumerate(starts):
                e = starts[j + 1] if j + 1 < len(starts) else size
                nl = mm.find(b"\n", s)
                nl2 = mm.find(b"\n", nl + 1) if nl >= 0 else -1
                raw = mm[nl + 1:(nl2 if nl2 >= 0 else e)].strip() if nl >= 0 else b""
                try:
                    ts = int(raw)
                except ValueError:
                    raise DomainError(f"{path}, line {line + 2}: the TIMESTEP value {raw[:30].decode('utf-8', 'replace')!r} "
                                      "must be an integer") from None
                out.append(_Entry(path, s, e, line, ts))
                line += mm[s:e].count(b"\n")
    for prev, cur in zip(out, out[1:]):
        if cur.timestep <= prev.timestep:
            what = "repeats" if cur.timestep == prev.timestep else "comes after"
            raise DomainError(f"{path}, line {cur.line0 + 1}: TIMESTEP {cur.timestep} {what} TIMESTEP "
                              f"{prev.timestep}; the frames of a file must have increasing timesteps")
    return out


def read_trajectory(paths: str | os.PathLike[str] | Sequence[str | os.PathLike[str]], *, length_unit=None,
                    overlap_tolerance: float = 0.05, periodic=None) -> Trajectory:
    """Index a LAMMPS/LIGGGHTS dump trajectory: one multi-frame file, or several files.

    paths : a file or a sequence of files (any order: frames are sorted by TIMESTEP;
        inside one file they must increase). length_unit : the file length per R0
        (None = the first frame's largest radius). overlap_tolerance : as for
        :func:`pendular.io.packings.read_packing`, checked in every frame.
        periodic : three bools overriding every frame's BOX BOUNDS flags (None = the file's).

    Only the index and the first frame are read here; see :class:`Trajectory`.
    Raises DomainError (a duplicate TIMESTEP naming both files, a bad frame) or
    ConfigError (no paths, unreadable files).
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    paths = [str(Path(p)) for p in paths]
    if not paths:
        raise ConfigError("read_trajectory needs at least one dump file")
    entries: list[_Entry] = []
    for p in paths:
        entries.extend(_index_file(p))
    entries.sort(key=lambda e: e.timestep)
    for prev, cur in zip(entries, entries[1:]):
        if cur.timestep == prev.timestep:
            where = f"{cur.path}, line {cur.line0 + 1}"
            other = f"{prev.path}, line {prev.line0 + 1}"
            raise DomainError(f"{where}: TIMESTEP {cur.timestep} appears twice (also {other}); each timestep "
                              "must occur once in a trajectory")
    return Trajectory(entries, length_unit=length_unit, overlap_tolerance=overlap_tolerance,
                      periodic=_periodic_arg(periodic))
