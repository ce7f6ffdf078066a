"""Checkpoint files: exact round trip of nested payloads, atomic writes, last good checkpoint kept."""

import numpy as np
import pytest

from pendular.errors import ConfigError, DomainError
from pendular.io.checkpoint import load_checkpoint, save_checkpoint


def _payload():
    rng = np.random.default_rng(1)
    return {
        "state": {"V": rng.random(100), "mode": rng.integers(-1, 2, 100).astype(np.int8),
                  "t": 0.1 + 0.2, "h": 1e-7, "n_steps": 12},
        "recorder": {"t": [0.0, 1e-6], "rows": [{"sigma_v2": 1.5}, {"sigma_v2": 1.25}],
                     "theta_mean": [np.array([0.1, np.nan])], "edges": np.geomspace(1e-3, 1, 5),
                     "pair": (1, "x")},
        "integrator": "rkc", "atol": None, "t_end": float("inf"),
    }


def test_round_trip_is_bit_exact(tmp_path):
    data = _payload()
    p = save_checkpoint(tmp_path / "c.npz", data, {"config_toml": "[network]\nL = 3\n"})
    ck = load_checkpoint(p)
    st = ck.data["state"]
    assert st["V"].dtype == np.float64 and st["mode"].dtype == np.int8
    np.testing.assert_array_equal(st["V"], data["state"]["V"])
    np.testing.assert_array_equal(st["mode"], data["state"]["mode"])
    assert st["t"] == 0.1 + 0.2 and st["h"] == 1e-7 and st["n_steps"] == 12
    rec = ck.data["recorder"]
    assert rec["rows"][1]["sigma_v2"] == 1.25 and rec["t"] == [0.0, 1e-6] and rec["pair"] == (1, "x")
    np.testing.assert_array_equal(rec["theta_mean"][0], [0.1, np.nan])  # NaN outside 'state' is data
    np.testing.assert_array_equal(rec["edges"], data["recorder"]["edges"])
    assert ck.data["atol"] is None and ck.data["t_end"] == float("inf")
    assert ck.meta["config_toml"] == "[network]\nL = 3\n"


def test_nan_state_keeps_previous_checkpoint(tmp_path):
    p = tmp_path / "c.npz"
    save_checkpoint(p, {"state": {"V": np.ones(4), "t": 1.0}})
    with pytest.raises(DomainError, match="state/V.*previous checkpoint is kept"):
        save_checkpoint(p, {"state": {"V": np.array([1.0, np.inf, 1.0, 1.0]), "t": 2.0}})
    with pytest.raises(DomainError, match="state/t"):
        save_checkpoint(p, {"state": {"V": np.ones(4), "t": float("nan")}})
    ck = load_checkpoint(p)
    assert ck.data["state"]["t"] == 1.0 and np.all(ck.data["state"]["V"] == 1.0)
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
    with pytest.raises(ConfigError, match="unsupported type"):
        save_checkpoint(tmp_path / "m.npz", {"state": {"V": np.ones(2)}, "f": object()})
    with pytest.raises(ConfigError, match="must be a string"):
        save_checkpoint(tmp_path / "m.npz", {"__x": 1})
