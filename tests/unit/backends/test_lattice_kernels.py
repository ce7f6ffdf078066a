"""Implicit-lattice kernels and the vectorised fast-path kernels against the general kernels.

The lattice kernels (``numba_kernels.lattice_*``) compute both beads of a bridge
from its index; the general kernels read the explicit incidence of the same
lattice (``CubicLattice.explicit()``), which the bond-list tests in
test_backends.py check independently.
"""

import math

import numpy as np
import pytest

from pendular import hysteresis as hy
from pendular.backends import numba_kernels as k
from pendular.backends.numba_backend import NumbaBackend
from pendular.bridge import fastpath as fp
from pendular.bridge.tables import get_table
from pendular.network import cubic_lattice
from pendular.transport import TransportParams, initial_state, simulate

TR, TA = math.radians(7.0), math.radians(32.0)


@pytest.fixture(scope="module")
def tab():
    return get_table(progress=False)


@pytest.fixture(scope="module")
def ft(tab):
    return fp.build_fast_path(tab, TR, TA)


def _state(tab, L, seed):
    net = cubic_lattice(L)
    st = initial_state(net, tab, TransportParams(theta_r=TR, theta_a=TA), mean_volume=0.02, seed=seed)
    rng = np.random.default_rng(seed)
    D = st.V * rng.uniform(-0.3, 0.2, net.n_bridges)     # all three modes after a trial
    return net, st, D


@pytest.mark.parametrize("L", [3, 5])
def test_lattice_sums_and_flux_match_the_explicit_incidence(tab, L):
    net, st, _ = _state(tab, L, 1)
    ex = net.explicit()
    P = st.P
    S1, S2 = np.zeros(net.n_beads), np.zeros(net.n_beads)
    k.lattice_bead_sums(L, P, S1)
    k.bead_sums(ex.a_ptr, ex.b_ptr, ex.b_perm, P, S2)
    np.testing.assert_allclose(S1, S2, rtol=1e-14, atol=0)
    F1, F2 = np.zeros(net.n_bridges), np.zeros(net.n_bridges)
    assert k.lattice_rhs(L, 1.7, P, S1, F1) == (-1, k.FAIL_NONE)
    k.rhs(0, ex.bead_a, ex.bead_b, ex.bridges_per_bead, np.full(1, 1.7), P, S1, 0.0, 0.0, F2)
    np.testing.assert_allclose(F1, F2, rtol=1e-13, atol=1e-13 * np.abs(F2).max())


def test_fused_stage_trial_equals_stage_then_trial(tab, ft):
    L = 5
    net, st, D = _state(tab, L, 2)
    ex = net.explicit()
    Sig = np.zeros(net.n_beads)
    k.lattice_bead_sums(L, st.P, Sig)
    F0 = np.random.default_rng(3).normal(0.0, 1e-3, net.n_bridges)
    coef = (1.3, -0.4, 0.7, -0.2, 1e-9)   # h small enough for every volume to stay positive
    Pa, Da = st.P.copy(), np.zeros(net.n_bridges)
    bad = k.lattice_stage_trial(*fp.pressure_args(ft), tab, L, 1.0, st.V, st.beta, st.theta, TR, TA,
                                Pa, Sig, D, Da, F0, *coef)
    assert bad == (-1, k.FAIL_NONE)
    Pb, Db = st.P.copy(), np.zeros(net.n_bridges)
    k.stage(0, ex.bead_a, ex.bead_b, ex.bridges_per_bead, np.ones(1), Pb, Sig, 0.0, 0.0, D, Db, F0,
            *coef)
    k.trial_pressures_fast(*fp.pressure_args(ft), tab, st.V, Db, 1.0, np.zeros(1), np.ones(1),
                           st.beta, st.theta, TR, TA, Pb)
    np.testing.assert_allclose(Da, Db, rtol=1e-13, atol=1e-18)
    np.testing.assert_allclose(Pa, Pb, rtol=1e-12, atol=0)
    # and each pressure is the fast path's scalar return mapping (the vectorised twin)
    ref = np.array([fp.fast_trial(ft, v, b)[3] for v, b in zip(st.V + Da, st.beta)])
    np.testing.assert_allclose(Pa, ref, rtol=1e-12, atol=0)


def test_fused_stage_trial_reports_failures_like_the_general_path(tab, ft):
    L = 4
    net, st, D = _state(tab, L, 4)
    Sig = np.zeros(net.n_beads)
    k.lattice_bead_sums(L, st.P, Sig)
    F0 = np.zeros(net.n_bridges)
    for i, dv, code in ((37, -2.0 * st.V[37], k.FAIL_VOLUME), (101, np.nan, k.FAIL_NONFINITE),
                        (150, 5.0, k.FAIL_TABLE)):
        Dp = D.copy()
        Dp[i] = dv
        out = k.lattice_stage_trial(*fp.pressure_args(ft), tab, L, 1.0, st.V, st.beta, st.theta,
                                    TR, TA, st.P.copy(), Sig, Dp, np.zeros(net.n_bridges), F0,
                                    1.0, 0.0, 0.0, 0.0, 0.0)
        assert out == (i, code)


def test_vectorised_commit_and_stiffness_match_the_scalar_return_mapping(tab, ft):
    net, st, D = _state(tab, 6, 5)
    V, beta, theta, mode, P = st.V.copy(), st.beta.copy(), st.theta.copy(), st.mode.copy(), st.P.copy()
    V[7] = 0.999 ** 4 * 1.0 + 0.0   # close to V_max: its chunk takes the general path
    nbad = k.commit_fast(*fp.state_args(ft), tab, V, D, 1.0, net.S, net.xi, beta, theta, mode, TR,
                         TA, P)
    assert nbad == 0
    ref = np.array([fp.fast_trial(ft, v, b) for v, b in zip(st.V + D, st.beta)])
    fast = np.arange(net.n_bridges) // k._nchunks(net.n_bridges)[1] != 7 // k._nchunks(net.n_bridges)[1]
    assert np.array_equal(mode[fast], ref[fast, 0].astype(np.int8))
    np.testing.assert_allclose(beta[fast], ref[fast, 1], rtol=1e-14)
    np.testing.assert_allclose(theta[fast], ref[fast, 2], rtol=1e-14)
    np.testing.assert_allclose(P[fast], ref[fast, 3], rtol=1e-14)
    # a chunk with a volume the fast path cannot take is committed by the general path from the
    # old state (here it fails for that bridge, beyond V_max, and counts it)
    V2, b2, th2, m2, P2 = st.V.copy(), st.beta.copy(), st.theta.copy(), st.mode.copy(), st.P.copy()
    D2 = D.copy()
    D2[9] = 2.0
    assert k.commit_fast(*fp.state_args(ft), tab, V2, D2, 1.0, net.S, net.xi, b2, th2, m2, TR, TA,
                         P2) == 1
    size = k._nchunks(net.n_bridges)[1]
    lo = (9 // size) * size
    for i in (lo, lo + 1, 9 + 1):
        md, bb, tt, pp, stt = hy.trial_state(tab, st.V[i] + D[i], 0.0, 1.0, st.beta[i], st.theta[i],
                                             TR, TA)
        assert stt == 0 and (m2[i], b2[i], th2[i], P2[i]) == (md, bb, tt, pp)
    # the stiffness bound of the fast path against the general path's (table-error level apart)
    be_fast, be_gen = NumbaBackend(), NumbaBackend(fast_path=False)
    args = (0, tab, net, V, beta, theta, TR, TA, P, 1e-6)
    rf, bf, _ = be_fast.stiffness(*args, fast=ft)
    rg, bg, _ = be_gen.stiffness(*args)
    assert bf == bg == -1
    # the bound is the largest difference quotient of each path's own P(V); the fast path is
    # linear in u = V^(1/4), so the slope of its p_hat(u) is O(h_u) off the tricubic table's
    # (P = p_hat / sqrt(2V/pi): the dominant V^(-3/2) part of dP/dV is exact in both)
    assert abs(rf / rg - 1.0) < 1e-2


def test_fast_lattice_run_never_builds_the_incidence(tab):
    net = cubic_lattice(6)
    p = TransportParams(theta_r=TR, theta_a=TA)
    st = initial_state(net, tab, p, mean_volume=0.02, seed=3)
    r = simulate(net, st, p, table=tab, t_end=0.01, n_output=5, progress=False)
    assert net._explicit is None
    assert net.nbytes() < 100
    assert abs(r.stats["volume_drift"]) < 1e-13


def test_memory_per_bridge_of_a_lattice_run_is_within_64_bytes(tab):
    # the budget: state (V, beta, theta, P, mode) + network + RKC work arrays
    from pendular.transport.bench import _work_bytes

    net = cubic_lattice(20)
    st = initial_state(net, tab, TransportParams(theta_r=TR, theta_a=TA), mean_volume=0.02, seed=1)
    per = (st.nbytes() + net.nbytes() + _work_bytes(net, "rkc")) / net.n_bridges
    assert per <= 64.0, per


def test_first_steps_keep_gaining_bridges_advancing_on_the_fast_path(tab):
    # initial_state takes beta from the general table; the fast path's beta_a(V) differs by its
    # resampling error, which decides the mode of a bridge whose volume changed by 1e-13
    # unless simulate first puts sliding bridges on the fast path's branch (adopt)
    from pendular.transport.integrators import TransportProblem, get_integrator

    net = cubic_lattice(10)
    p = TransportParams(theta_r=TR, theta_a=TA)
    frac = {}
    for fast in (True, False):
        st = initial_state(net, tab, p, mean_volume=0.02, seed=1)
        pb = TransportProblem(net, tab, p, backend=NumbaBackend(fast_path=fast), atol=1e-9)
        pb.adopt(st)
        b0 = st.beta.copy()
        pb.adopt(st)
        assert np.array_equal(st.beta, b0)                        # idempotent
        get_integrator("rkc")(pb).step(st, 1e-6)
        frac[fast] = np.mean(st.mode == 1)
    assert 0.2 < frac[False] < 0.5
    assert abs(frac[True] - frac[False]) < 2e-3
