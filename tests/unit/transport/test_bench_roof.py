"""``pendular bench``: the memory-roof probe timed in the same rounds as the stage (ratio_to_roof)."""

import math

import numpy as np
import pytest

from pendular.bridge.tables import get_table
from pendular.transport._roof import roof_step, roof_step_np
from pendular.transport.bench import bench


def _arrays(L, seed):
    rng = np.random.Generator(np.random.PCG64(seed))
    V = rng.exponential(0.02, (L, L, L, 3)) + 1e-3
    return V, np.empty_like(V), np.empty((L, L, L))


@pytest.mark.parametrize("L", [3, 5])
def test_roof_probe_matches_its_numpy_twin_and_conserves_volume(L):
    V, P, B = _arrays(L, 3)
    V2, P2, B2 = V.copy(), P.copy(), B.copy()
    tot = V.sum()
    dt = 1e-4
    for _ in range(3):
        roof_step(V, P, B, L, dt)
        roof_step_np(V2, P2, B2, L, dt)
    # fastmath may reassociate the six-term bead sums: agreement to round-off, not bit for bit
    np.testing.assert_allclose(P, P2, rtol=1e-13)
    np.testing.assert_allclose(B, B2, rtol=1e-12)
    np.testing.assert_allclose(V, V2, rtol=1e-12, atol=1e-15)
    # every flux is a difference of bead sums that cancels over the periodic lattice
    assert abs(V.sum() - tot) <= 1e-12 * tot
    assert np.any(V != _arrays(L, 3)[0])      # the update did move the volumes


def test_bench_reports_the_roof_of_the_same_rounds():
    tab = get_table(progress=False)
    r = bench(4, repeats=3, table=tab, threads=1)
    assert r["roof_bridge_steps_per_s"] > 0 and np.isfinite(r["roof_bridge_steps_per_s"])
    # ratio of the medians: stage throughput over the probe's
    assert math.isclose(r["ratio_to_roof"], r["bridge_steps_per_s"] / r["roof_bridge_steps_per_s"],
                        rel_tol=1e-12)
    off = bench(4, repeats=1, table=tab, threads=1, roof=False)
    assert "ratio_to_roof" not in off and "roof_bridge_steps_per_s" not in off
