"""parallel.launch without MPI: launcher detection, and the engine's MPI hook on one stand-in rank.

The engine with ``sim.ranks`` (what ``pendular run`` sets under mpiexec) integrates the rank's
local arrays through MPIBackend and gathers them at every output time; on one rank (the
stand-in communicator of test_backend_one_rank) that must record exactly the serial run.
The runs on 2 real ranks are in tests/mpi/test_cli_mpi.py.
"""

import sys
import types

import numpy as np
import pytest

import pendular
from pendular.errors import ConfigError
from pendular.parallel import launch
from test_backend_one_rank import _MPI, _Comm

MPI1 = types.SimpleNamespace(**vars(_MPI), SIGNED_CHAR="schar")


class _Comm(_Comm):
    """The stand-in of test_backend_one_rank plus the calls Ranks makes (one rank: identities)."""

    def bcast(self, x, root=0):
        return x

    def gather(self, x, root=0):
        return [x]

    def Gatherv(self, send, recv, root=0):
        recv[0][...] = send[0]

    def Allreduce(self, send, recv, op=None):
        recv[...] = send
_VARS = launch.LAUNCHER_SIZE_VARS + launch._RANK_VARS


@pytest.fixture
def no_launcher(monkeypatch):
    for k in _VARS:
        monkeypatch.delenv(k, raising=False)
    return monkeypatch


def test_without_a_launcher_there_is_no_world_and_no_mpi4py_import(no_launcher):
    no_launcher.setitem(sys.modules, "mpi4py", None)      # an import would raise
    assert launch.launcher_size() == 0 and launch.launcher_rank() == 0
    assert launch.world() is None


def test_a_launcher_with_ranks_but_no_mpi4py_is_one_line(no_launcher):
    no_launcher.setenv("PMI_SIZE", "2")
    no_launcher.setenv("PMI_RANK", "1")
    no_launcher.setitem(sys.modules, "mpi4py", None)
    assert launch.launcher_size() == 2 and launch.launcher_rank() == 1
    with pytest.raises(ConfigError, match=r"launched by MPI with 2 ranks but mpi4py is not installed"):
        launch.world()


def test_openmpi_variables_are_read(no_launcher):
    no_launcher.setenv("OMPI_COMM_WORLD_SIZE", "4")
    no_launcher.setenv("OMPI_COMM_WORLD_RANK", "3")
    assert (launch.launcher_size(), launch.launcher_rank()) == (4, 3)


def _sim(model, integrator):
    return pendular.Simulation(pendular.cubic_lattice(6), pendular.Hysteresis.from_degrees(7.0, 32.0),
                               volumes=pendular.ExponentialVolumes(mean=0.02, seed=5), model=model,
                               integrator=integrator)


@pytest.mark.parametrize("integrator,model", [("rkc", "network"), ("euler", "network"), ("rkc", "meanfield")])
def test_the_engine_on_one_stand_in_rank_records_the_serial_run(integrator, model):
    grid = pendular.OutputGrid(n_times=8)
    ser = _sim(model, integrator).run(1e-4, output=grid, progress=False)
    sim = _sim(model, integrator)
    sim.ranks = launch.Ranks(_Comm(), sim._net, model, MPI=MPI1)
    one = sim.run(1e-4, output=grid, progress=False)
    assert sim.ranks.backend.stats["reductions"] > 0          # it did run on the MPI backend
    for k in ("rhs_evaluations", "n_steps", "n_rejected", "trial_evaluations"):
        assert one.stats[k] == ser.stats[k], k
    for v in ser.dataset.data_vars:
        np.testing.assert_array_equal(one.dataset[v].values, ser.dataset[v].values, err_msg=v)


def test_a_checkpoint_on_a_stand_in_rank_is_the_serial_one(tmp_path):
    from pendular.io.checkpoint import load_checkpoint

    _sim("network", "rkc").run(1e-4, checkpoint=tmp_path / "s.npz", checkpoint_every=0.0, progress=False)
    sim = _sim("network", "rkc")
    sim.ranks = launch.Ranks(_Comm(), sim._net, "network", MPI=MPI1)
    sim.run(1e-4, checkpoint=tmp_path / "m.npz", checkpoint_every=0.0, progress=False)   # every step
    s, m = (load_checkpoint(tmp_path / f).data for f in ("s.npz", "m.npz"))
    for k in ("V", "beta", "theta", "mode", "P", "n_rhs", "rho", "h"):
        assert np.array_equal(np.asarray(m["state"][k]), np.asarray(s["state"][k])), k


def _gap_sim():
    from pendular.network.core import make_network

    net = pendular.cubic_lattice(5)
    e = net.explicit()
    rng = np.random.default_rng(0)
    S = np.where(rng.random(net.n_bridges) < 0.5, 0.0, rng.uniform(0.01, 0.1, net.n_bridges))
    gap = make_network(e.bead_a, e.bead_b, net.n_beads, S=S, xi=np.ones(net.n_bridges))
    return pendular.Simulation(gap, pendular.Hysteresis.from_degrees(7.0, 32.0),
                               volumes=pendular.ExponentialVolumes(0.02, seed=5))


def test_ruptures_on_a_stand_in_rank_are_the_serial_ones():
    # half the bridges at gaps: 3 start beyond theirs, 7 rupture during the run (events at a
    # failed trial, the liquid rule on the gathered state, a new decomposition of the rest)
    grid = pendular.OutputGrid(n_times=8)
    ser_sim = _gap_sim()
    ser = ser_sim.run(1e-2, output=grid, progress=False)
    sim = _gap_sim()
    sim.ranks = launch.Ranks(_Comm(), sim._net, "network", MPI=MPI1)
    one = sim.run(1e-2, output=grid, progress=False)
    assert sim.n_ruptured_run == ser_sim.n_ruptured_run == 7 and sim.ranks.plan.n_global == 375 - 10
    assert sim.attrs["mpi_ruptured_across_ranks"] == 0                 # one rank: nothing crosses
    for k in ("rhs_evaluations", "n_steps", "n_rejected", "trial_evaluations"):
        assert one.stats[k] == ser.stats[k], k
    for v in ser.dataset.data_vars:
        np.testing.assert_array_equal(one.dataset[v].values, ser.dataset[v].values, err_msg=v)
    np.testing.assert_array_equal(sim.liquid.film, ser_sim.liquid.film)


def test_moving_gaps_on_a_stand_in_rank_are_the_serial_ones():
    # every other gap bridge opens by 0.3 R0 until t = 5e-3: growing gaps reach their rupture gap
    # (the gap stop, the liquid rule on the gathered state, a new decomposition), the rest stay
    grid = pendular.OutputGrid(n_times=6)
    out = []
    for on_rank in (False, True):
        sim = _gap_sim()
        S = np.asarray(sim.S, np.float64)
        sim.move_gaps(np.where(S > 0, S + 0.3 * (np.arange(S.size) % 2), S), 5e-3)
        if on_rank:
            sim.ranks = launch.Ranks(_Comm(), sim._net, "network", MPI=MPI1)
        out.append((sim, sim.run(1e-2, output=grid, progress=False)))
    (ser_sim, ser), (sim, one) = out
    assert len(ser_sim.gap_ruptures) >= 5 and sim.gap_ruptures == ser_sim.gap_ruptures
    for k in ("rhs_evaluations", "n_steps", "n_rejected", "trial_evaluations", "n_ruptured_run"):
        assert one.stats[k] == ser.stats[k], k
    for v in ser.dataset.data_vars:
        np.testing.assert_array_equal(one.dataset[v].values, ser.dataset[v].values, err_msg=v)
    np.testing.assert_array_equal(sim.S, ser_sim.S)
    np.testing.assert_array_equal(sim.liquid.film, ser_sim.liquid.film)
