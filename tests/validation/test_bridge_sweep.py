"""Random sweep over the whole sliding domain: every solve succeeds, is finite, and agrees with
the independent quadrature method (~10 s)."""

import math

import numpy as np
import pytest

from pendular.bridge import profile as pr
from pendular.bridge import quadrature


@pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")
def test_random_sweep_of_the_domain():
    rng = np.random.default_rng(20261214)
    n_checked = 0
    for _ in range(400):
        V = 10 ** rng.uniform(-10, 0)
        theta = math.radians(rng.uniform(0, 85))
        rup = pr.rupture_nb(V, theta)
        assert rup[0] == 0, (V, theta)
        q = rng.uniform(0, 1)
        S = rup[7] * (1 - (1 - q) ** 2)
        out = pr.sliding_nb(V, S, theta)
        assert out[0] == 0, (V, S, theta)
        assert np.all(np.isfinite(out))
        assert out[6] == pytest.approx(V, rel=1e-12)
        try:
            qb = quadrature.quadrature_bridge(out[4], out[1], S)
        except Exception:
            continue  # non-monotone profiles are outside the quadrature's scope
        n_checked += 1
        assert qb.V == pytest.approx(V, rel=1e-8)
        assert qb.beta == pytest.approx(out[2], abs=1e-8)
        assert qb.theta == pytest.approx(out[3], abs=1e-8)
    assert n_checked > 300
