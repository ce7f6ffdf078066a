"""ParaView export of beads and bridges as VTU files (optional extra ``pendular[vtk]``: meshio).

Beads are vertex cells with point data ``radius`` (and ``film``); bridges are
line cells from bead i to the nearest periodic image of bead j, with cell
data ``volume`` and any extra per-bridge arrays given (e.g. ``pressure``,
``mode``). Use ParaView's Glyph filter (sphere, scale by radius, factor 2)
for the beads. Lengths in R0.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from pendular.errors import ConfigError, DomainError


def _meshio():
    try:
        import meshio
    except ImportError:  # pragma: no cover - depends on the environment
        raise ConfigError("VTK export needs the optional dependency meshio: pip install 'pendular[vtk]'") from None
    return meshio


def _write_mesh(path: str | Path, mesh) -> Path:
    """Write ``mesh`` as VTU to ``path`` atomically: meshio writes only by file name, so it renders
    into a scratch directory next to the destination and the bytes go through io.atomic."""
    import shutil
    import tempfile

    from pendular.io.atomic import describe_os_error, write_bytes_atomic

    p = Path(path)
    meshio = _meshio()
    try:
        scratch = tempfile.mkdtemp(prefix=".pendular-vtk.", dir=p.parent if str(p.parent) else ".")
    except OSError as exc:
        from pendular.errors import OutputError

        raise OutputError(describe_os_error(exc, p)) from None
    try:
        tmp = Path(scratch) / "mesh.vtu"
        try:
            meshio.write(str(tmp), mesh, file_format="vtu")
        except OSError as exc:
            from pendular.errors import OutputError

            raise OutputError(describe_os_error(exc, p)) from None
        return write_bytes_atomic(p, tmp.read_bytes())
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def write_beads_vtu(path: str | Path, centres: np.ndarray, radii: np.ndarray,
                    point_data: Mapping[str, np.ndarray] | None = None) -> None:
    """Beads as points: centres (n, 3), radii (n,), extra (n,) arrays in point_data."""
    meshio = _meshio()
    n = radii.size
    if centres.shape != (n, 3):
        raise DomainError(f"centres have shape {centres.shape}, expected ({n}, 3)")
    pd = {"radius": np.asarray(radii, float)}
    for k, v in (point_data or {}).items():
        v = np.asarray(v)
        if v.shape[0] != n:
            raise DomainError(f"point data {k!r} has {v.shape[0]} entries for {n} beads")
        pd[k] = v
    cells = [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))]
    _write_mesh(path, meshio.Mesh(np.asarray(centres, float), cells, point_data=pd))


def write_bridges_vtu(path: str | Path, centres: np.ndarray, box: np.ndarray, periodic, bead_i: np.ndarray,
                      bead_j: np.ndarray, cell_data: Mapping[str, np.ndarray]) -> None:
    """Bridges as lines between bead centres (minimum image across periodic axes); cell_data (m,) arrays."""
    meshio = _meshio()
    m = bead_i.size
    a = np.asarray(centres, float)[bead_i]
    d = np.asarray(centres, float)[bead_j] - a
    for ax in range(3):
        if periodic[ax]:
            d[:, ax] -= box[ax] * np.round(d[:, ax] / box[ax])
    pts = np.empty((2 * m, 3))
    pts[0::2], pts[1::2] = a, a + d
    cd = {}
    for k, v in cell_data.items():
        v = np.asarray(v)
        if v.shape[0] != m:
            raise DomainError(f"cell data {k!r} has {v.shape[0]} entries for {m} bridges")
        cd[k] = [v.astype(np.float64) if v.dtype.kind in "biu" else v]
    cells = [("line", np.arange(2 * m, dtype=np.int64).reshape(-1, 2))]
    _write_mesh(path, meshio.Mesh(pts, cells, cell_data=cd))


def write_bed_vtk(bed, prefix: str | Path, *, bridge_data: Mapping[str, np.ndarray] | None = None) -> tuple[Path, Path]:
    """Write PREFIX_beads.vtu and PREFIX_bridges.vtu for a PreparedBed (volume, gap, xi, theta, + bridge_data).

    bridge_data: extra (m,) arrays such as ``pressure`` (gamma/R0) or ``mode``
    (+1 advancing, 0 pinned, -1 receding) from a network run.
    """
    prefix = str(prefix)
    pb, pr = Path(prefix + "_beads.vtu"), Path(prefix + "_bridges.vtu")
    write_beads_vtu(pb, bed.centres, bed.radii, {"film": bed.film})
    data = {"volume": bed.V, "gap": bed.S, "xi": bed.xi, "theta": bed.theta, **(bridge_data or {})}
    write_bridges_vtu(pr, bed.centres, bed.box, bed.periodic, bed.bridge_i, bed.bridge_j, data)
    return pb, pr
