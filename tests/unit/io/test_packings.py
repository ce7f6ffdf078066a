"""Packing import/export: CSV, LAMMPS dumps, prepared-bed netCDF, and the errors for bad input."""

import numpy as np
import pytest

from pendular.errors import DomainError
from pendular.io.packings import Packing, read_csv, read_lammps_dump, read_prepared, write_csv

DUMP = """ITEM: TIMESTEP
0
ITEM: NUMBER OF ATOMS
3
ITEM: BOX BOUNDS pp pp fm
-5.0 5.0
-5.0 5.0
0.0 20.0
ITEM: ATOMS id type x y z radius vx
3 1 4.5 0.0 1.0 0.9 0.0
1 1 0.0 0.0 1.0 1.0 0.1
2 1 -4.6 0.0 1.0 0.8 0.2
ITEM: TIMESTEP
100
ITEM: NUMBER OF ATOMS
3
ITEM: BOX BOUNDS pp pp fm
-5.0 5.0
-5.0 5.0
0.0 20.0
ITEM: ATOMS id type x y z radius vx
1 1 0.0 0.0 1.0 1.0 0.1
2 1 2.0 0.0 1.0 1.0 0.2
3 1 -3.0 2.0 1.0 1.0 0.0
"""


def test_lammps_dump_last_frame_box_and_periodicity(tmp_path):
    f = tmp_path / "d.dump"
    f.write_text(DUMP)
    p = read_lammps_dump(f)
    assert p.periodic == (True, True, False)
    np.testing.assert_allclose(p.box, [10, 10, 20])
    np.testing.assert_allclose(p.centres[0], [5.0, 5.0, 1.0])  # shifted to the origin
    np.testing.assert_allclose(p.centres[1], [7.0, 5.0, 1.0])
    assert p.radii.tolist() == [1.0, 1.0, 1.0]


def test_lammps_dump_overlap_across_periodic_boundary_is_refused(tmp_path):
    # first frame: beads 3 (x = 4.5) and 2 (x = -4.6) are 0.9 apart through the x boundary
    f = tmp_path / "d.dump"
    f.write_text(DUMP)
    with pytest.raises(DomainError, match="overlap"):
        read_lammps_dump(f, frame=0)
    with pytest.raises(DomainError, match="frame = 5"):
        read_lammps_dump(f, frame=5)


def test_lammps_dump_missing_radius_column(tmp_path):
    f = tmp_path / "d.dump"
    f.write_text(DUMP.replace(" radius vx", " vx vz"))
    with pytest.raises(DomainError, match="missing column 'radius'"):
        read_lammps_dump(f)
    f.write_text(DUMP.replace(" x y z", " q y z"))
    with pytest.raises(DomainError, match="missing coordinate"):
        read_lammps_dump(f)


def test_csv_header_any_order_diameter_and_round_trip(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("id,diameter,z,y,x\n0,2.0,1.0,1.0,1.0\n1,1.6,1.0,1.0,3.0\n")
    p = read_csv(f, box=(6.0, 6.0, 4.0))
    np.testing.assert_allclose(p.radii, [1.0, 0.8])
    np.testing.assert_allclose(p.centres[1], [3.0, 1.0, 1.0])
    g = tmp_path / "q.csv"
    write_csv(p, g)
    q = read_csv(g)
    np.testing.assert_array_equal(q.centres, p.centres)
    np.testing.assert_array_equal(q.box, p.box)
    assert q.periodic == p.periodic


def test_csv_errors(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("x,y,r\n1,1,1\n")
    with pytest.raises(DomainError, match="missing column 'z'"):
        read_csv(f, box=(6, 6, 6))
    f.write_text("x,y,z,r\n1,1,1,1\n2.5,1,1,1\n")
    with pytest.raises(DomainError, match="overlap by 0.5"):
        read_csv(f, box=(6, 6, 6))
    f.write_text("x,y,z,r\n1,1,1,1\n")
    with pytest.raises(DomainError, match="smaller than a bead"):
        read_csv(f, box=(1.5, 6, 6))
    with pytest.raises(DomainError, match="periodic axes need a box"):
        read_csv(f)
    f.write_text("1 1 1 -1\n")
    with pytest.raises(DomainError, match="radius -1"):
        read_csv(f, box=(6, 6, 6))


def test_small_dem_overlap_is_accepted_below_limit(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("x,y,z,r\n1,1,1,1\n2.995,1,1,1\n")
    p = read_csv(f, box=(8, 8, 8))
    assert isinstance(p, Packing) and p.n_beads == 2
    with pytest.raises(DomainError, match="overlap"):
        read_csv(f, box=(8, 8, 8), max_overlap=1e-3)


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


def test_vtk_export_of_beads_and_bridges(tmp_path):
    meshio = pytest.importorskip("meshio")
    from pendular.io.vtk import write_bed_vtk
    from pendular.particles.prepare import PreparedBed

    c = np.array([[0.5, 1, 1], [9.6, 1, 1], [3, 1, 1]])
    bed = PreparedBed(c, np.ones(3), np.array([10.0, 10, 5]), np.array([0, 0]), np.array([1, 2]),
                      np.array([0.1, 0.5]), np.ones(2), np.array([0.01, 0.02]), np.full(2, 0.5), np.zeros(3),
                      np.zeros(0, int), np.zeros(0, int))
    pb, pr = write_bed_vtk(bed, tmp_path / "bed", bridge_data={"mode": np.array([1, -1])})
    mb, mr = meshio.read(pb), meshio.read(pr)
    np.testing.assert_allclose(mb.point_data["radius"], 1.0)
    np.testing.assert_allclose(mr.cell_data["volume"][0], [0.01, 0.02])
    np.testing.assert_allclose(mr.cell_data["mode"][0], [1, -1])
    # the periodic bridge 0-1 is drawn to the image of bead 1 at x = -0.4, not across the box
    np.testing.assert_allclose(mr.points[1], [-0.4, 1, 1])
