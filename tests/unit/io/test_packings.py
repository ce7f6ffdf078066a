"""Packing import/export: CSV, LAMMPS/LIGGGHTS dumps, read_packing dispatch, units, overlaps, and one
error line naming the file and line for every bad input."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pendular.errors import ConfigError, DomainError
from pendular.io.packings import (Packing, check_packing, detect_format, read_csv, read_lammps_dump, read_packing,
                                  write_csv)

DATA = Path(__file__).resolve().parents[2] / "data"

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

ONE = """ITEM: TIMESTEP
7
ITEM: NUMBER OF ATOMS
2
ITEM: BOX BOUNDS pp pp ff
0.0 10.0
0.0 10.0
0.0 10.0
ITEM: ATOMS id type x y z radius
1 1 2.0 5.0 1.0 1.0
2 1 6.0 5.0 1.0 1.0
"""


def _write(tmp_path, text, name="d.dump"):
    f = tmp_path / name
    if isinstance(text, bytes):
        f.write_bytes(text)
    else:
        f.write_text(text)
    return f


def _one_line_error(exc_type, fn, *args, match=None, **kw):
    """The call raises exc_type with a one-line message (the CLI prints it as is); returns the message."""
    with pytest.raises(exc_type) as info:
        fn(*args, **kw)
    msg = str(info.value)
    assert "\n" not in msg, msg
    if match is not None:
        assert all(m in msg for m in ([match] if isinstance(match, str) else match)), msg
    assert not isinstance(info.value, (IndexError, KeyError))
    return msg


# ------------------------------------------------------------------ LAMMPS dumps: formats

def test_lammps_dump_last_frame_box_and_periodicity(tmp_path):
    f = _write(tmp_path, DUMP)
    p = read_lammps_dump(f)
    assert p.periodic == (True, True, False)
    np.testing.assert_allclose(p.box, [10, 10, 20])
    np.testing.assert_allclose(p.centres[0], [5.0, 5.0, 1.0])  # shifted to the origin
    np.testing.assert_allclose(p.centres[1], [7.0, 5.0, 1.0])
    assert p.radii.tolist() == [1.0, 1.0, 1.0]
    assert p.ids.tolist() == [1, 2, 3] and p.ids.dtype == np.int64
    assert p.R0 == 1.0 and p.source == str(f)


def test_lammps_dump_overlap_across_periodic_boundary_names_the_pair(tmp_path):
    # first frame: beads 3 (x = 4.5) and 2 (x = -4.6) are 0.9 apart through the x boundary
    f = _write(tmp_path, DUMP)
    msg = _one_line_error(DomainError, read_lammps_dump, f, frame=0,
                          match=["bead id 2 (line 12)", "bead id 3 (line 10)", "overlap by", "0.05"])
    assert str(f) in msg
    _one_line_error(DomainError, read_lammps_dump, f, frame=5, match="frame = 5 but the dump has 2 frame(s)")
    assert read_lammps_dump(f, frame=1).n_beads == read_lammps_dump(f, frame=-1).n_beads == 3


def test_lammps_extra_columns_any_order_diameter_and_scaled_coordinates(tmp_path):
    text = ONE.replace("id type x y z radius", "vx fx omegax diameter type zs ys xs id mass")
    text = text.replace("1 1 2.0 5.0 1.0 1.0", "0.1 0.2 0.3 2.0 1 0.1 0.5 0.2 1 4.19")
    text = text.replace("2 1 6.0 5.0 1.0 1.0", "0.1 0.2 0.3 2.0 1 0.1 0.5 0.6 2 4.19")
    p = read_lammps_dump(_write(tmp_path, text))
    np.testing.assert_allclose(p.centres, [[2.0, 5.0, 1.0], [6.0, 5.0, 1.0]])
    np.testing.assert_allclose(p.radii, 1.0)


def test_liggghts_chute_header_with_a_repeated_column_name(tmp_path):
    # the LIGGGHTS tutorials dump "id type type x y z ix iy iz vx vy vz fx fy fz omegax omegay omegaz radius"
    names = "id type type x y z ix iy iz vx vy vz fx fy fz omegax omegay omegaz radius"
    text = ONE.replace("id type x y z radius", names)
    text = text.replace("1 1 2.0 5.0 1.0 1.0", "1 1 1 2.0 5.0 1.0 0 0 0" + " 0.0" * 9 + " 1.0")
    text = text.replace("2 1 6.0 5.0 1.0 1.0", "2 1 1 6.0 5.0 1.0 1 0 0" + " 0.0" * 9 + " 1.0")
    p = read_lammps_dump(_write(tmp_path, text))
    np.testing.assert_allclose(p.centres, [[2.0, 5.0, 1.0], [6.0, 5.0, 1.0]])


def test_lammps_beads_outside_the_periodic_box_are_wrapped(tmp_path):
    text = ONE.replace("2 1 6.0 5.0 1.0 1.0", "2 1 13.5 -2.0 1.0 1.0")  # unwrapped/lagging coordinates
    p = read_lammps_dump(_write(tmp_path, text))
    np.testing.assert_allclose(p.centres[1], [3.5, 8.0, 1.0])
    assert np.all(p.centres[:, :2] >= 0) and np.all(p.centres[:, :2] < 10)
    # xu yu zu (unwrapped) are wrapped the same way
    p2 = read_lammps_dump(_write(tmp_path, text.replace("x y z", "xu yu zu"), "u.dump"))
    np.testing.assert_array_equal(p2.centres, p.centres)


@pytest.mark.parametrize("flags,per", [("pp pp ff", (True, True, False)), ("pp pp fm", (True, True, False)),
                                       ("ss sm ff", (False, False, False)), ("pp ff pp", (True, False, True))])
def test_lammps_boundary_flags(tmp_path, flags, per):
    p = read_lammps_dump(_write(tmp_path, ONE.replace("pp pp ff", flags)))
    assert p.periodic == per


def test_lammps_units_and_time_items_are_skipped_and_periodic_box_override(tmp_path):
    text = "ITEM: UNITS\nsi\nITEM: TIME\n0.0\n" + ONE
    p = read_lammps_dump(_write(tmp_path, text), periodic=(False, False, False), box=((0, 0, 0), (20, 20, 20)))
    assert p.periodic == (False, False, False)
    np.testing.assert_allclose(p.box, [20, 20, 20])


def test_lammps_truncated_last_frame_suggests_the_previous_one(tmp_path):
    text = ONE + ONE.replace("7\n", "8\n").rsplit("\n", 2)[0] + "\n"   # second frame lacks its last atom
    f = _write(tmp_path, text)
    _one_line_error(DomainError, read_lammps_dump, f, match=["line 20", "NUMBER OF ATOMS = 2 but only 1",
                                                             "frame=-2"])
    assert read_lammps_dump(f, frame=-2).n_beads == 2


# ------------------------------------------------------------------ LAMMPS dumps: every error names file and line

@pytest.mark.parametrize("edit,where,what", [
    (("x y z radius", "q y z radius"), "line 9", "missing coordinate"),
    (("x y z radius", "x y z vx"), "line 9", "missing column 'radius'"),
    (("ITEM: BOX BOUNDS pp pp ff", "ITEM: BOX BOUNDS xy xz yz pp pp ff"), "line 5", "triclinic"),
    (("0.0 10.0\n0.0 10.0\n0.0 10.0", "0.0 10.0 0.5\n0.0 10.0 0\n0.0 10.0 0"), "line 6", "triclinic"),
    (("0.0 10.0\n0.0 10.0\n0.0 10.0", "0.0 10.0\nzero ten\n0.0 10.0"), "line 7", "not two numbers"),
    (("0.0 10.0\n0.0 10.0\n0.0 10.0", "0.0 10.0\n0.0 10.0\n5.0 5.0"), "line 8", "lo < hi"),
    (("pp pp ff", "pp pf ff"), "line 5", "flags"),
    (("ITEM: NUMBER OF ATOMS\n2", "ITEM: NUMBER OF ATOMS\n0"), "line 4", "NUMBER OF ATOMS = 0"),
    (("ITEM: NUMBER OF ATOMS\n2", "ITEM: NUMBER OF ATOMS\ntwo"), "line 4", "NUMBER OF ATOMS"),
    (("2 1 6.0 5.0 1.0 1.0", "2 1 6.0 5.0 1.0"), "line 11", "5 values"),
    (("2 1 6.0 5.0 1.0 1.0", "2 1 6.0 abc 1.0 1.0"), "line 11", "y = 'abc' is not a number"),
    (("2 1 6.0 5.0 1.0 1.0", "2 1 nan 5.0 1.0 1.0"), "line 11", "not finite"),
    (("2 1 6.0 5.0 1.0 1.0", "2 1 6.0 5.0 1.0 -1.0"), "line 11", "radius = -1"),
    (("2 1 6.0 5.0 1.0 1.0", "1 1 6.0 5.0 1.0 1.0"), "line 11", "repeats the id of line 10"),
    (("2 1 6.0 5.0 1.0 1.0", "2.5 1 6.0 5.0 1.0 1.0"), "line 11", "id = 2.5 is not an integer"),
    (("ITEM: TIMESTEP\n7", "ITEM: TIMESTEP\nseven"), "line 2", "TIMESTEP"),
])
def test_lammps_errors_name_file_and_line(tmp_path, edit, where, what):
    f = _write(tmp_path, ONE.replace(*edit))
    msg = _one_line_error(DomainError, read_lammps_dump, f, match=[where, what])
    assert msg.startswith(str(f))


def test_lammps_empty_binary_and_not_a_dump(tmp_path):
    _one_line_error(DomainError, read_lammps_dump, _write(tmp_path, ""), match="empty dump file")
    _one_line_error(DomainError, read_lammps_dump, _write(tmp_path, ONE.encode().replace(b"6.0", b"6\xff0")),
                    match=["line 11", "byte 0xff", "not UTF-8"])
    _one_line_error(DomainError, read_lammps_dump, _write(tmp_path, "x y z r\n1 1 1 1\n"),
                    match=["line 1", "not a LAMMPS dump"])
    _one_line_error(DomainError, read_lammps_dump, _write(tmp_path, "hello\n" + ONE),
                    match=["line 1", "before the first"])
    _one_line_error(DomainError, read_lammps_dump, _write(tmp_path, ONE.replace("ITEM: BOX BOUNDS pp pp ff\n"
                                                                                "0.0 10.0\n0.0 10.0\n0.0 10.0\n",
                                                                                "")),
                    match=["line 1", "lacks ITEM: BOX BOUNDS"])
    _one_line_error(ConfigError, read_lammps_dump, tmp_path / "missing.dump", match="cannot read")


# ------------------------------------------------------------------ CSV

def test_csv_header_any_order_diameter_and_round_trip(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("id,diameter,z,y,x,label\n10,2.0,1.0,1.0,1.0,glass\n11,1.6,1.0,1.0,3.0,steel\n")
    p = read_csv(f, box=(6.0, 6.0, 4.0))
    np.testing.assert_allclose(p.radii, [1.0, 0.8])
    np.testing.assert_allclose(p.centres[1], [3.0, 1.0, 1.0])
    assert p.ids.tolist() == [10, 11] and p.periodic == (True, True, False)
    g = tmp_path / "q.csv"
    write_csv(p, g)
    q = read_csv(g)
    np.testing.assert_array_equal(q.centres, p.centres)
    np.testing.assert_array_equal(q.box, p.box)
    assert q.periodic == p.periodic and q.ids.tolist() == [10, 11]


def test_csv_whitespace_semicolon_comments_and_headerless(tmp_path):
    a = read_csv(_write(tmp_path, "# tomography export\n  x  y  z  r\n1 1 1 1\n\n3.5 1 1 1\n", "a.txt"))
    b = read_csv(_write(tmp_path, "x;y;z;radius\n1;1;1;1\n3.5;1;1;1\n", "b.csv"))
    c = read_csv(_write(tmp_path, "1,1,1,1\n3.5,1,1,1\n", "c.csv"))
    d = read_csv(_write(tmp_path, b"\xef\xbb\xbfx,y,z,r\r\n1,1,1,1\r\n3.5,1,1,1\r\n", "d.csv"))  # BOM, CRLF
    _one_line_error(DomainError, read_csv, _write(tmp_path, "x,y,z,r\n1,1,1,1\f\n1,x,1,1\n", "e.csv"),
                    match="line 3")                 # a form feed does not shift the line numbers
    for p in (a, b, c, d):
        assert p.periodic == (False, False, False)      # no box: the bounding box, not periodic
        np.testing.assert_allclose(p.centres, [[1, 1, 1], [3.5, 1, 1]])
        np.testing.assert_allclose(p.box, [4.5, 2, 2])


@pytest.mark.parametrize("text,where,what", [
    ("x,y,r\n1,1,1\n", "line 1", "missing column 'z'"),
    ("x,y,z\n1,1,1\n", "line 1", "missing column 'radius'"),
    ("x,y,z,r,x\n1,1,1,1,1\n", "line 1", "'x' appears twice"),
    ("x,y,z,r\n1,1,1,1\n2,2,2\n", "line 3", "3 values, but the header on line 1 has 4 columns"),
    ("# c\nx,y,z,r\n1,1,1,1\n1,one,1,1\n", "line 4", "y = 'one' is not a number"),
    ("x,y,z,r\n1,1,1,1\n1,nan,1,1\n", "line 3", "not finite"),
    ("1 1 1 -1\n", "line 1", "radius = -1"),
    ("x,y,z,r\n", "line 1", "no data rows"),
    ("1 1 1\n", "line 1", "3 columns without a header"),
    ("id,x,y,z,r\n4,1,1,1,1\n4,5,1,1,1\n", "line 3", "id 4 repeats the id of line 2"),
])
def test_csv_errors_name_file_and_line(tmp_path, text, where, what):
    f = _write(tmp_path, text, "p.csv")
    msg = _one_line_error(DomainError, read_csv, f, box=(9, 9, 9), match=[where, what])
    assert msg.startswith(str(f))


def test_csv_empty_binary_box_and_periodicity(tmp_path):
    f = _write(tmp_path, "# only a comment\n\n", "e.csv")
    _one_line_error(DomainError, read_csv, f, match=[str(f), "empty packing file"])
    _one_line_error(DomainError, read_csv, _write(tmp_path, b"x,y,z,r\n1,1,1,\xe91\n", "b.csv"),
                    match=["line 2", "byte 0xe9", "column 7"])
    f = _write(tmp_path, "x,y,z,r\n1,1,1,1\n", "p.csv")
    _one_line_error(DomainError, read_csv, f, box=(1.5, 6, 6), match="smaller than a bead")
    _one_line_error(ConfigError, read_csv, f, periodic=(True, True, False), match="periodic axes need a box")
    _one_line_error(ConfigError, read_csv, f, box=(1, 2), match="box has shape")
    assert read_csv(f, box=(6, 6, 6), periodic=(0, 0, 0)).periodic == (False, False, False)


# ------------------------------------------------------------------ units and overlaps

def test_length_unit_auto_is_the_largest_radius_and_explicit(tmp_path):
    f = _write(tmp_path, "x,y,z,r\n0.001,0.001,0.001,0.001\n0.0028,0.001,0.001,0.0008\n", "m.csv")
    p = read_csv(f, box=(0.01, 0.01, 0.01))
    assert p.R0 == 0.001
    np.testing.assert_allclose(p.radii, [1.0, 0.8])
    np.testing.assert_allclose(p.box, [10, 10, 10])
    np.testing.assert_allclose(p.centres[1], [2.8, 1.0, 1.0])
    q = read_csv(f, box=(0.01, 0.01, 0.01), length_unit=0.002)
    assert q.R0 == 0.002
    np.testing.assert_allclose(q.radii, [0.5, 0.4])
    g = tmp_path / "r0.csv"
    write_csv(q, g)                              # written in R0: read back as is, not rescaled
    np.testing.assert_array_equal(read_csv(g).radii, q.radii)
    for bad in (0.0, -1.0, float("nan"), "mm"):
        _one_line_error(ConfigError, read_csv, f, box=(0.01, 0.01, 0.01), length_unit=bad, match="length_unit")


@pytest.mark.parametrize("ov,tol,ok", [(0.05, 0.05, True), (0.0501, 0.05, False), (0.0, 0.0, True),
                                       (0.001, 0.0, False), (0.2, 0.25, True), (0.019, None, True)])
def test_overlap_tolerance_edges(tmp_path, ov, tol, ok):
    # radii 1 and 0.5: the overlap is measured against the smaller radius
    d = 1.5 - 0.5 * ov
    f = _write(tmp_path, f"id,x,y,z,r\n7,1,1,1,1\n9,{1 + d!r},1,1,0.5\n", "o.csv")
    kw = {} if tol is None else {"overlap_tolerance": tol}
    if ok:
        p = read_csv(f, box=(8, 8, 8), **kw)
        st = check_packing(p.centres, p.radii, p.box, p.periodic, max_overlap=0.99)
        assert st["max_overlap"] == pytest.approx(ov, abs=1e-9)
    else:
        _one_line_error(DomainError, read_csv, f, box=(8, 8, 8), **kw,
                        match=["bead id 7 (line 2)", "bead id 9 (line 3)", f"allowed overlap_tolerance = {tol:g}"])


def test_overlap_tolerance_option_is_checked(tmp_path):
    f = _write(tmp_path, ONE)
    for bad in (-0.1, 1.0, float("nan")):
        _one_line_error(ConfigError, read_lammps_dump, f, overlap_tolerance=bad, match="overlap_tolerance")


# ------------------------------------------------------------------ dispatch

def test_read_packing_dispatch_by_content_and_extension(tmp_path):
    f = _write(tmp_path, ONE, "pour.txt")            # a dump with a CSV-ish name: content wins
    assert detect_format(f) == "lammps"
    assert read_packing(f).n_beads == 2
    g = _write(tmp_path, "x y z r\n1 1 1 1\n", "beads.dump")
    assert detect_format(g) == "lammps"               # by extension: then a clear error
    _one_line_error(DomainError, read_packing, g, match="not a LAMMPS dump")
    assert read_packing(g, format="csv").n_beads == 1
    h = _write(tmp_path, "x y z r\n1 1 1 1\n", "beads.dat")
    assert detect_format(h) == "csv" and read_packing(h).R0 == 1.0
    _one_line_error(ConfigError, read_packing, h, format="xyz", match="format = 'xyz'")
    _one_line_error(ConfigError, read_packing, h, frame=0, match="frame = 0 applies only to LAMMPS")
    _one_line_error(ConfigError, read_packing, tmp_path / "nope.csv", match="cannot read")
    p = read_packing(f, frame=0, length_unit=2.0, periodic=(False, False, False))
    assert p.R0 == 2.0 and p.periodic == (False, False, False)
    p = read_packing(f, box=np.array([10.0, 10.0, 10.0]), periodic=np.array([1, 1, 0]))
    assert p.periodic == (True, True, False)


def test_packing_defaults_ids_and_R0():
    p = Packing(np.zeros((2, 3)), np.ones(2), np.ones(3), (1, 1, 0))
    assert p.ids.tolist() == [0, 1] and p.R0 == 1.0 and p.source == "" and p.periodic == (True, True, False)


def test_io_does_not_import_particles():
    code = ("import sys, pendular.io.packings, pendular.io.beds, pendular.network; "
            "bad = [m for m in sys.modules if m.startswith('pendular.particles')]; assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


# ------------------------------------------------------------------ the LIGGGHTS test input

def test_liggghts_pour_dump_reads_with_defaults_and_gives_a_settled_network():
    import time

    from pendular.network import network_from_packing

    f = DATA / "liggghts_pour.dump"
    t0 = time.perf_counter()
    p = read_packing(f)
    net = network_from_packing(p)
    elapsed = time.perf_counter() - t0
    assert p.R0 == 1e-3                                  # metres; the largest radius is 1 mm
    assert p.n_beads == 2200 and p.periodic == (True, True, False)
    np.testing.assert_allclose(p.box, [20.0, 20.0, 60.0])
    assert p.radii.min() >= 0.8 and p.radii.max() == 1.0
    assert sorted(p.ids.tolist()) == list(range(1, 2201)) and np.all(np.diff(p.ids) > 0)
    assert np.all(p.centres[:, :2] >= 0) and np.all(p.centres[:, :2] < 20.0)
    st = check_packing(p.centres, p.radii, p.box, p.periodic)
    assert 0.002 < st["median_overlap"] < 0.004 and 0.01 < st["max_overlap"] < 0.025
    # every overlap is a contact: one bridge per overlapping pair, S = 0
    assert net.n_bridges == st["n_overlaps"] and np.all(net.S == 0.0)
    per_bead = 2 * net.n_bridges / net.n_beads
    assert 4.0 < per_bead < 7.0
    assert np.all(net.xi > 0.79) and np.all(net.xi <= 1.0)
    assert elapsed < 10.0
    # a stricter tolerance refuses the largest overlaps, naming the pair
    _one_line_error(DomainError, read_packing, f, overlap_tolerance=0.01, match=["bead id", "(line", "overlap by"])


def _make_dump():
    sys.path.insert(0, str(DATA))
    try:
        import make_dump
    finally:
        sys.path.remove(str(DATA))
    return make_dump


def test_make_dump_is_deterministic_for_a_small_bed(tmp_path):
    make_dump = _make_dump()
    a = tmp_path / "a.dump"
    b = tmp_path / "b.dump"
    make_dump.write_dump(a, n=200, seed=3, max_steps=300)
    make_dump.write_dump(b, n=200, seed=3, max_steps=300)
    assert a.read_bytes() == b.read_bytes()
    p = read_packing(a, overlap_tolerance=0.5)      # still falling after 300 steps: soft overlaps
    assert p.n_beads == 200 and p.R0 == 1e-3 and p.periodic == (True, True, False)


@pytest.mark.slow
def test_make_dump_regenerates_the_committed_file(tmp_path):
    make_dump = _make_dump()
    out = tmp_path / "pour.dump"
    st = make_dump.write_dump(out)
    assert out.read_bytes() == (DATA / "liggghts_pour.dump").read_bytes()
    assert 0.002 < st["median_overlap"] < 0.004 and st["max_overlap"] < 0.025
