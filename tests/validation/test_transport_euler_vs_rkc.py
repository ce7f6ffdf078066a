"""Set-up B on the real bridge table: the fast scheme (RKC2) reproduces forward Euler.

Forward Euler at its stable step carries an O(h) error of its own (about 1% in
sigma_p^2 at cfl = 0.1 here), so the reference is its Richardson extrapolation
2 E(h) - E(2h) (cfl 0.2 and 0.1). Criterion of issue 3: relative difference below
1% wherever sigma_v^2, sigma_p^2 exceed 1e-6 of their initial value.
"""

import math

import numpy as np
import pytest

from pendular.network import cubic_lattice
from pendular.transport import TransportParams, initial_state, simulate

TR, TA = math.radians(7.0), math.radians(32.0)


@pytest.fixture(scope="module")
def table():
    from pendular.bridge.tables import get_table
    return get_table(progress=False)


@pytest.fixture(scope="module")
def runs(table):
    net = cubic_lattice(3)
    grid = np.geomspace(1e-6, 0.1, 11)
    out = {}
    for key, name, kw in (("E1", "euler", dict(cfl=0.2)), ("E2", "euler", dict(cfl=0.1)),
                          ("K", "rkc", dict(rtol=1e-6))):
        p = TransportParams(theta_r=TR, theta_a=TA, **kw)
        st = initial_state(net, table, p, mean_volume=0.02, seed=3)
        out[key] = simulate(net, st, p, table=table, integrator=name, t_end=0.1, output_times=grid,
                            progress=False)
    return out


@pytest.mark.parametrize("key", ["sigma_v2", "sigma_p2"])
def test_rkc_matches_extrapolated_euler(runs, key):
    e1, e2, k = (runs[n].series[key] for n in ("E1", "E2", "K"))
    ref = 2 * e2 - e1
    m = ref > 1e-6 * ref[0]
    assert m.sum() >= 8
    rel = np.abs(k[m] - ref[m]) / ref[m]
    assert rel.max() < 0.01, rel
    # and Euler converges towards RKC as its step halves
    late = m & (np.arange(m.size) >= m.size // 2)
    assert np.all(np.abs(k - e2)[late] <= np.abs(k - e1)[late])


def test_hysteresis_physics_on_the_real_table(runs):
    r = runs["K"]
    st = r.state
    assert np.all(np.abs(r.series["volume_drift"]) < 1e-13)
    assert np.all((st.theta >= TR) & (st.theta <= TA))
    # pinning keeps a finite volume spread while pressures equalise (the paper's main result)
    sv, sp = r.series["sigma_v2"], r.series["sigma_p2"]
    assert sv[-1] > 0.05 * sv[0]
    assert sp[-1] < 1e-3 * sp[0]
    assert r.series["fraction_pinned"][-1] > 0.3
