"""Prepared beds (set-up A): the :class:`PreparedBed` record and its netCDF file.

A prepared bed is what ``pendular prepare`` (Contact Dynamics, in
:mod:`pendular.particles.prepare`) hands to the network model: the settled
packing, its bridges with their agitation volumes, and the contacts. The class
lives here, in ``io``, so that reading a bed needs nothing from ``particles``
(``io`` never imports ``particles``; ``particles.prepare`` re-exports the class).

netCDF layout (h5netcdf): variables centre (bead, xyz), radius, film (bead),
box (xyz), bridge_i, bridge_j, S, xi, V, theta (bridge), contact_i, contact_j
(contact); attributes kind = "pendular.PreparedBed", periodic ("1 1 0"),
config_json, stats_json, R0_m, length_unit. Writes are atomic (the file is
rendered in memory and written by :func:`pendular.io.atomic.write_bytes_atomic`),
so a full disk never leaves a truncated bed.
"""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pendular.errors import ConfigError, DomainError
from pendular.io.packings import Packing, check_packing

__all__ = ["PreparedBed", "write_prepared", "write_bed", "read_bed", "read_prepared", "packing_of", "BED_KIND"]

#: the ``kind`` attribute of a prepared-bed file
BED_KIND = "pendular.PreparedBed"

_HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"

#: variables of a bed file and their dimensions
_VARIABLES = {
    "centre": ("bead", "xyz"), "radius": ("bead",), "film": ("bead",), "box": ("xyz",),
    "bridge_i": ("bridge",), "bridge_j": ("bridge",), "S": ("bridge",), "xi": ("bridge",), "V": ("bridge",),
    "theta": ("bridge",), "contact_i": ("contact",), "contact_j": ("contact",),
}
_ATTRS = ("periodic", "config_json", "stats_json")


@dataclass
class PreparedBed:
    """A settled wet packing with its bridges; everything the network model needs.

    Lengths in R0 = R+, volumes R0^3, angles radians.
    centres: (n, 3), x, y in [0, lx) x [0, ly), wall at z = 0; radii: (n,);
    box: (3,) [lx, ly, lz], periodic in x, y (lz = highest bead top, open);
    bridge_i, bridge_j: (m,) bead pairs (i < j); S: (m,) gaps (>= 0, tiny CD
    overlaps clipped to 0, the largest reported in stats['max_overlap']);
    xi: (m,) Derjaguin factor 2 r_i r_j / (r_i + r_j); V: (m,) volumes from
    agitation; theta: (m,) contact angle (theta_a); film: (n,) liquid held by
    beads without bridges; contact_i, contact_j: force-carrying contacts of the
    last step; stats: packing_fraction, mean_coordination, rattler_fraction,
    liquid_total, liquid_drift, n_formed, n_ruptured, sim_time_s, wall_s,
    settled, max_overlap; config: the PrepareConfig as a dict.
    """

    centres: np.ndarray
    radii: np.ndarray
    box: np.ndarray
    bridge_i: np.ndarray
    bridge_j: np.ndarray
    S: np.ndarray
    xi: np.ndarray
    V: np.ndarray
    theta: np.ndarray
    film: np.ndarray
    contact_i: np.ndarray
    contact_j: np.ndarray
    stats: dict[str, float] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)
    periodic: tuple[bool, bool, bool] = (True, True, False)

    @property
    def n_beads(self) -> int:
        return self.radii.size

    @property
    def n_bridges(self) -> int:
        return self.V.size

    def summary(self) -> dict[str, float]:
        """The ``--json`` summary of ``pendular prepare``."""
        s = {"n_beads": self.n_beads, "n_bridges": self.n_bridges}
        for k in ("packing_fraction", "mean_coordination", "liquid_drift", "wall_s", "sim_time_s",
                  "settled", "n_formed", "n_ruptured", "rattler_fraction", "max_overlap"):
            s[k] = self.stats.get(k)
        s.update(self.volume_statistics())
        return s

    def volume_statistics(self) -> dict[str, float]:
        """How close the bridge volumes are to the paper's "decreasing exponential".

        ks_exponential: Kolmogorov-Smirnov distance of all bridge volumes to the maximum-likelihood
        exponential (mean = sample mean); fraction_at_formation_volume: bridges whose volume is the
        formation minimum v_new xi^3 (to 1e-9 relative); fraction_gap_bridges: bridges with S > 0.01 R0.
        """
        from scipy import stats

        V = np.asarray(self.V, dtype=float)
        if V.size < 2:
            return {"ks_exponential": float("nan"), "fraction_at_formation_volume": float("nan"),
                    "fraction_gap_bridges": float("nan")}
        ks = float(stats.kstest(V, "expon", args=(0.0, float(V.mean()))).statistic)
        v_new = float(self.config.get("v_new", 1e-4)) if isinstance(self.config, dict) else 1e-4
        at_min = np.abs(V - v_new * np.asarray(self.xi) ** 3) <= 1e-9 * v_new
        return {"ks_exponential": ks, "fraction_at_formation_volume": float(at_min.mean()),
                "fraction_gap_bridges": float(np.mean(np.asarray(self.S) > 0.01))}

    def save(self, path: str | Path) -> None:
        """Write to netCDF (see :func:`write_prepared`)."""
        write_prepared(self, path)

    @classmethod
    def load(cls, path: str | Path) -> "PreparedBed":
        """Read a bed file (see :func:`read_bed`)."""
        return read_bed(path)

    def to_network(self, *, conductance=1.0):
        """The bridge network of this bed (pendular.network.make_network) with each bridge's S and xi.

        Bridges are stored sorted by (i, j), so the network keeps this order and
        ``self.V`` are the initial volumes of its bridges.
        """
        from pendular.network.core import make_network

        return make_network(self.bridge_i, self.bridge_j, self.n_beads, S=self.S, xi=self.xi,
                            conductance=conductance, box=self.box, periodic=self.periodic)


def _attr(v):
    if isinstance(v, bool):
        return int(v)
    if v is None:
        return "none"
    return v


def _dataset(bed: PreparedBed):
    import xarray as xr

    from pendular import __version__

    ds = xr.Dataset(
        {
            "centre": (("bead", "xyz"), bed.centres, {"units": "R0", "long_name": "bead centre"}),
            "radius": (("bead",), bed.radii, {"units": "R0"}),
            "film": (("bead",), bed.film, {"units": "R0^3", "long_name": "liquid film on a bead without bridges"}),
            "box": (("xyz",), bed.box, {"units": "R0", "long_name": "box lengths (z: highest bead top, open)"}),
            "bridge_i": (("bridge",), np.asarray(bed.bridge_i).astype(np.int64),
                         {"long_name": "first bead (i < j)"}),
            "bridge_j": (("bridge",), np.asarray(bed.bridge_j).astype(np.int64)),
            "S": (("bridge",), bed.S, {"units": "R0", "long_name": "surface gap"}),
            "xi": (("bridge",), bed.xi, {"units": "1", "long_name": "Derjaguin factor 2 R1 R2 / ((R1 + R2) R0)"}),
            "V": (("bridge",), bed.V, {"units": "R0^3", "long_name": "bridge volume after agitation"}),
            "theta": (("bridge",), bed.theta, {"units": "rad", "long_name": "contact angle"}),
            "contact_i": (("contact",), np.asarray(bed.contact_i).astype(np.int64)),
            "contact_j": (("contact",), np.asarray(bed.contact_j).astype(np.int64),
                          {"long_name": "force-carrying bead-bead contacts of the settled bed"}),
        },
        coords={"xyz": ["x", "y", "z"]},
    )
    R0 = bed.config.get("R_plus_m")
    ds.attrs.update({
        "kind": BED_KIND,
        "pendular_version": __version__,
        "length_unit": "R0 = R+",
        "R0_m": R0 if R0 is not None else "none",
        "periodic": " ".join(str(int(p)) for p in bed.periodic),
        "config_json": json.dumps(bed.config, sort_keys=True),
        "stats_json": json.dumps(bed.stats, sort_keys=True),
    })
    for k, v in bed.stats.items():
        ds.attrs[f"stat_{k}"] = _attr(v)
    return ds


def write_prepared(bed: PreparedBed, path: str | Path) -> Path:
    """Write a prepared bed to netCDF (h5netcdf), atomically: all of it under ``path``, or nothing.

    Raises :class:`pendular.errors.OutputError` naming the path for file-system
    errors (full disk, read-only directory); an old file at ``path`` survives them.
    """
    from pendular.io.atomic import write_bytes_atomic

    data = _dataset(bed).to_netcdf(engine="h5netcdf")   # bytes (a memoryview) in memory, no path
    if data is None:   # pragma: no cover - xarray versions that cannot render into memory
        buf = io.BytesIO()
        _dataset(bed).to_netcdf(buf, engine="h5netcdf")
        data = buf.getvalue()
    return write_bytes_atomic(path, data)


#: the public name beside :func:`read_bed`
write_bed = write_prepared


def _bad(path, msg: str) -> DomainError:
    return DomainError(f"{path}: {msg}")


def read_bed(path: str | Path, *, overlap_tolerance: float = 0.05) -> PreparedBed:
    """Read and check a file written by :func:`write_prepared` (``pendular prepare --out``).

    One error line for: a missing or unreadable file (ConfigError), a file that
    is not a pendular bed (not netCDF-4/HDF5, or another ``kind``), missing
    variables or attributes, bad dimensions, bridge indices out of range,
    negative or non-finite radii, non-finite centres, gaps, volumes or films,
    contact angles outside (0, pi/2) rad, and the packing check of
    :func:`pendular.io.packings.check_packing` (overlaps beyond
    ``overlap_tolerance`` of the smaller radius).
    """
    import xarray as xr

    p = Path(path)
    try:
        with open(p, "rb") as fh:
            magic = fh.read(8)
    except OSError as exc:
        raise ConfigError(f"cannot read prepared bed {str(p)!r}: {exc.strerror or exc}") from None
    if magic != _HDF5_MAGIC:
        raise _bad(p, "not a pendular bed (not a netCDF-4/HDF5 file; `pendular prepare --out` writes one)")
    try:
        ds = xr.load_dataset(p, engine="h5netcdf")
    except Exception as exc:  # h5py/h5netcdf raise OSError, KeyError, ValueError ... for damaged files
        raise _bad(p, f"not a readable pendular bed ({type(exc).__name__}: {str(exc).splitlines()[0][:120]})") \
            from None
    kind = ds.attrs.get("kind")
    if kind != BED_KIND:
        raise _bad(p, f"not a pendular bed (attribute kind = {kind!r}; expected {BED_KIND!r})")
    missing = [v for v in _VARIABLES if v not in ds.variables]
    if missing:
        raise _bad(p, f"pendular bed without the variable(s) {', '.join(missing)}")
    missing = [a for a in _ATTRS if a not in ds.attrs]
    if missing:
        raise _bad(p, f"pendular bed without the attribute(s) {', '.join(missing)}")
    for name, dims in _VARIABLES.items():
        if ds[name].dims != dims:
            raise _bad(p, f"variable {name!r} has dimensions {ds[name].dims} (shape {ds[name].shape}); "
                          f"expected {dims}")
    if ds.sizes["xyz"] != 3:
        raise _bad(p, f"dimension xyz has length {ds.sizes['xyz']}; expected 3")
    try:
        stats = json.loads(str(ds.attrs["stats_json"]))
        config = json.loads(str(ds.attrs["config_json"]))
    except json.JSONDecodeError as exc:
        raise _bad(p, f"attribute stats_json/config_json is not JSON ({exc})") from None
    if not isinstance(stats, dict) or not isinstance(config, dict):
        raise _bad(p, "attributes stats_json and config_json must hold JSON objects")
    per_words = str(ds.attrs["periodic"]).split()
    if len(per_words) != 3 or any(w not in ("0", "1") for w in per_words):
        raise _bad(p, f"attribute periodic = {ds.attrs['periodic']!r}; expected three 0/1 flags like '1 1 0'")
    per = tuple(w == "1" for w in per_words)

    def arr(name: str, integer: bool = False) -> np.ndarray:
        v = ds[name].values
        if integer:
            if v.dtype.kind not in "iu":
                raise _bad(p, f"variable {name!r} has type {v.dtype}; expected integers (bead indices)")
            return v.astype(np.int64)
        if v.dtype.kind not in "fiu":
            raise _bad(p, f"variable {name!r} has type {v.dtype}; expected numbers")
        return v.astype(np.float64)

    centres, radii, box, film = arr("centre"), arr("radius"), arr("box"), arr("film")
    bi, bj, ci, cj = arr("bridge_i", True), arr("bridge_j", True), arr("contact_i", True), arr("contact_j", True)
    S, xi, V, theta = arr("S"), arr("xi"), arr("V"), arr("theta")
    n = radii.size

    def first(mask: np.ndarray) -> int | None:
        k = np.flatnonzero(mask)
        return int(k[0]) if k.size else None

    if n == 0:
        raise _bad(p, "a bed without beads")
    k = first(~np.isfinite(centres).all(axis=1))
    if k is not None:
        raise _bad(p, f"centre[{k}] = {tuple(float(v) for v in centres[k])} (bead {k}) is not finite")
    k = first(~(np.isfinite(radii) & (radii > 0)))
    if k is not None:
        raise _bad(p, f"radius[{k}] = {radii[k]:g} (bead {k}) must be finite and > 0")
    k = first(~(np.isfinite(box) & (box > 0)))
    if k is not None:
        raise _bad(p, f"box[{k}] = {box[k]:g} must be finite and > 0")
    for name, a in (("bridge_i", bi), ("bridge_j", bj), ("contact_i", ci), ("contact_j", cj)):
        k = first((a < 0) | (a >= n))
        if k is not None:
            raise _bad(p, f"{name}[{k}] = {a[k]} is not a bead index in [0, {n - 1}]")
    k = first(bi == bj)
    if k is not None:
        raise _bad(p, f"bridge {k} joins bead {bi[k]} to itself")
    for name, a, lo in (("S", S, 0.0), ("V", V, None), ("film", film, 0.0)):
        bad = ~np.isfinite(a) | ((a < lo) if lo is not None else (a <= 0))
        k = first(bad)
        if k is not None:
            need = ">= 0" if lo is not None else "> 0"
            raise _bad(p, f"{name}[{k}] = {a[k]:g} must be finite and {need}")
    k = first(~(np.isfinite(xi) & (xi > 0)))
    if k is not None:
        raise _bad(p, f"xi[{k}] = {xi[k]:g} (bridge {k}) must be finite and > 0")
    k = first(~(np.isfinite(theta) & (theta > 0) & (theta < math.pi / 2)))
    if k is not None:
        hint = f" (degrees? {theta[k]:g} deg = {math.radians(theta[k]):.4g} rad)" if theta[k] >= math.pi / 2 else ""
        raise _bad(p, f"theta[{k}] = {theta[k]:g} rad (bridge {k}) is outside the allowed range (0, pi/2) rad{hint}")
    check_packing(centres, radii, box, per, max_overlap=overlap_tolerance, source=str(p))
    return PreparedBed(centres, radii, box, bi, bj, S, xi, V, theta, film, ci, cj, stats, config, per)


#: the old name of :func:`read_bed`
read_prepared = read_bed


def packing_of(bed: PreparedBed, *, source: str = "") -> Packing:
    """The packing part of a prepared bed (lengths already in R0, so R0 = 1)."""
    return Packing(np.asarray(bed.centres, dtype=np.float64), np.asarray(bed.radii, dtype=np.float64),
                   np.asarray(bed.box, dtype=np.float64), tuple(bed.periodic), R0=1.0, source=source)
