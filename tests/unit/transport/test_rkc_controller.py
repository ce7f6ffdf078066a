"""RKC2's per-step economies: first same as last, the kept stiffness bound, the step controller.

Each is checked against a quantity computed independently of it: the flux of the committed
state evaluated afresh, the bound evaluated afresh at every step, and the observables of a run
that evaluates the bound at every step.
"""

import math

import numpy as np
import pytest

from pendular.backends.numba_backend import NumbaBackend
from pendular.backends.testing import synthetic_table
from pendular.errors import ConfigError
from pendular.network import cubic_lattice
from pendular.transport import TransportParams, initial_state, simulate
from pendular.transport.integrators import RKC2, TransportProblem

TR, TA = math.radians(7.0), math.radians(32.0)


@pytest.fixture(scope="module")
def tab():
    return synthetic_table()


def _problem(tab, backend, L=4, seed=3, **kw):
    net = cubic_lattice(L)
    p = TransportParams(theta_r=TR, theta_a=TA, **kw)
    st = initial_state(net, tab, p, mean_volume=0.02, seed=seed)
    pb = TransportProblem(net, tab, p, backend=backend, atol=1e-3 * p.rtol * float(np.mean(st.V)))
    pb.adopt(st)
    return pb, st


@pytest.mark.parametrize("backend", ["numba", "numba-general", "numpy"])
def test_reused_flux_is_the_flux_of_the_committed_state_bit_for_bit(tab, backend):
    be = NumbaBackend(fast_path=False) if backend == "numba-general" else backend
    pb, st = _problem(tab, be)
    scheme = RKC2(pb)
    fresh = np.empty(st.n_bridges)
    for t_stop in np.geomspace(1e-7, 1e-2, 30):
        while st.t < t_stop:
            scheme.step(st, t_stop)
            pb.flux(st, st.P, fresh)
            assert np.array_equal(scheme.F0, fresh)
    assert st.n_steps > 30


def test_kept_bound_is_renewed_and_bounds_the_fresh_one(tab):
    """While kept, the bound never falls below the one a fresh evaluation gives by more than
    the safety factor's margin, and it is kept only over intervals of 1, 2, 4, ... steps."""
    pb, st = _problem(tab, "numba", rho_every=8)
    scheme = RKC2(pb)
    evaluated = []
    orig = pb.spectral_bound

    def counted(s):
        evaluated.append(s.n_steps)
        return orig(s)

    pb.spectral_bound = counted
    intervals = set()
    for t_stop in np.geomspace(1e-6, 0.05, 40):
        while st.t < t_stop:
            scheme.step(st, t_stop)
            intervals.add(st.rho_interval)
            true = orig(st) / pb.params.rho_safety        # the unscaled bound at the new state
            assert st.rho >= true / 1.05 ** st.rho_age
    assert len(evaluated) < st.n_steps               # the bound was kept over some steps
    assert intervals <= {1, 2, 4, 8} and max(intervals) > 1


def test_too_small_a_kept_bound_costs_a_rejection_and_is_evaluated_afresh(tab):
    pb, st = _problem(tab, "numba", rho_every=25)
    scheme = RKC2(pb)
    while st.t < 1e-4:
        scheme.step(st, 1e-4)
    good = pb.spectral_bound(st)
    st.rho, st.rho_age, st.rho_interval = good / 1e4, 0, 25   # a stale bound far too small
    st.h = 50.0 / st.rho                                     # and a step that relies on it
    total = st.V.sum()
    n_rej = st.n_rejected
    scheme.step(st, 1.0)
    assert st.n_rejected > n_rej
    assert st.rho == good and st.rho_interval == 1 and st.rho_age == 1
    assert np.all(st.V > 0) and abs(st.V.sum() - total) < 1e-12 * total


def test_kept_bound_and_controller_keep_the_observables(tab):
    """Against a run that evaluates the bound at every step: the observables agree within the
    integrator's own error (rtol 1e-4 each; 1e-3 leaves room for its accumulation)."""
    net = cubic_lattice(4)
    out = {}
    for every in (1, 25):
        p = TransportParams(theta_r=TR, theta_a=TA, rho_every=every)
        st = initial_state(net, tab, p, mean_volume=0.02, seed=4)
        out[every] = simulate(net, st, p, table=tab, t_end=0.05, output_times=np.geomspace(1e-6, 0.05, 12),
                              progress=False)
    for k in ("sigma_v2", "sigma_p2"):
        a, b = out[1].series[k], out[25].series[k]
        m = a > 1e-6 * a[0]
        assert np.max(np.abs(b[m] - a[m]) / a[m]) < 1e-3, k


def test_rho_every_is_checked():
    for bad in (0, 2.5, True):
        with pytest.raises(ConfigError, match="rho_every"):
            TransportParams(theta_r=TR, theta_a=TA, rho_every=bad)


def test_controller_memory_travels_with_the_state(tab):
    pb, st = _problem(tab, "numba")
    scheme = RKC2(pb)
    while st.t < 1e-4:
        scheme.step(st, 1e-4)
    d = st.to_dict()
    back = type(st).from_dict(d)
    for k in ("rho", "rho_age", "rho_interval", "err_old", "h_old"):
        assert getattr(back, k) == getattr(st, k) and getattr(st, k) != 0, k
    # a payload from before the controller had memory starts it afresh
    old = {k: v for k, v in d.items() if k not in ("rho", "rho_age", "rho_interval", "err_old", "h_old")}
    fresh = type(st).from_dict(old)
    assert (fresh.rho, fresh.rho_age, fresh.rho_interval, fresh.err_old, fresh.h_old) == (0.0, 0, 1, 0.0, 0.0)


def test_steps_never_exceed_h_max_even_to_land_on_an_output_time(tab):
    net = cubic_lattice(3)
    p = TransportParams(theta_r=TR, theta_a=TA, h_max=1e-4)
    st = initial_state(net, tab, p, mean_volume=0.02, seed=2)
    grid = np.arange(1, 11) * 1.1e-4          # each output 1.1 h_max after the last
    simulate(net, st, p, table=tab, t_end=grid[-1], output_times=grid, progress=False)
    assert st.n_steps >= 2 * (grid.size - 1)   # two steps per interval: 1.1 h_max was not taken
