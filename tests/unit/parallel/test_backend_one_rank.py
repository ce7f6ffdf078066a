"""MPIBackend on one rank, without MPI: a stand-in communicator, against the serial run.

One rank owns every bridge and has no ghosts, but runs everything MPIBackend runs on many:
the owned-slice views, the general kernels on local bead indices (the serial run uses the
lattice kernels), the fused stage (parallel.kernels), the chunk-order reductions and the
global decisions. The multi-rank runs are in tests/mpi.
"""

import math
import types

import numpy as np
import pytest

import pendular
from pendular.backends.numba_backend import NumbaBackend
from pendular.bridge.tables import get_table
from pendular.parallel import decompose as dc
from pendular.parallel import run as prun
from pendular.parallel.backend import MPIBackend
from pendular.simulation import ExponentialVolumes, OutputGrid
from pendular.transport.state import TransportParams


class _Req:
    def Wait(self):
        pass


class _Comm:
    """The calls MPIBackend makes, for a communicator of one rank."""

    def Get_size(self):
        return 1

    def Get_rank(self):
        return 0

    def allgather(self, x):
        return [x]

    def allreduce(self, x, op=None):
        return x

    def Iallreduce(self, send, recv, op=None):
        recv[...] = send
        return _Req()

    def Allgatherv(self, send, recv):
        recv[0][...] = send[0]


_MPI = types.SimpleNamespace(MIN="min", MAX="max", SUM="sum", LAND="land", DOUBLE="double",
                             Request=types.SimpleNamespace(Waitall=lambda reqs: None))


@pytest.fixture(scope="module")
def tab():
    return get_table(progress=False)


def _run(net, tab, integrator, model, backend=None):
    from pendular.transport.integrators import TransportProblem, get_integrator
    from pendular.transport.state import initial_state

    V, _ = ExponentialVolumes(mean=0.02, seed=3).draw(net.n_bridges, math.exp(tab.x_max))
    params = TransportParams(theta_r=math.radians(7.0), theta_a=math.radians(32.0))
    times = OutputGrid(n_times=5).times(1e-4)[1:]
    if backend is None:
        return prun.integrate(net, tab, params, V, times=times, model=model, integrator=integrator)
    plan = dc.make_plans(net, 1, ghosts=(model == "network"))[0]
    lnet = dc.LocalNetwork(plan, net)
    st = initial_state(lnet, tab, params, volumes=V[plan.bridges])
    be = MPIBackend(NumbaBackend(), _Comm(), plan, MPI=_MPI)
    pb = TransportProblem(lnet, tab, params, model=model, backend=be,
                          atol=1e-3 * params.rtol * float(np.mean(V)))
    sch = get_integrator(integrator)(pb)
    pb.adopt(st)
    for t in times:
        while st.t < t:
            sch.step(st, float(t))
    return {"V": st.V, "P": st.P, "theta": st.theta, "n_steps": st.n_steps, "n_rhs": st.n_rhs,
            "n_rejected": st.n_rejected, "exchanges": be.stats["halo_exchanges"]}


@pytest.mark.parametrize("integrator,model", [("rkc", "network"), ("euler", "network"),
                                              ("rkc", "meanfield")])
def test_one_rank_equals_the_serial_lattice_run_bit_for_bit(tab, integrator, model):
    net = pendular.cubic_lattice(6)
    ser = _run(net, tab, integrator, model)
    one = _run(net, tab, integrator, model, backend="mpi")
    assert (one["n_steps"], one["n_rhs"], one["n_rejected"]) == (ser["n_steps"], ser["n_rhs"], ser["n_rejected"])
    for k in ("V", "P", "theta"):
        assert np.array_equal(one[k].view(np.int64), ser[k].view(np.int64)), k
    assert one["exchanges"] == (one["n_rhs"] if model == "network" else 0)
