"""Moving gaps on MPI ranks (``Simulation.move_gaps``) against the serial run, bit for bit.

``python -m pendular.parallel.movecheck`` runs the problem on the ranks and then, on rank 0,
serially, and prints one JSON line saying whether the final state (V, beta, theta, P, mode),
the liquid (alive flags, films), the gaps, ``gap_ruptures`` and every results variable are the
serial ones bit for bit, with both runs' counters. The packing: frame 0 of a 6 x 6 x 4 lattice
of tests/data/make_sheared_trajectory.py (324 bridges at gaps ~0.01 R0); 10 % of the gaps open
by 0.1 R0 until t = 0.01, the others close; the run goes on to 0.02 with static gaps. Some of
the growing gaps reach their rupture gap, and their liquid goes to bridges of other ranks.
Two spheres (two bridges in a row of three beads, both opening until they rupture) cover a
network of fewer bridges than ranks after the first rupture (replicated on every rank) and
a run in which every bridge ruptures.
"""

import importlib.util
import json
import subprocess
import sys

import pytest

from test_mpi_runs import ROOT, _WHY, _env, _mpiexec

pytestmark = pytest.mark.skipif(bool(_WHY), reason=_WHY or "MPI available")


def _generator():
    path = ROOT / "tests" / "data" / "make_sheared_trajectory.py"
    spec = importlib.util.spec_from_file_location("make_sheared_trajectory", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def packing(tmp_path_factory):
    p = tmp_path_factory.mktemp("moving") / "bed.dump"
    return _generator().write_sheared_trajectory(p, 6, 6, 4, n_frames=2, gamma=0.0)[0]


def _check(n, *args):
    cmd = [_mpiexec(), "-n", str(n), sys.executable, "-m", "pendular.parallel.movecheck", *map(str, args)]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=_env())
    assert out.returncode == 0, out.stderr[-3000:]
    rep = json.loads(out.stdout)
    bad = [k for k, v in rep.items() if (k.startswith(("bitwise_", "same_"))) and v is not True]
    assert not bad, (bad, rep)
    assert rep["ranks"] == n and rep["n_steps"] == rep["serial_n_steps"]
    assert rep["rhs_evaluations"] == rep["serial_rhs_evaluations"]
    assert abs(rep["volume_drift"]) <= 1e-12
    return rep


@pytest.mark.parametrize("n, order", [(2, "--ranks-first"), (3, "--ranks-after")])
def test_growing_gaps_rupture_on_ranks_as_in_the_serial_run(packing, n, order):
    args = [packing, "--grow-fraction", 0.1, "--grow", 0.1, "--t-gaps", 0.01, "--t-end", 0.02, "--n-times", 6]
    rep = _check(n, *args, *([order] if order == "--ranks-after" else []))
    # some growing gaps ruptured, not all; liquid of ruptured bridges went to other ranks' bridges
    assert 0 < rep["n_gap_ruptures"] < rep["n_growing"] and rep["n_ruptured_run"] == rep["n_gap_ruptures"]
    assert rep["mpi_ruptured_across_ranks"] > 0


def test_two_spheres_pulled_apart_on_two_ranks(tmp_path):
    # three beads in a row, two bridges at gap 0.05 R0 opening by 0.5 R0: both rupture
    csv = tmp_path / "row.csv"
    csv.write_text("x,y,z,r\n0,0,0,1\n2.05,0,0,1\n4.1,0,0,1\n")
    rep = _check(2, csv, "--bridge-gap", 0.1, "--grow-fraction", 1.0, "--grow", 0.5, "--t-gaps", 0.01,
                 "--t-end", 0.02, "--n-times", 4, "--seed", 3)
    assert rep["n_bridges"] == 2 and rep["n_gap_ruptures"] == 2
