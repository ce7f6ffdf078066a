"""The recorder's one-pass numba kernel against its NumPy twin: the same labels, counts and class means, bit for bit."""

import numpy as np
import pytest

from pendular.simulation.recorder import Recorder


class _St:
    def __init__(self, t, V, P, theta, mode):
        self.t, self.V, self.P, self.theta, self.mode = t, V, P, theta, mode


def _pair(n0, seed):
    rng = np.random.default_rng(seed)
    V0 = rng.exponential(0.02, n0) + 1e-6
    kw = dict(pdf_times=[], n_volume_bins=8, n_initial_bins=5, theta_classes=(0.5, 0.15),
              tolerances=(1e-7, 1e-4))
    return rng, V0, Recorder(V0, None, float(V0.sum()), **kw), Recorder(V0, None, float(V0.sum()), **kw)


@pytest.mark.parametrize("partial", [False, True])
def test_record_pass_matches_numpy_twin(partial):
    n0 = 5000
    rng, V0, a, b = _pair(n0, 3)
    V = V0.copy()
    for k in range(6):
        # some bridges move a lot, some by less than the label resolution, some not at all
        dV = rng.normal(0, 1e-3, n0) * (rng.random(n0) < 0.3) + rng.normal(0, 1e-9, n0)
        V = np.abs(V + dV) + 1e-7
        theta = rng.uniform(0.05, 0.6, n0)
        theta[::97] = np.nan
        mode = rng.integers(-1, 2, n0).astype(np.int8)
        if partial and k > 0:
            ids = np.sort(rng.choice(n0, n0 - 400, replace=False))
            st = _St(0.1 * k, V[ids], V[ids], theta[ids], mode[ids])
            pos = ids
        else:
            st = _St(0.1 * k, V, V, theta, mode)
            pos = slice(None)
        la, ha, ra, ba = a._record_pass(st, pos)
        lb, hb, rb, bb = b._record_pass_np(st, pos)
        assert (ha, ra) == (hb, rb)
        np.testing.assert_array_equal(la, lb)
        np.testing.assert_array_equal(ba, bb)     # NaN in the same places, the same bits elsewhere
        np.testing.assert_array_equal(a.kept_mode, b.kept_mode)
        np.testing.assert_array_equal(a.V_ref, b.V_ref)
    assert (a.kept_mode != 0).any() and (a.kept_mode != 1).any()


def test_record_pass_cache_not_in_checkpoint():
    _, V0, a, _ = _pair(100, 1)
    st = _St(0.0, V0, V0, np.full(100, 0.3), np.zeros(100, np.int8))
    a.record(st, None, 0.0)
    a.record(st, None, 0.0)
    assert not any(k.startswith("_") for k in a.to_dict())
    r = Recorder.from_dict(a.to_dict())
    r.record(st, None, 0.0)
    assert len(r.t) == 3
