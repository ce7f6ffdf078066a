"""`mpiexec -n N pendular run --trajectory ...` against the serial trajectory run, bit for bit.

Every rank runs the frames' events (neighbour search, formation, the liquid rule at the
frames) alike on the replicated bridges; each frame interval's engine run (moving gaps,
ruptures at the rupture gap) is decomposed afresh on the ranks. Rank 0 writes the results
file and prints the one JSON object; the other ranks print nothing. Compared: the ``--json``
summaries (every key but the wall-clock ones) and the results files (every variable but the
per-frame wall times, every attribute but the clock's and ``mpi_ranks``). The trajectory: a
4 x 4 x 3 lattice sheared to gamma = 0.6 over 4 frames (tests/data/make_sheared_trajectory.py),
0.01 T0 per frame interval: bridges form at new contacts and rupture.
"""

import pytest

from test_cli_mpi import WALL, _ok, _pendular
from test_moving_mpi import _generator
from test_mpi_runs import _WHY

pytestmark = pytest.mark.skipif(bool(_WHY), reason=_WHY or "MPI available")

#: the per-frame wall times (series and their means in the summary)
TIMES = {"time_neighbours_s", "time_events_s", "time_flow_s", "time_read_s"}


@pytest.fixture(scope="module")
def sheared(tmp_path_factory):
    p = tmp_path_factory.mktemp("traj") / "shear.dump"
    return _generator().write_sheared_trajectory(p, 4, 4, 3, n_frames=4, gamma=0.6)[0]


_ARGS = ("--dt", 1e-3, "--T0", 100, "--no-progress", "--out", "run.nc", "--json")
_SERIAL = {}


def _serial(tmp_path_factory, sheared):
    if "run" not in _SERIAL:
        d = tmp_path_factory.mktemp("serial")
        _SERIAL["run"] = (_ok(_pendular(d, "--trajectory", sheared, *_ARGS)), d / "run.nc")
    return _SERIAL["run"]


@pytest.mark.parametrize("n", [2, 4])
def test_trajectory_on_ranks_is_the_serial_run(tmp_path, tmp_path_factory, sheared, n):
    import numpy as np
    import xarray as xr

    ser, ser_file = _serial(tmp_path_factory, sheared)
    out = _pendular(tmp_path, "--trajectory", sheared, *_ARGS, n=n)
    par = _ok(out)                       # exactly one JSON object on stdout: rank 0's
    assert out.stderr.count("trajectory: ") == 1, out.stderr[-2000:]   # rank 0 logs, the others do not
    skip = WALL | TIMES
    assert set(par) == set(ser)
    assert {k: par[k] for k in set(par) - skip} == {k: ser[k] for k in set(ser) - skip}
    assert par["n_formed"] > 0 and par["n_ruptured"] > 0 and par["max_abs_volume_drift"] <= 1e-12
    with xr.open_dataset(ser_file) as s, xr.open_dataset(tmp_path / "run.nc") as m:
        assert int(m.attrs["mpi_ranks"]) == n and "mpi_ranks" not in s.attrs
        assert set(s.data_vars) == set(m.data_vars)
        for v in set(s.data_vars) - TIMES:
            np.testing.assert_array_equal(m[v].values, s[v].values, err_msg=v)
        for k in set(s.attrs) - WALL:
            assert np.array_equal(np.asarray(s.attrs[k]), np.asarray(m.attrs[k])), k
