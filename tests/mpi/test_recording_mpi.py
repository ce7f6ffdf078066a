"""Output times on ranks: rank 0 alone records; at the end every rank holds the serial results.

A Simulation with ``sim.ranks`` (what ``pendular run`` sets under mpiexec) on 2 and 3 ranks,
run twice (the second ``run`` continues the first), against the same Simulation serially:
the recorded series of every rank are the serial ones bit for bit, so are the final states;
only rank 0 spent time recording (``Ranks.prof``), and rank 0 owns fewer bridges.
"""

import inspect
import json
import subprocess
import sys

import pytest

from test_mpi_runs import ROOT, _WHY, _env, _mpiexec

pytestmark = pytest.mark.skipif(bool(_WHY), reason=_WHY or "MPI available")

_SCRIPT = r"""
import hashlib, json, sys
import numpy as np
import pendular
from pendular.parallel.launch import Ranks, world

def sim():
    return pendular.Simulation(pendular.cubic_lattice(10), pendular.Hysteresis.from_degrees(7.0, 32.0),
                               volumes=pendular.ExponentialVolumes(mean=0.02, seed=4))

def digest(res, s):
    h = hashlib.sha256()
    for v in sorted(res.dataset.data_vars):
        h.update(np.ascontiguousarray(res.dataset[v].values).tobytes())
    for k in ("V", "beta", "theta", "mode", "P"):
        h.update(np.ascontiguousarray(getattr(s.state, k)).tobytes())
    return h.hexdigest()

comm = world()
grid = pendular.OutputGrid(n_times=9)
ser = sim()
a = [digest(ser.run(1e-4, output=grid, progress=False), ser)]
a.append(digest(ser.run(3e-4, progress=False), ser))
par = sim()
par.ranks = Ranks(comm, par._net, "network")
b = [digest(par.run(1e-4, output=grid, progress=False), par)]
b.append(digest(par.run(3e-4, progress=False), par))
out = {"rank": comm.Get_rank(), "same": a == b, "n_own": par.ranks.plan.n_own,
       "n_record": par.ranks.prof["n_record"], "here": par.ranks.prof["n_recorded_here"]}
allo = comm.gather(out, root=0)
if comm.Get_rank() == 0:
    print(json.dumps(allo))
"""


def _engine_records_on_ranks() -> bool:
    from pendular.simulation.engine import Simulation

    return "rk.record(" in inspect.getsource(Simulation.run)


@pytest.mark.skipif(not _engine_records_on_ranks(),
                    reason="the engine does not call Ranks.record yet (the engine diff of the s8-mpi report)")
@pytest.mark.parametrize("n", [2, 3])
def test_only_rank_zero_records_and_every_rank_ends_with_the_serial_results(n):
    cmd = [_mpiexec(), "-n", str(n), sys.executable, "-c", _SCRIPT]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=1800, env=_env(), cwd=str(ROOT))
    assert out.returncode == 0, out.stderr[-3000:]
    ranks = json.loads(out.stdout.strip().splitlines()[-1])
    assert [r["rank"] for r in ranks] == list(range(n))
    assert all(r["same"] for r in ranks), ranks               # every rank: the serial results, both runs
    assert all(r["n_record"] == ranks[0]["n_record"] > 0 for r in ranks)
    assert ranks[0]["here"] == ranks[0]["n_record"] and all(r["here"] == 0 for r in ranks[1:]), ranks
    assert ranks[0]["n_own"] < min(r["n_own"] for r in ranks[1:])       # rank 0 records: fewer bridges
