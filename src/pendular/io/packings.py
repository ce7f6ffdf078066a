"""Bead packings in and out: CSV, LAMMPS/LIGGGHTS dumps, and prepared beds (netCDF).

Imported packings are shifted so the box starts at the origin and checked:
finite positive radii, no bead larger than the box, no overlaps beyond
``max_overlap`` (relative to the smaller radius; soft-sphere DEM packings
overlap slightly, rigid ones should not). Lengths are in the file's unit
divided by ``length_unit`` (default 1: the file is already in R0).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Sequence

import numpy as np

from pendular.errors import ConfigError, DomainError

if TYPE_CHECKING:  # pragma: no cover
    from pendular.particles.prepare import PreparedBed


@dataclass(frozen=True)
class Packing:
    """Centres (n, 3) and radii (n,) in R0, box (3,) lengths from the origin, periodic (3 bools)."""

    centres: np.ndarray
    radii: np.ndarray
    box: np.ndarray
    periodic: tuple[bool, bool, bool]

    @property
    def n_beads(self) -> int:
        return self.radii.size


def check_packing(centres: np.ndarray, radii: np.ndarray, box: np.ndarray, periodic: Sequence[bool], *,
                  max_overlap: float = 1e-2, source: str = "packing") -> None:
    """Raise DomainError naming the first problem: bad radii, a box smaller than a bead, overlaps."""
    n = radii.size
    if centres.shape != (n, 3):
        raise DomainError(f"{source}: centres have shape {centres.shape}, expected ({n}, 3)")
    if n == 0:
        raise DomainError(f"{source}: no beads")
    if not (np.isfinite(centres).all() and np.isfinite(radii).all()):
        raise DomainError(f"{source}: non-finite centre or radius")
    if radii.min() <= 0:
        k = int(np.argmin(radii))
        raise DomainError(f"{source}: bead {k} has radius {float(radii[k]):g} <= 0")
    d = 2 * float(radii.max())
    for ax, name in enumerate("xyz"):
        if periodic[ax] and not box[ax] > d:
            raise DomainError(f"{source}: periodic box length L{name} = {box[ax]:g} is smaller than a bead "
                              f"(largest diameter {d:g})")
    from scipy.spatial import cKDTree

    # non-periodic axes get a box so large that no image can be near
    span = centres.max(0) - centres.min(0)
    boxsize = np.where(periodic, box, 2 * (span + 2 * d) + 1.0)
    pos = np.mod(centres - np.where(periodic, 0.0, centres.min(0) - d), boxsize)
    tree = cKDTree(pos, boxsize=boxsize)
    pairs = tree.query_pairs(d, output_type="ndarray")
    if pairs.size == 0:
        return
    a, b = pairs[:, 0], pairs[:, 1]
    dv = pos[b] - pos[a]
    dv -= boxsize * np.round(dv / boxsize)
    ov = (radii[a] + radii[b] - np.linalg.norm(dv, axis=1)) / np.minimum(radii[a], radii[b])
    k = int(np.argmax(ov))
    if ov[k] > max_overlap:
        bad = int((ov > max_overlap).sum())
        raise DomainError(f"{source}: beads {a[k]} and {b[k]} overlap by {ov[k]:.3g} of the smaller radius "
                          f"(allowed max_overlap = {max_overlap:g}; {bad} pair(s) over the limit)")


def _finish(centres, radii, lo, box, periodic, max_overlap, source, length_unit) -> Packing:
    if not length_unit > 0:
        raise DomainError(f"length_unit = {length_unit!r} must be > 0")
    centres = (np.asarray(centres, float) - np.asarray(lo, float)) / length_unit
    radii = np.asarray(radii, float) / length_unit
    box = np.asarray(box, float) / length_unit
    periodic = tuple(bool(p) for p in periodic)
    for ax in range(3):
        if periodic[ax]:
            centres[:, ax] = np.mod(centres[:, ax], box[ax])
    check_packing(centres, radii, box, periodic, max_overlap=max_overlap, source=source)
    return Packing(centres, radii, box, periodic)


def _box_from(box, periodic, centres, radii):
    """Given box (3,) lengths, or (2, 3) [lo, hi], or None (the beads' bounding box)."""
    if box is None:
        lo = (centres - radii[:, None]).min(0)
        hi = (centres + radii[:, None]).max(0)
        if any(periodic):
            raise DomainError("periodic axes need a box: pass box=(Lx, Ly, Lz) or ((xlo, ylo, zlo), (xhi, yhi, zhi))")
        return lo, hi - lo
    b = np.asarray(box, float)
    if b.shape == (3,):
        return np.zeros(3), b
    if b.shape == (2, 3):
        return b[0], b[1] - b[0]
    raise DomainError(f"box has shape {b.shape}; give (Lx, Ly, Lz) or ((xlo, ylo, zlo), (xhi, yhi, zhi))")


def read_csv(path: str | Path, *, box=None, periodic=(True, True, False), max_overlap: float = 1e-2,
             length_unit: float = 1.0) -> Packing:
    """Read centres and radii (and the box, if written by :func:`write_csv`) from a CSV file.

    Columns x, y, z and r (or radius, or diameter/d) named in a header line
    (any order, extra columns ignored, comma/whitespace separated); without
    a header the first four columns are x, y, z, r. box: (3,) lengths from
    the origin or (2, 3) [lo, hi]; None only for a non-periodic packing
    (bounding box).
    """
    path = Path(path)
    try:
        raw = path.read_text().splitlines()
    except OSError as exc:
        raise ConfigError(f"cannot read packing file {str(path)!r}: {exc}") from exc
    lines = [ln for ln in raw if ln.strip() and not ln.lstrip().startswith("#")]
    if box is None:
        # the comment line written by write_csv carries box and periodicity
        for ln in raw:
            t = ln.lstrip("# ").split()
            if ln.lstrip().startswith("#") and len(t) >= 8 and t[0] == "box" and t[4] == "periodic":
                box = np.array([float(v) for v in t[1:4]])
                periodic = tuple(bool(int(v)) for v in t[5:8])
                break
    if not lines:
        raise DomainError(f"{path}: empty packing file")
    sep = "," if "," in lines[0] else None
    first = [t.strip().lower() for t in (lines[0].split(sep))]
    try:
        [float(t) for t in first]
        header = None
    except ValueError:
        header = first
    rows = lines[1:] if header else lines
    try:
        data = np.array([[float(t) for t in ln.split(sep)] for ln in rows], float)
    except ValueError as exc:
        raise DomainError(f"{path}: non-numeric value in the data ({exc})") from exc
    if data.ndim != 2 or data.shape[0] == 0:
        raise DomainError(f"{path}: no data rows")
    if header is None:
        if data.shape[1] < 4:
            raise DomainError(f"{path}: {data.shape[1]} columns without a header; expected x, y, z, r")
        cols = {"x": 0, "y": 1, "z": 2, "r": 3}
        scale_r = 1.0
    else:
        cols, scale_r = _pick_columns(header, str(path))
    centres = data[:, [cols["x"], cols["y"], cols["z"]]]
    radii = data[:, cols["r"]] * scale_r
    lo, L = _box_from(box, periodic, centres, radii)
    return _finish(centres, radii, lo, L, periodic, max_overlap, str(path), length_unit)


def _pick_columns(names: list[str], source: str) -> tuple[dict[str, int], float]:
    idx = {n: k for k, n in enumerate(names)}
    out: dict[str, int] = {}
    for c in ("x", "y", "z"):
        if c not in idx:
            raise DomainError(f"{source}: missing column {c!r} (columns: {', '.join(names)})")
        out[c] = idx[c]
    for name, scale in (("r", 1.0), ("radius", 1.0), ("diameter", 0.5), ("d", 0.5)):
        if name in idx:
            out["r"] = idx[name]
            return out, scale
    raise DomainError(f"{source}: missing column 'radius' (or r, diameter, d) (columns: {', '.join(names)})")


def read_lammps_dump(path: str | Path, *, box=None, frame: int = -1, max_overlap: float = 1e-2,
                     length_unit: float = 1.0) -> Packing:
    """Read one frame of a LAMMPS/LIGGGHTS text dump (``ITEM: ATOMS id type x y z radius ...``).

    Coordinates x y z (or unwrapped xu yu zu, or scaled xs ys zs) and radius
    (or diameter) are required. The box and its periodicity come from
    ``ITEM: BOX BOUNDS`` (``pp`` = periodic) unless ``box`` is given (then
    periodic in x and y). Triclinic boxes are refused. frame: index of the
    frame (-1 = last). Atoms are sorted by id.
    """
    path = Path(path)
    try:
        text = path.read_text().splitlines()
    except OSError as exc:
        raise ConfigError(f"cannot read dump file {str(path)!r}: {exc}") from exc
    starts = [k for k, ln in enumerate(text) if ln.startswith("ITEM: TIMESTEP")]
    if not starts:
        raise DomainError(f"{path}: not a LAMMPS dump (no 'ITEM: TIMESTEP' line)")
    try:
        s = starts[frame]
    except IndexError:
        raise DomainError(f"{path}: frame = {frame} but the dump has {len(starts)} frame(s)") from None
    end = starts[starts.index(s) + 1] if starts.index(s) + 1 < len(starts) else len(text)
    block = text[s:end]
    try:
        k_n = next(k for k, ln in enumerate(block) if ln.startswith("ITEM: NUMBER OF ATOMS"))
        n = int(block[k_n + 1])
        k_b = next(k for k, ln in enumerate(block) if ln.startswith("ITEM: BOX BOUNDS"))
        k_a = next(k for k, ln in enumerate(block) if ln.startswith("ITEM: ATOMS"))
    except (StopIteration, ValueError, IndexError):
        raise DomainError(f"{path}: frame lacks NUMBER OF ATOMS, BOX BOUNDS or ATOMS items") from None
    flags = block[k_b].split()[3:]
    if any(f in ("xy", "xz", "yz") for f in flags):
        raise DomainError(f"{path}: triclinic boxes are not supported ({block[k_b]!r})")
    bounds = np.array([[float(t) for t in block[k_b + 1 + a].split()[:2]] for a in range(3)])
    pbc = tuple(f == "pp" for f in (flags + ["ff"] * 3)[:3])
    names = block[k_a].split()[2:]
    rows = block[k_a + 1:k_a + 1 + n]
    if len(rows) != n:
        raise DomainError(f"{path}: NUMBER OF ATOMS = {n} but {len(rows)} atom lines follow")
    data = np.array([[float(t) for t in ln.split()] for ln in rows], float)
    if data.shape[1] != len(names):
        raise DomainError(f"{path}: {data.shape[1]} values per atom but {len(names)} column names")
    idx = {nm: k for k, nm in enumerate(names)}
    xyz = None
    for cand, scaled in ((("x", "y", "z"), False), (("xu", "yu", "zu"), False), (("xs", "ys", "zs"), True)):
        if all(c in idx for c in cand):
            xyz = data[:, [idx[c] for c in cand]]
            if scaled:
                xyz = bounds[:, 0] + xyz * (bounds[:, 1] - bounds[:, 0])
            break
    if xyz is None:
        raise DomainError(f"{path}: missing coordinate columns x y z (or xu yu zu, xs ys zs); "
                          f"columns: {' '.join(names)}")
    if "radius" in idx:
        radii = data[:, idx["radius"]]
    elif "diameter" in idx:
        radii = 0.5 * data[:, idx["diameter"]]
    else:
        raise DomainError(f"{path}: missing column 'radius' (or 'diameter'); columns: {' '.join(names)}")
    if "id" in idx:
        order = np.argsort(data[:, idx["id"]], kind="stable")
        xyz, radii = xyz[order], radii[order]
    if box is None:
        lo, L, periodic = bounds[:, 0], bounds[:, 1] - bounds[:, 0], pbc
    else:
        periodic = (True, True, False)
        lo, L = _box_from(box, periodic, xyz, radii)
    return _finish(xyz, radii, lo, L, periodic, max_overlap, str(path), length_unit)


def write_csv(packing: Packing, path: str | Path) -> None:
    """Write ``x,y,z,radius`` with a comment line giving the box and periodicity."""
    with open(path, "w") as fh:
        fh.write(f"# box {' '.join(f'{v:.17g}' for v in packing.box)} periodic "
                 f"{' '.join(str(int(p)) for p in packing.periodic)} (lengths in R0)\n")
        fh.write("x,y,z,radius\n")
        for (x, y, z), r in zip(packing.centres, packing.radii):
            fh.write(f"{x:.17g},{y:.17g},{z:.17g},{r:.17g}\n")


def _attr(v):
    if isinstance(v, bool):
        return int(v)
    if v is None:
        return "none"
    return v


def write_prepared(bed: "PreparedBed", path: str | Path) -> None:
    """Write a prepared bed to netCDF (h5netcdf): beads, bridges, contacts, units and config in attributes."""
    import xarray as xr

    from pendular import __version__

    ds = xr.Dataset(
        {
            "centre": (("bead", "xyz"), bed.centres, {"units": "R0", "long_name": "bead centre"}),
            "radius": (("bead",), bed.radii, {"units": "R0"}),
            "film": (("bead",), bed.film, {"units": "R0^3", "long_name": "liquid film on a bead without bridges"}),
            "box": (("xyz",), bed.box, {"units": "R0", "long_name": "box lengths (z: highest bead top, open)"}),
            "bridge_i": (("bridge",), bed.bridge_i.astype(np.int64), {"long_name": "first bead (i < j)"}),
            "bridge_j": (("bridge",), bed.bridge_j.astype(np.int64)),
            "S": (("bridge",), bed.S, {"units": "R0", "long_name": "surface gap"}),
            "xi": (("bridge",), bed.xi, {"units": "1", "long_name": "Derjaguin factor 2 R1 R2 / ((R1 + R2) R0)"}),
            "V": (("bridge",), bed.V, {"units": "R0^3", "long_name": "bridge volume after agitation"}),
            "theta": (("bridge",), bed.theta, {"units": "rad", "long_name": "contact angle"}),
            "contact_i": (("contact",), bed.contact_i.astype(np.int64)),
            "contact_j": (("contact",), bed.contact_j.astype(np.int64),
                          {"long_name": "force-carrying bead-bead contacts of the settled bed"}),
        },
        coords={"xyz": ["x", "y", "z"]},
    )
    R0 = bed.config.get("R_plus_m")
    ds.attrs.update({
        "kind": "pendular.PreparedBed",
        "pendular_version": __version__,
        "length_unit": "R0 = R+",
        "R0_m": R0 if R0 is not None else "none",
        "periodic": " ".join(str(int(p)) for p in bed.periodic),
        "config_json": json.dumps(bed.config, sort_keys=True),
        "stats_json": json.dumps(bed.stats, sort_keys=True),
    })
    for k, v in bed.stats.items():
        ds.attrs[f"stat_{k}"] = _attr(v)
    ds.to_netcdf(path, engine="h5netcdf")


def read_prepared(path: str | Path) -> "PreparedBed":
    """Read a file written by :func:`write_prepared`."""
    import xarray as xr

    from pendular.particles.prepare import PreparedBed

    try:
        ds = xr.load_dataset(path, engine="h5netcdf")
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read prepared bed {str(path)!r}: {exc}") from exc
    if ds.attrs.get("kind") != "pendular.PreparedBed":
        raise ConfigError(f"{str(path)!r} is not a pendular prepared bed (attribute kind = {ds.attrs.get('kind')!r})")
    per = tuple(bool(int(t)) for t in ds.attrs["periodic"].split())
    return PreparedBed(
        ds["centre"].values, ds["radius"].values, ds["box"].values, ds["bridge_i"].values, ds["bridge_j"].values,
        ds["S"].values, ds["xi"].values, ds["V"].values, ds["theta"].values, ds["film"].values,
        ds["contact_i"].values, ds["contact_j"].values, json.loads(ds.attrs["stats_json"]),
        json.loads(ds.attrs["config_json"]), per)


def packing_of(bed: "PreparedBed") -> Packing:
    """The packing part of a prepared bed."""
    return Packing(bed.centres, bed.radii, bed.box, tuple(bed.periodic))


__all__ = ["Packing", "check_packing", "read_csv", "read_lammps_dump", "write_csv", "write_prepared",
           "read_prepared", "packing_of"]
