"""DEM trajectories: frames indexed lazily, ordered by TIMESTEP, beads tracked by id; one error line per bad input."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from pendular.errors import ConfigError, DomainError
from pendular.io.packings import read_lammps_dump
from pendular.io.trajectory import read_trajectory

DATA = Path(__file__).resolve().parents[2] / "data"


def _generator():
    spec = importlib.util.spec_from_file_location("make_sheared_trajectory", DATA / "make_sheared_trajectory.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


GEN = _generator()


def _frame(ts, ids, xyz, r=0.5, box=((0, 10), (0, 10), (0, 10)), flags="pp pp ff", order=None):
    ids = np.asarray(ids)
    xyz = np.asarray(xyz, float)
    order = np.arange(ids.size) if order is None else order
    lines = [f"ITEM: TIMESTEP\n{ts}\nITEM: NUMBER OF ATOMS\n{ids.size}\nITEM: BOX BOUNDS {flags}\n"
             + "".join(f"{lo} {hi}\n" for lo, hi in box) + "ITEM: ATOMS id type x y z radius\n"]
    lines += [f"{ids[k]} 1 {xyz[k, 0]} {xyz[k, 1]} {xyz[k, 2]} {r}\n" for k in order]
    return "".join(lines)


IDS = [1, 2, 3]
X = [[1, 1, 1], [2.5, 1, 1], [5, 5, 5]]


def test_multi_frame_file_matches_read_lammps_dump_frame_by_frame(tmp_path):
    p = GEN.write_sheared_trajectory(tmp_path / "s.dump", 4, 4, 3, n_frames=5, gamma=1.0)[0]
    tr = read_trajectory(p)
    assert tr.n_frames == 5 and tr.n_beads == 48 and tr.R0 == 1.0
    assert tr.timesteps.tolist() == [0, 1000, 2000, 3000, 4000]
    for k, f in enumerate(tr):
        ref = read_lammps_dump(p, frame=k)
        assert f.index == k and f.timestep == tr.timesteps[k]
        np.testing.assert_array_equal(f.packing.ids, ref.ids)
        np.testing.assert_array_equal(f.packing.centres, ref.centres)
        np.testing.assert_array_equal(f.packing.box, ref.box)
        assert f.packing.periodic == (True, True, False)


def test_beads_tracked_by_id_not_by_line(tmp_path):
    # the same beads, rows in another order in each frame: bead index i is id ids[i] in every frame
    rng = np.random.default_rng(3)
    text = "".join(_frame(ts, IDS, X, order=rng.permutation(3)) for ts in (0, 10, 20))
    (tmp_path / "a.dump").write_text(text)
    tr = read_trajectory(tmp_path / "a.dump")
    for f in tr:
        np.testing.assert_array_equal(f.packing.ids, [1, 2, 3])
        np.testing.assert_allclose(f.packing.centres * tr.R0, X)


def test_many_files_in_any_order_are_sorted_by_timestep(tmp_path):
    files = GEN.write_sheared_trajectory(tmp_path / "d", 4, 4, 3, n_frames=4, gamma=1.0, per_frame_files=True)
    one = GEN.write_sheared_trajectory(tmp_path / "all.dump", 4, 4, 3, n_frames=4, gamma=1.0)[0]
    shuffled = [files[2], files[0], files[3], files[1]]   # as a shell glob sorts d.1000 before d.200
    tr = read_trajectory(shuffled)
    ref = read_trajectory(one)
    assert tr.timesteps.tolist() == ref.timesteps.tolist() == [0, 1000, 2000, 3000]
    assert set(tr.paths) == {str(f) for f in files}
    for f, g in zip(tr, ref):
        np.testing.assert_array_equal(f.packing.centres, g.packing.centres)
        assert f.source == str(files[f.index])


def test_unsorted_frames_in_a_file_are_refused_naming_file_and_timestep(tmp_path):
    p = tmp_path / "u.dump"
    p.write_text(_frame(0, IDS, X) + _frame(20, IDS, X) + _frame(10, IDS, X))
    with pytest.raises(DomainError, match=r"u\.dump, line 25: TIMESTEP 10 comes after TIMESTEP 20"):
        read_trajectory(p)


def test_duplicate_timesteps_refused_naming_both_files(tmp_path):
    (tmp_path / "a.dump").write_text(_frame(0, IDS, X) + _frame(10, IDS, X))
    (tmp_path / "b.dump").write_text(_frame(10, IDS, X))
    with pytest.raises(DomainError, match=r"TIMESTEP 10 appears twice .*a\.dump, line 13"):
        read_trajectory([tmp_path / "a.dump", tmp_path / "b.dump"])
    (tmp_path / "c.dump").write_text(_frame(0, IDS, X) + _frame(0, IDS, X))
    with pytest.raises(DomainError, match="TIMESTEP 0 repeats TIMESTEP 0"):
        read_trajectory(tmp_path / "c.dump")


def test_beads_leaving_or_entering_are_refused_naming_frame_and_ids(tmp_path):
    p = tmp_path / "l.dump"
    p.write_text(_frame(0, IDS, X) + _frame(10, [1, 2], X[:2]) + _frame(20, [1, 2, 4], X))
    tr = read_trajectory(p)           # the index and frame 0 read fine: frames are parsed when reached
    with pytest.raises(DomainError, match=r"l\.dump: frame at TIMESTEP 10: 1 bead id\(s\) of the first frame are "
                                          r"missing \(3\).*open boundaries"):
        tr.frame(1)
    with pytest.raises(DomainError, match=r"TIMESTEP 20: 1 bead id\(s\) of the first frame are missing \(3\); "
                                          r"1 new bead id\(s\) appear \(4\)"):
        tr.frame(2)


def test_errors_in_a_later_frame_name_the_file_line(tmp_path):
    p = tmp_path / "bad.dump"
    bad = _frame(10, IDS, X).replace("2.5 1.0 1.0 0.5", "2.5 1.0 nan? 0.5")
    p.write_text(_frame(0, IDS, X) + bad)
    tr = read_trajectory(p)
    with pytest.raises(DomainError, match=r"bad\.dump, line 23: z = 'nan\?' is not a number"):
        list(tr)


def test_changing_periodic_box_is_per_frame(tmp_path):
    p = tmp_path / "box.dump"
    p.write_text(_frame(0, IDS, X) + _frame(5, IDS, X, box=((0, 12), (0, 10), (0, 10))))
    tr = read_trajectory(p)
    np.testing.assert_allclose(tr.frame(0).packing.box * tr.R0, [10, 10, 10])
    np.testing.assert_allclose(tr.frame(1).packing.box * tr.R0, [12, 10, 10])


def test_triclinic_and_options_refused(tmp_path):
    p = tmp_path / "tri.dump"
    p.write_text(_frame(0, IDS, X, flags="xy xz yz pp pp ff"))
    with pytest.raises(DomainError, match="triclinic box"):
        read_trajectory(p)
    (tmp_path / "ok.dump").write_text(_frame(0, IDS, X) + _frame(1, IDS, X))
    with pytest.raises(ConfigError, match="length_unit"):
        read_trajectory(tmp_path / "ok.dump", length_unit=-1.0)
    with pytest.raises(ConfigError, match="cannot read dump file"):
        read_trajectory(tmp_path / "missing.dump")
    with pytest.raises(ConfigError, match="at least one"):
        read_trajectory([])
    (tmp_path / "csv.dump").write_text("x,y,z,r\n1,1,1,1\n")
    with pytest.raises(DomainError, match="no 'ITEM: TIMESTEP'"):
        read_trajectory(tmp_path / "csv.dump")
    with pytest.raises(DomainError, match=r"frame = 5 is outside the allowed range 0\.\.1"):
        read_trajectory(tmp_path / "ok.dump").frame(5)


def test_length_unit_fixed_by_the_first_frame(tmp_path):
    p = tmp_path / "u.dump"
    p.write_text(_frame(0, IDS, X, r=0.5) + _frame(1, IDS, X, r=0.5))
    tr = read_trajectory(p)
    assert tr.R0 == 0.5
    np.testing.assert_allclose(tr.frame(1).packing.radii, 1.0)
    tr2 = read_trajectory(p, length_unit=0.25)
    assert tr2.R0 == 0.25
    np.testing.assert_allclose(tr2.frame(1).packing.radii, 2.0)


def test_fast_atoms_block_equals_the_generic_parse_and_keeps_line_errors(tmp_path, monkeypatch):
    """The ATOMS block fast path (np.loadtxt on rows checked to hold one value per column) gives the same
    packing as the generic line-by-line parse, and every row it cannot take goes to the generic path, whose
    errors name the line."""
    from pendular.io import packings

    p = GEN.write_sheared_trajectory(tmp_path / "s.dump", 5, 4, 3, n_frames=3, gamma=0.7)[0]
    fast = [f.packing for f in read_trajectory(p)]
    monkeypatch.setattr(packings, "_atoms_block", lambda *a: None)      # the generic path only
    slow = [f.packing for f in read_trajectory(p)]
    monkeypatch.undo()
    for a, b in zip(fast, slow):
        for k in ("centres", "radii", "ids", "box"):
            np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    assert packings._atoms_block(["1 2 3", "4 5 6"], 0, 2, 2, 3) is not None
    for rows in (["1 2 3", "4 5"], ["1 2 3", "4 5 6 7"], ["1 2 3", ""], ["1 2 3", "ITEM: X Y"], ["1 2 3", "4 \u00e9 6"]):
        assert packings._atoms_block(rows, 0, 2, 2, 3) is None, rows
    frame = _frame(0, IDS, X)
    for old, new, msg in (("2.5 1.0 1.0 0.5", "2.5 1.0 1.0", r"line 11: 5 values, but ITEM: ATOMS on line 9 names 6"),
                          ("2.5 1.0 1.0 0.5", "2.5 1.0 1x 0.5", r"line 11: z = '1x' is not a number"),
                          ("3 1 5.0", "2 1 5.0", r"line 12: bead id 2 repeats the id of line 11")):
        (tmp_path / "e.dump").write_text(frame.replace(old, new))
        with pytest.raises(DomainError, match=msg):
            read_trajectory(tmp_path / "e.dump")


def test_contact_candidates_of_the_reader_are_the_search_of_the_packing(tmp_path):
    import dataclasses

    from pendular.network.packing import candidate_pairs
    from pendular.simulation.trajectory import _gaps, _touching

    p = GEN.write_sheared_trajectory(tmp_path / "s.dump", 5, 4, 3, n_frames=2, gamma=0.3)[0]
    pk = read_trajectory(p).frame(1).packing
    c, a, b = pk.candidates
    assert c is pk.centres
    ra, rb = candidate_pairs(pk.centres, pk.box, np.array(pk.periodic), 2.0 * float(pk.radii.max()))
    np.testing.assert_array_equal(a, ra)
    np.testing.assert_array_equal(b, rb)
    moved = dataclasses.replace(pk, centres=pk.centres[::-1].copy())   # stale candidates are not used
    ta, tb = _touching(moved)
    fa, fb = candidate_pairs(moved.centres, moved.box, np.array(moved.periodic), 2.0 * float(moved.radii.max()))
    keep = _gaps(moved, fa, fb) <= 0.0
    assert ta.size and np.array_equal(ta, fa[keep]) and np.array_equal(tb, fb[keep])
