"""The exponential fit of set-up A's initial volumes, on samples of known distributions."""

import numpy as np
import pytest

from pendular.analysis.setup_a import fit_exponential
from pendular.errors import DomainError


def test_exponential_sample_is_accepted():
    V = np.random.default_rng(1).exponential(0.03, 4000)
    f = fit_exponential(V)
    assert f.mean == pytest.approx(V.mean())
    assert f.cv == pytest.approx(1.0, abs=0.05)
    assert f.gamma_shape == pytest.approx(1.0, abs=0.05)
    assert f.ks_p > 0.01 and f.ks_D < 0.03


def test_non_exponential_samples_are_rejected():
    rng = np.random.default_rng(2)
    narrow = rng.uniform(0.02, 0.04, 4000)         # a poorly mixed bed keeps near-equal volumes
    f = fit_exponential(narrow)
    assert f.ks_p < 1e-6 and f.gamma_shape > 5 and f.loglik_ratio > 100
    broad = rng.gamma(0.4, 0.05, 4000)            # an excess of tiny bridges
    g = fit_exponential(broad)
    assert g.gamma_shape == pytest.approx(0.4, rel=0.1) and g.cv > 1.3


def test_bad_volumes():
    with pytest.raises(DomainError):
        fit_exponential([0.1, -1.0])
