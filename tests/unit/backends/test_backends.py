"""Backends: bead-sum fluxes against the explicit bond list; NumPy and numba agree kernel by kernel."""

import math

import numpy as np
import pytest

from pendular.backends import get_backend
from pendular.backends.numpy_backend import NumpyBackend
from pendular.backends.testing import synthetic_P, synthetic_beta, synthetic_table
from pendular.errors import ConfigError
from pendular.network import cubic_lattice, from_packing

TR, TA = math.radians(7.0), math.radians(32.0)


@pytest.fixture(scope="module")
def tab():
    return synthetic_table()


@pytest.fixture(scope="module")
def packing():
    rng = np.random.default_rng(11)
    box = np.array([10.0, 10.0, 8.0])
    X = rng.random((220, 3)) * box
    R = rng.uniform(0.8, 1.0, 220)
    C = rng.uniform(0.5, 2.0, 220)
    return from_packing(X, R, box, periodic=(True, True, False), cutoff=0.3, conductance=C)


NETS = ["lattice", "packing"]


def _net(name, packing):
    return cubic_lattice(4, conductance=1.0) if name == "lattice" else packing


@pytest.mark.parametrize("backend", ["numpy", "numba"])
@pytest.mark.parametrize("which", NETS)
def test_bead_sum_flux_equals_bond_list_flux(backend, which, packing):
    net = _net(which, packing)
    be = get_backend(backend)
    P = -np.random.default_rng(1).uniform(5, 50, net.n_bridges)
    Sig = np.zeros(net.n_beads)
    F = np.zeros(net.n_bridges)
    be.bead_sums(net, P, Sig)
    bad, _ = be.rhs(0, net, P, Sig, 0.0, 0.0, F)
    ref = NumpyBackend().rhs_bonds(net, P)
    assert bad == -1
    np.testing.assert_allclose(F, ref, rtol=1e-12, atol=1e-12 * np.abs(P).max())
    assert abs(F.sum()) < 1e-12 * np.abs(F).sum()      # conservation of the flux


@pytest.mark.parametrize("backend", ["numpy", "numba"])
def test_meanfield_flux(backend):
    net = cubic_lattice(3)
    be = get_backend(backend)
    P = -np.linspace(1, 9, net.n_bridges)
    F = np.zeros(net.n_bridges)
    be.rhs(1, net, P, np.zeros(1), P.mean(), 10.0, F)
    np.testing.assert_allclose(F, 10.0 * (P.mean() - P), rtol=1e-13, atol=1e-12)


def _state(tab, net, seed=2):
    rng = np.random.default_rng(seed)
    V = rng.exponential(0.02, net.n_bridges) + 1e-6
    theta = rng.uniform(TR, TA, net.n_bridges)
    beta = synthetic_beta(V, theta)
    return V, beta, theta


def test_synthetic_table_through_real_kernels_matches_closed_form(tab):
    net = cubic_lattice(3)
    V, beta, theta = _state(tab, net)
    P = np.zeros(net.n_bridges)
    bad, _ = get_backend("numba").trial_pressures(tab, net, V, np.zeros_like(V), 0.0, beta, theta, TR, TA, P)
    assert bad == -1
    # committed pinned states at their own volume: P = sliding P at their theta
    np.testing.assert_allclose(P, synthetic_P(V, theta), rtol=1e-6)  # cos(theta) interpolation


@pytest.mark.parametrize("which", NETS)
def test_numpy_and_numba_kernels_agree(tab, which, packing):
    net = _net(which, packing)
    if which == "packing":  # S > 0 would need a real table; use the same bridges touching
        from pendular.network import make_network
        net = make_network(net.bead_a, net.bead_b, net.n_beads, S=0.0, xi=net.xi,
                           conductance=net.conductance)
    npb, nbb = get_backend("numpy"), get_backend("numba")
    V, beta, theta = _state(tab, net)
    rng = np.random.default_rng(5)
    D = V * rng.uniform(-0.5, 0.5, net.n_bridges)   # V + 0.5 D stays > 0
    out = {}
    for be in (npb, nbb):
        P = np.zeros(net.n_bridges)
        r1 = be.trial_pressures(tab, net, V, D, 0.5, beta, theta, TR, TA, P)
        Sig = np.zeros(net.n_beads)
        be.bead_sums(net, P, Sig)
        F0 = rng.__class__(np.random.PCG64(9)).normal(0, 1, net.n_bridges)
        Dp, Dc = D.copy(), 0.5 * D
        r2 = be.stage(0, net, P, Sig, 0.0, 0.0, Dp, Dc, F0, 1.3, -0.4, 0.7, -0.2, 1e-4)
        k = be.stiffness(0, tab, net, V, beta, theta, TR, TA, synthetic_P(V, theta), 1e-6)
        e = be.rkc_error_sq(V, D, F0, Dc, 1e-3, 1e-9, 1e-4)
        V2, b2, t2, m2, P2 = V.copy(), beta.copy(), theta.copy(), np.zeros(net.n_bridges, np.int8), P.copy()
        nb = be.commit(tab, net, V2, D, 0.5, b2, t2, m2, TR, TA, P2)
        out[be.name] = dict(r1=r1, P=P, Sig=Sig, r2=r2, Dc=Dc, k=k, e=e, V2=V2, b2=b2, t2=t2, m2=m2, P2=P2, nb=nb)
    a, b = out["numpy"], out["numba"]
    assert a["r1"] == b["r1"] == (-1, 0)
    assert a["r2"] == b["r2"] == (-1, 0)
    for key in ("P", "Sig", "Dc", "V2", "b2", "t2", "P2"):
        np.testing.assert_allclose(a[key], b[key], rtol=1e-12, atol=1e-14, err_msg=key)
    assert np.array_equal(a["m2"], b["m2"])
    # the NumPy trial is an independent inversion (bisection, not the kernels' Newton): P agrees to
    # ~1e-14 here, and the stiffness, a difference quotient with step 1e-6 V, to that over 1e-6
    assert a["k"][0] == pytest.approx(b["k"][0], rel=1e-8)
    assert a["e"] == pytest.approx(b["e"], rel=1e-12)
    assert a["nb"] == b["nb"] == 0
    # the trial moved some bridges off the pinned branch: all three modes are exercised
    assert set(np.unique(b["m2"]).tolist()) == {-1, 0, 1}
    assert np.all((b["t2"] >= TR) & (b["t2"] <= TA))


def test_stiffness_bound_is_the_analytic_slope(tab):
    """Advancing bridges: the bound is w = C_a n_a + C_b n_b = 12 times the (steeper) pinned slope below V."""
    net = cubic_lattice(3)
    V0 = 0.02
    V = np.full(net.n_bridges, V0)
    theta = np.full(net.n_bridges, TA)
    beta = synthetic_beta(V, theta)
    be = get_backend("numba")
    P0 = np.zeros_like(V)
    be.trial_pressures(tab, net, V, V, 0.0, beta, theta, TR, TA, P0)
    k, bad, _ = be.stiffness(0, tab, net, V, beta, theta, TR, TA, P0, 1e-6)
    # pinned branch of the synthetic table: theta(V) = (C0 - (k V^-1/4 - 1) V^-1/4)/C1,
    # k = beta (pi/2)^1/4, and P = -cos(theta(V)) sqrt(2 pi/V)
    from pendular.backends.testing import C1
    kk = beta[0] * (np.pi / 2) ** 0.25
    dth = (0.5 * kk * V0 ** -1.5 - 0.25 * V0 ** -1.25) / C1
    slope_pinned = np.sin(TA) * dth * np.sqrt(2 * np.pi / V0) + np.cos(TA) * np.sqrt(2 * np.pi) / 2 * V0 ** -1.5
    slope_sliding = np.cos(TA) * np.sqrt(2 * np.pi) / 2 * V0 ** -1.5
    assert bad == -1
    assert slope_pinned > 1.5 * slope_sliding
    assert k == pytest.approx(12 * slope_pinned, rel=1e-4)


def test_failures_are_reported_with_the_bridge_index(tab):
    net = cubic_lattice(3)
    V, beta, theta = _state(tab, net)
    D = np.zeros_like(V)
    D[17] = -2 * V[17]
    for be in (get_backend("numpy"), get_backend("numba")):
        P = np.zeros_like(V)
        assert be.trial_pressures(tab, net, V, D, 1.0, beta, theta, TR, TA, P) == (17, 1)
        D2 = np.zeros_like(V)
        D2[5] = np.nan
        assert be.trial_pressures(tab, net, V, D2, 1.0, beta, theta, TR, TA, P) == (5, 3)
        V3 = V.copy()
        V3[9] = 10.0   # above the table's V_max
        assert be.trial_pressures(tab, net, V3, D * 0, 1.0, beta, theta, TR, TA, P)[0] == 9


def test_the_first_failing_bridge_is_reported_whatever_its_failure(tab):
    """Failures are checked per bridge (non-finite volume, volume <= 0, table, non-finite P), the first bridge wins."""
    net = cubic_lattice(3)
    V, beta, theta = _state(tab, net)
    V[4] = 10.0                    # above the table's V_max: FAIL_TABLE at bridge 4
    D = np.zeros_like(V)
    D[11] = np.inf                 # and a non-finite volume after it
    D[15] = -2 * V[15]
    for be in (get_backend("numpy"), get_backend("numba")):
        P = np.zeros_like(V)
        assert be.trial_pressures(tab, net, V, D, 1.0, beta, theta, TR, TA, P) == (4, 2), be.name
        D2 = D.copy()
        D2[2] = np.inf
        assert be.trial_pressures(tab, net, V, D2, 1.0, beta, theta, TR, TA, P) == (2, 3), be.name


def test_unknown_backend():
    with pytest.raises(ConfigError, match="backend"):
        get_backend("cuda-someday")


def test_bracketed_trial_equals_the_reference_return_mapping():
    """The numba backend's bracketed trial gives the state of pendular.hysteresis.trial_state
    (real table; touching and separated beads, unequal radii, all three outcomes)."""
    import numba

    from pendular.backends.numba_kernels import trial_state as fast
    from pendular.bridge.tables import get_table, sliding_lookup
    from pendular.hysteresis import trial_state as ref

    tab = get_table(progress=False)

    @numba.njit
    def both(tab, V, S, xi, beta, theta, f, out):
        for i in range(V.size):
            a = fast(tab, V[i] * f[i], S[i], xi[i], beta[i], theta[i], TR, TA)
            b = ref(tab, V[i] * f[i], S[i], xi[i], beta[i], theta[i], TR, TA)
            out[i, 0], out[i, 1], out[i, 2], out[i, 3], out[i, 4] = a
            out[i, 5], out[i, 6], out[i, 7], out[i, 8], out[i, 9] = b

    rng = np.random.default_rng(12)
    n = 3000
    V = np.exp(rng.uniform(np.log(1e-8), np.log(0.2), n))
    S = np.where(rng.random(n) < 0.5, 0.0, 0.05 * V ** (1 / 3))
    xi = rng.uniform(0.8, 1.0, n)
    theta = rng.uniform(TR, TA, n)
    beta = np.array([sliding_lookup(tab, v / x ** 3, s / x, t)[1] for v, s, x, t in zip(V, S, xi, theta)])
    f = np.exp(rng.normal(0.0, 0.1, n))
    out = np.zeros((n, 10))
    both(tab, V, S, xi, beta, theta, f, out)
    ok = (out[:, 4] == 0) & (out[:, 9] == 0)
    assert ok.mean() > 0.99
    o = out[ok]
    assert set(np.unique(o[:, 0]).tolist()) == {-1.0, 0.0, 1.0}
    np.testing.assert_array_equal(o[:, 0], o[:, 5])
    np.testing.assert_allclose(o[:, 1:4], o[:, 6:9], rtol=1e-11, atol=1e-12)


@pytest.fixture(scope="module")
def real_tab():
    from pendular.bridge.tables import get_table

    return get_table(progress=False)


def _separated(which, packing, real_tab, seed):
    """An explicit network of the topology ``which`` with gaps 0 < S < S*/2 and 0.7 <= xi <= 1, and a state on it.

    Contact angles up to 40 deg, volumes 1e-5 .. 0.05: outside the table's exact band,
    so both backends interpolate (the band is compared in tests/unit/bridge)."""
    from pendular.bridge.tables import rupture_lookup_np, sliding_lookup_np
    from pendular.network import make_network

    base = cubic_lattice(3) if which == "lattice" else packing
    n = base.n_bridges
    rng = np.random.default_rng(seed)
    xi = rng.uniform(0.7, 1.0, n)
    V = np.exp(rng.uniform(np.log(1e-5), np.log(0.05), n))
    theta = rng.uniform(TR, TA, n)
    sstar, st = rupture_lookup_np(real_tab, V / xi ** 3, theta)   # unit spheres: S* scales with xi
    assert np.all(st == 0)
    S = xi * sstar * rng.uniform(0.02, 0.5, n)
    S[::7] = 0.0                                                   # some touching bridges too
    net = make_network(base.bead_a, base.bead_b, base.n_beads, S=S, xi=xi, conductance=base.conductance)
    _, beta, st = sliding_lookup_np(real_tab, V / xi ** 3, S / xi, theta)
    assert np.all(st == 0)
    return net, V, beta, theta, rng


@pytest.mark.parametrize("which", NETS)
def test_numpy_and_numba_agree_on_separated_unequal_bridges(real_tab, which, packing):
    """Real table, S > 0 and xi != 1: the pure NumPy trial (bisection on the NumPy twins) against the kernels.

    Tolerances are the twins' accuracy: the kernels' Newton stops within 1e-13 rad, the
    twin's bisection at round-off, so pinned theta and P agree to ~1e-13 (measured: at
    most 1.2e-13 in P, 1e-13 rad, over three seeds each); the stiffness is a difference
    quotient with step 1e-6 V, so its agreement is that over 1e-6 (measured 1e-9)."""
    net, V, beta, theta, rng = _separated(which, packing, real_tab, seed=21)
    n = net.n_bridges
    D = V * rng.uniform(-0.3, 0.3, n)
    out = {}
    for be in (get_backend("numpy"), get_backend("numba")):
        P = np.zeros(n)
        r1 = be.trial_pressures(real_tab, net, V, D, 1.0, beta, theta, TR, TA, P)
        P0 = np.zeros(n)
        r0 = be.trial_pressures(real_tab, net, V, D, 0.0, beta, theta, TR, TA, P0)
        k = be.stiffness(0, real_tab, net, V, beta, theta, TR, TA, P0, 1e-6)
        V2, b2, t2, m2, P2 = V.copy(), beta.copy(), theta.copy(), np.zeros(n, np.int8), np.zeros(n)
        nb = be.commit(real_tab, net, V2, D, 1.0, b2, t2, m2, TR, TA, P2)
        out[be.name] = dict(r1=r1, r0=r0, P=P, P0=P0, k=k, V2=V2, b2=b2, t2=t2, m2=m2, P2=P2, nb=nb)
    a, b = out["numpy"], out["numba"]
    assert a["r1"] == b["r1"] == (-1, 0) and a["r0"] == b["r0"] == (-1, 0)
    assert a["nb"] == b["nb"] == 0
    assert np.array_equal(a["m2"], b["m2"])
    assert set(np.unique(b["m2"]).tolist()) == {-1, 0, 1}
    np.testing.assert_array_equal(a["V2"], b["V2"])
    for key in ("P", "P0", "P2", "b2"):
        np.testing.assert_allclose(a[key], b[key], rtol=1e-12, atol=0, err_msg=key)
    np.testing.assert_allclose(a["t2"], b["t2"], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(a["P2"], a["P"])   # commit gives the trial's pressures
    assert a["k"][1:] == b["k"][1:] == (-1, 0)
    assert a["k"][0] == pytest.approx(b["k"][0], rel=1e-8)


def test_numpy_backend_calls_no_numba_kernel():
    """A trial, commit and stiffness on the NumPy backend (S = 0, synthetic table) compile or load no numba kernel."""
    import subprocess
    import sys

    code = """
import sys, math
import numpy as np
from pendular.backends import get_backend
from pendular.backends.testing import synthetic_beta, synthetic_table
from pendular.network import cubic_lattice
net = cubic_lattice(3)
tab = synthetic_table()
rng = np.random.default_rng(2)
V = rng.exponential(0.02, net.n_bridges) + 1e-6
theta = rng.uniform(0.1, 0.5, net.n_bridges)
beta = synthetic_beta(V, theta)
be = get_backend("numpy")
P = np.zeros_like(V)
assert be.trial_pressures(tab, net, V, V, 0.1, beta, theta, 0.1, 0.5, P) == (-1, 0)
assert be.stiffness(0, tab, net, V, beta, theta, 0.1, 0.5, P, 1e-6)[1] == -1
assert be.commit(tab, net, V, V, 0.1, beta, theta, np.zeros(V.size, np.int8), 0.1, 0.5, P) == 0
from numba.core.registry import CPUDispatcher
used = [f"{m}.{k}" for m, mod in list(sys.modules.items()) if m.startswith("pendular")
        for k, v in vars(mod).items() if isinstance(v, CPUDispatcher) and v.signatures]
print(used)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
