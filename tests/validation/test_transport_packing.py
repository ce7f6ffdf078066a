"""Network transport on a polydisperse packing (set-up A geometry) with the real table:
gaps S > 0 and Derjaguin factors xi != 1 go through the lookups; conservation, bounds,
and the numba engine against the NumPy reference backend over a whole run."""

import math

import numpy as np
import pytest

from pendular.network import from_packing
from pendular.transport import TransportParams, initial_state, simulate

TR, TA = math.radians(7.0), math.radians(25.0)


@pytest.fixture(scope="module")
def setup():
    from pendular.bridge.tables import get_table

    rng = np.random.default_rng(21)
    box = np.array([7.0, 7.0, 6.0])
    X = rng.random((90, 3)) * box
    R = rng.uniform(0.8, 1.0, 90)
    net = from_packing(X, R, box, periodic=(True, True, False), cutoff=0.05)
    V0 = rng.uniform(0.01, 0.03, net.n_bridges)
    return get_table(progress=False), net, V0


def test_packing_has_gaps_and_unequal_radii(setup):
    _, net, _ = setup
    assert net.n_bridges > 20
    assert np.any(net.S > 0) and np.any(net.xi < 1.0)


def test_packing_run_numba_equals_numpy_reference(setup):
    """The numba general law equals the NumPy reference to round-off; the numba default (touching
    bridges on the resampled S = 0 law under Derjaguin scaling) stays within the fast law's accuracy."""
    from pendular.backends.numba_backend import NumbaBackend

    tab, net, V0 = setup
    p = TransportParams(theta_r=TR, theta_a=TA, rtol=1e-6)
    out = {}
    for name, be in (("general", NumbaBackend(fast_path=False)), ("fast", "numba"), ("numpy", "numpy")):
        st = initial_state(net, tab, p, volumes=V0, backend="numpy" if name == "numpy" else "numba")
        out[name] = simulate(net, st, p, table=tab, t_end=2e-3, n_output=6, progress=False, backend=be)
    a, b, f = out["general"], out["numpy"], out["fast"]
    for r in (a, f):
        assert np.all(np.abs(r.series["volume_drift"]) < 1e-13)
        assert np.all((r.state.theta >= TR) & (r.state.theta <= TA))
        assert r.series["sigma_p2"][-1] < 0.5 * r.series["sigma_p2"][0]
    np.testing.assert_allclose(a.state.V, b.state.V, rtol=1e-9)
    np.testing.assert_array_equal(a.state.mode, b.state.mode)
    # the fast law's P is within tab.err_P0_max (relative) of the table's: volumes move by far less
    np.testing.assert_allclose(f.state.V, b.state.V, rtol=1e-5)
