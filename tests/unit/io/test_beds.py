"""Prepared beds (io/beds.py): netCDF round trip, atomic writes, and one error line for every bad bed file."""

import errno
import math
import os

import numpy as np
import pytest

from pendular.errors import ConfigError, DomainError, OutputError
from pendular.io.beds import PreparedBed, _dataset, packing_of, read_bed, read_prepared, write_prepared


def _bed():
    # bridge 0-1 across the periodic x boundary (gap 0.1), bridge 0-2 (gap 0.5)
    c = np.array([[0.5, 1, 1], [8.4, 1, 1], [3, 1, 1]])
    return PreparedBed(c, np.ones(3), np.array([10.0, 10, 5]), np.array([0, 0]), np.array([1, 2]),
                       np.array([0.1, 0.5]), np.ones(2), np.array([0.01, 0.02]), np.full(2, 0.5), np.zeros(3),
                       np.zeros(0, int), np.zeros(0, int), {"max_overlap": 0.0, "settled": True},
                       {"R_plus_m": 1e-3, "seed": 1})


def _one_line(exc_type, fn, *args, match=(), **kw):
    with pytest.raises(exc_type) as info:
        fn(*args, **kw)
    msg = str(info.value)
    assert "\n" not in msg, msg
    for m in ([match] if isinstance(match, str) else match):
        assert m in msg, msg
    return msg


def test_round_trip_of_a_built_bed(tmp_path):
    bed = _bed()
    f = tmp_path / "bed.nc"
    write_prepared(bed, f)
    b2 = read_bed(f)
    for name in ("centres", "radii", "box", "bridge_i", "bridge_j", "S", "xi", "V", "theta", "film"):
        np.testing.assert_array_equal(getattr(b2, name), getattr(bed, name))
    assert b2.config == bed.config and b2.stats == bed.stats and b2.periodic == bed.periodic
    assert read_prepared is read_bed and PreparedBed.load(f).n_bridges == 2
    p = packing_of(b2)
    assert p.R0 == 1.0 and p.n_beads == 3 and p.periodic == (True, True, False)
    # the network keeps the bed's bridge order, so bed.V are its initial volumes
    net = b2.to_network()
    assert net.bead_a.tolist() == [0, 0] and net.bead_b.tolist() == [1, 2]


def test_prepared_bed_netcdf_round_trip(tmp_path):
    from pendular.particles.prepare import PrepareConfig, prepare

    bed = prepare(PrepareConfig(n_beads=60, cycles=1, steps_per_cycle=100, seed=5, max_settle_s=0.3))
    f = tmp_path / "bed.nc"
    bed.save(f)
    b2 = read_prepared(f)
    for name in ("centres", "radii", "box", "bridge_i", "bridge_j", "S", "xi", "V", "theta", "film"):
        np.testing.assert_array_equal(getattr(b2, name), getattr(bed, name))
    assert b2.config == bed.config and b2.periodic == bed.periodic
    assert b2.stats["liquid_drift"] == bed.stats["liquid_drift"]
    import xarray as xr

    ds = xr.open_dataset(f, engine="h5netcdf")
    assert ds["V"].attrs["units"] == "R0^3" and "config_json" in ds.attrs
    ds.close()
    from pendular.io.packings import read_packing

    p = read_packing(f)      # by content: HDF5
    assert p.n_beads == 60 and p.R0 == 1.0


def test_old_import_paths_and_the_class_is_one():
    import importlib

    from pendular.io import packings

    prepare = importlib.import_module("pendular.particles.prepare")

    assert prepare.PreparedBed is PreparedBed
    assert packings.read_prepared is read_bed and packings.write_prepared is write_prepared
    assert packings.packing_of is packing_of


def test_write_is_atomic_and_names_the_path(tmp_path, monkeypatch):
    f = tmp_path / "bed.nc"
    write_prepared(_bed(), f)
    before = f.read_bytes()

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "replace", full)
    _one_line(OutputError, write_prepared, _bed(), f, match=["no space left", str(f)])
    monkeypatch.undo()
    assert f.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bed.nc"]     # no temporary file left
    _one_line(OutputError, write_prepared, _bed(), tmp_path / "no" / "bed.nc", match="directory does not exist")


def _broken(tmp_path, edit, name="bad.nc"):
    ds = _dataset(_bed())
    out = edit(ds)
    ds = out if out is not None and hasattr(out, "to_netcdf") else ds
    f = tmp_path / name
    f.write_bytes(bytes(ds.to_netcdf(engine="h5netcdf")))
    return f


def _set(var, index, value):
    def edit(ds):
        v = ds[var].values.copy()
        v[index] = value
        ds[var] = (ds[var].dims, v, ds[var].attrs)
    return edit


@pytest.mark.parametrize("edit,what", [
    (lambda ds: ds.drop_vars("V"), "without the variable(s) V"),
    (lambda ds: ds.drop_vars(["V", "theta"]), "V, theta"),
    (lambda ds: ds.attrs.pop("stats_json"), "without the attribute(s) stats_json"),
    (lambda ds: ds.attrs.update(kind="something.else"), "not a pendular bed (attribute kind = 'something.else'"),
    (lambda ds: ds.assign(S=(("contact",), np.zeros(0))), "variable 'S' has dimensions ('contact',)"),
    (lambda ds: ds.assign(radius=(("bead", "xyz"), np.ones((3, 3)))), "variable 'radius' has dimensions"),
    (_set("radius", 1, -0.5), "radius[1] = -0.5 (bead 1) must be finite and > 0"),
    (_set("centre", (2, 0), np.nan), "centre[2]"),
    (_set("theta", 1, 32.0), "theta[1] = 32 rad (bridge 1) is outside the allowed range (0, pi/2) rad"),
    (_set("theta", 0, 0.0), "theta[0] = 0 rad"),
    (_set("theta", 0, math.pi / 2), "outside the allowed range (0, pi/2)"),
    (_set("bridge_j", 1, 7), "bridge_j[1] = 7 is not a bead index in [0, 2]"),
    (_set("bridge_j", 0, 0), "bridge 0 joins bead 0 to itself"),
    (_set("V", 0, -1.0), "V[0] = -1 must be finite and > 0"),
    (_set("S", 1, np.inf), "S[1] = inf"),
    (_set("centre", (2, 0), 1.2), "overlap by"),
    (lambda ds: ds.attrs.update(stats_json="{oops"), "is not JSON"),
    (lambda ds: ds.attrs.update(periodic="yes"), "attribute periodic = 'yes'"),
])
def test_bad_bed_files_give_one_line(tmp_path, edit, what):
    f = _broken(tmp_path, edit)
    msg = _one_line(DomainError, read_bed, f, match=what)
    assert msg.startswith(str(f))


def test_not_a_bed_and_missing_file(tmp_path):
    f = tmp_path / "beads.csv"
    f.write_text("x,y,z,r\n1,1,1,1\n")
    _one_line(DomainError, read_bed, f, match=["not a pendular bed", "not a netCDF-4/HDF5"])
    g = tmp_path / "trunc.nc"
    write_prepared(_bed(), g)
    g.write_bytes(g.read_bytes()[:600])
    _one_line(DomainError, read_bed, g, match="not a readable pendular bed")
    _one_line(ConfigError, read_bed, tmp_path / "none.nc", match="cannot read prepared bed")
    from pendular.io.packings import read_packing

    _one_line(ConfigError, read_packing, tmp_path / "trunc.nc", length_unit=1e-3, match="do(es) not apply")
    _one_line(ConfigError, read_packing, tmp_path / "trunc.nc", box=np.ones(3), match="box do(es) not apply")


def test_overlap_tolerance_of_a_bed(tmp_path):
    f = _broken(tmp_path, _set("centre", (2, 0), 2.46))   # beads 0 (x 0.5) and 2 overlap by 4 %
    assert read_bed(f).n_beads == 3
    _one_line(DomainError, read_bed, f, overlap_tolerance=0.01, match=["bead id 0", "bead id 2", "overlap by 0.04"])


def test_vtk_export_of_beads_and_bridges(tmp_path):
    meshio = pytest.importorskip("meshio")
    from pendular.io.vtk import write_bed_vtk

    bed = _bed()
    bed.centres[1, 0] = 9.6
    pb, pr = write_bed_vtk(bed, tmp_path / "bed", bridge_data={"mode": np.array([1, -1])})
    mb, mr = meshio.read(pb), meshio.read(pr)
    np.testing.assert_allclose(mb.point_data["radius"], 1.0)
    np.testing.assert_allclose(mr.cell_data["volume"][0], [0.01, 0.02])
    np.testing.assert_allclose(mr.cell_data["mode"][0], [1, -1])
    # the periodic bridge 0-1 is drawn to the image of bead 1 at x = -0.4, not across the box
    np.testing.assert_allclose(mr.points[1], [-0.4, 1, 1])
