"""Checkpoint files: exact round trip, atomic writes, the last good checkpoint survives NaN."""

import numpy as np
import pytest

from pendular.errors import ConfigError, DomainError
from pendular.io.checkpoint import load_checkpoint, save_checkpoint


def test_round_trip_is_bit_exact(tmp_path):
    rng = np.random.default_rng(1)
    arrays = {"V": rng.random(100), "mode": rng.integers(-1, 2, 100).astype(np.int8),
              "beta": rng.random(100).astype(np.float64)}
    meta = {"t": 0.1 + 0.2, "dt": 1e-7, "steps": 12, "config_toml": "[network]\nL = 3\n"}
    p = save_checkpoint(tmp_path / "c.npz", arrays, meta)
    ck = load_checkpoint(p)
    for k, a in arrays.items():
        assert ck.arrays[k].dtype == a.dtype
        np.testing.assert_array_equal(ck.arrays[k], a)
    assert ck.meta["t"] == meta["t"] and ck.meta["steps"] == 12
    assert ck.meta["config_toml"] == meta["config_toml"]


def test_nan_state_keeps_previous_checkpoint(tmp_path):
    p = tmp_path / "c.npz"
    save_checkpoint(p, {"V": np.ones(4)}, {"t": 1.0})
    with pytest.raises(DomainError, match="previous checkpoint is kept"):
        save_checkpoint(p, {"V": np.array([1.0, np.inf, 1.0, 1.0])}, {"t": 2.0})
    ck = load_checkpoint(p)
    assert ck.meta["t"] == 1.0 and np.all(ck.arrays["V"] == 1.0)
    assert [q.name for q in tmp_path.iterdir()] == ["c.npz"]  # no temp files left


def test_bad_files(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_checkpoint(tmp_path / "x.npz")
    (tmp_path / "junk.npz").write_bytes(b"junk")
    with pytest.raises(ConfigError, match="cannot be read"):
        load_checkpoint(tmp_path / "junk.npz")
    np.savez(tmp_path / "plain.npz", V=np.ones(2))
    with pytest.raises(ConfigError, match="not a pendular checkpoint"):
        load_checkpoint(tmp_path / "plain.npz")
    with pytest.raises(ConfigError, match="cannot be stored"):
        save_checkpoint(tmp_path / "m.npz", {"V": np.ones(2)}, {"t": float("nan")})
