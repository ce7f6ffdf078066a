"""Property tests: whatever a checkpoint file holds, loading and validating it gives a payload or one ConfigError.

Three layers of garbage: raw bytes (with and without the zip magic), random
byte flips and cuts of a real checkpoint, and well-formed files whose JSON
metadata and arrays are random structures. validate_payload also meets random
Python structures directly. Any exception other than ConfigError fails.
"""

from __future__ import annotations

import json
import os
import tempfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pendular.errors import ConfigError
from pendular.io.checkpoint import load_checkpoint, save_checkpoint, validate_payload

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.fixture(scope="module")
def workdir():
    with tempfile.TemporaryDirectory() as d:
        yield d


def _load_and_validate(path):
    """The contract: a Checkpoint whose payload validates, or exactly one ConfigError line."""
    try:
        ck = load_checkpoint(path)
    except ConfigError as exc:
        assert "\n" not in str(exc) and "allow_pickle" not in str(exc)
        return "rejected"
    try:
        validate_payload(ck.data)
    except ConfigError as exc:
        assert "\n" not in str(exc)
        return "invalid payload"
    return "valid"


@SETTINGS
@given(data=st.binary(max_size=600), magic=st.sampled_from([b"", b"PK\x03\x04", b"PK\x05\x06", b"\x93NUMPY"]))
def test_random_bytes(workdir, data, magic):
    p = os.path.join(workdir, "bytes.npz")
    with open(p, "wb") as fh:
        fh.write(magic + data)
    assert _load_and_validate(p) == "rejected"


def _ref_path(workdir):
    _reference(workdir)
    return os.path.join(workdir, "ref.npz")


def _reference(workdir):
    p = os.path.join(workdir, "ref.npz")
    if not os.path.exists(p):
        n = 4
        save_checkpoint(p, {"state": {"V": np.full(n, 0.01), "beta": np.full(n, 0.3), "theta": np.full(n, 0.2),
                                      "mode": np.zeros(n, np.int8), "P": np.full(n, -20.0), "t": 0.5, "h": 0.0,
                                      "n_steps": 3},
                            "recorder": {"t": [0.0, 0.5]}, "grid": np.linspace(0, 1, 3), "t_end": 1.0},
                        {"config_toml": "[network]\nL = 3\n"})
    with open(p, "rb") as fh:
        return fh.read()


@SETTINGS
@given(edits=st.lists(st.tuples(st.floats(0, 1, exclude_max=True), st.integers(1, 255)), min_size=1, max_size=6),
       cut=st.one_of(st.none(), st.floats(0, 1)))
def test_flipped_and_cut_checkpoint(workdir, edits, cut):
    ref = bytearray(_reference(workdir))
    for where, xor in edits:
        ref[int(where * len(ref))] ^= xor
    if cut is not None:
        ref = ref[: int(cut * len(ref))]
    p = os.path.join(workdir, "flipped.npz")
    with open(p, "wb") as fh:
        fh.write(bytes(ref))
    assert _load_and_validate(p) in ("rejected", "invalid payload", "valid")


# JSON values, and the tagged forms the checkpoint skeleton uses, nested
_leaf = st.one_of(st.none(), st.booleans(), st.integers(-10 ** 30, 10 ** 30), st.floats(allow_nan=False),
                  st.text(max_size=8), st.sampled_from(["nan", "inf", "/state/V", "a0"]))
_key = st.sampled_from(["state", "V", "beta", "theta", "mode", "P", "t", "h", "n_steps", "grid", "t_end", "atol",
                        "recorder", "integrator", "__array__", "__list__", "__tuple__", "__float__", "x"])
_json = st.recursive(_leaf, lambda kids: st.one_of(st.lists(kids, max_size=4),
                                                   st.dictionaries(_key, kids, max_size=5)), max_leaves=25)
_arrays = st.dictionaries(
    st.sampled_from(["a0", "a1", "a2", "a3", "x"]),
    st.builds(lambda dt, n: np.arange(n).astype(dt),
              st.sampled_from([np.float64, np.float32, np.int8, np.int64, np.bool_, np.uint8]), st.integers(0, 5)),
    max_size=4)


def _mutate(draw, node, depth=0):
    """A copy of a JSON document with random subtrees replaced by random JSON (or left alone)."""
    choice = draw(st.integers(0, 5))
    if choice == 0 or not isinstance(node, (dict, list)) or depth > 6:
        return draw(_json) if choice == 0 else node
    if isinstance(node, dict):
        out = {k: (_mutate(draw, v, depth + 1) if draw(st.booleans()) else v) for k, v in node.items()}
        if out and draw(st.integers(0, 5)) == 0:
            out.pop(draw(st.sampled_from(sorted(out))))
        return out
    return [_mutate(draw, v, depth + 1) if draw(st.booleans()) else v for v in node]


@SETTINGS
@given(data=st.data(), arrays=_arrays)
def test_well_formed_file_with_random_structure(workdir, data, arrays):
    """A real checkpoint's zip and metadata, with random subtrees of its JSON and arrays replaced."""
    with np.load(_ref_path(workdir)) as z:
        members = {k: z[k] for k in z.files}
    doc = json.loads(members.pop("__meta_json__").tobytes())
    doc = _mutate(data.draw, doc)
    if data.draw(st.booleans()):
        members.update(arrays)
    p = os.path.join(workdir, "struct.npz")
    np.savez(p, __meta_json__=np.frombuffer(json.dumps(doc).encode(), dtype=np.uint8), **members)
    assert _load_and_validate(p) in ("rejected", "invalid payload", "valid")


def _full(dt, shape, fill):
    with np.errstate(invalid="ignore", over="ignore"):  # nan/inf cast to ints: any value will do
        return np.full(shape, fill).astype(dt)


_array = st.builds(_full,
                   st.sampled_from([np.float64, np.float32, np.int8, np.int64, np.bool_]),
                   st.sampled_from([(0,), (1,), (3,), (2, 2)]),
                   st.sampled_from([0.0, 0.3, -1.0, 7.0, np.nan, np.inf, 1e300]))
_value = st.one_of(_array, _leaf, st.lists(_leaf, max_size=3))
_N = 3
_GOOD_STATE = {"V": np.full(_N, 0.01), "beta": np.full(_N, 0.3), "theta": np.full(_N, 0.2),
               "mode": np.array([-1, 0, 1], np.int8), "P": np.full(_N, -20.0), "t": 0.5, "h": 0.0, "n_steps": 2}


def _mostly(good):
    """Usually the good value (copied), sometimes garbage, sometimes absent (None here)."""
    copy = (lambda: good.copy()) if isinstance(good, np.ndarray) else (lambda: good)
    return st.sampled_from(range(12)).flatmap(
        lambda i: st.builds(copy) if i < 10 else (_value if i == 10 else st.just(KeyError)))


def _drop_missing(d):
    return {k: v for k, v in d.items() if v is not KeyError}


_state = st.builds(_drop_missing, st.fixed_dictionaries({k: _mostly(v) for k, v in _GOOD_STATE.items()}))
_payload = st.one_of(
    st.builds(_drop_missing, st.fixed_dictionaries({"state": _state}, optional={
        "grid": _mostly(np.linspace(0, 1, 3)), "t_end": _mostly(1.0), "atol": _mostly(None),
        "recorder": _mostly({}), "integrator": _mostly("rkc")})),
    _json)


@SETTINGS
@given(data=_payload, n=st.one_of(st.none(), st.just(_N), st.integers(0, 4)),
       t_end=st.one_of(st.none(), st.floats(0.1, 10)),
       bounds=st.one_of(st.none(), st.tuples(st.floats(0, 0.25), st.floats(0.25, 1.5))))
def test_validate_payload_on_random_structures(data, n, t_end, bounds):
    theta_r, theta_a = bounds or (None, None)
    try:
        out = validate_payload(data, n_bridges=n, t_end=t_end, theta_r=theta_r, theta_a=theta_a)
    except ConfigError as exc:
        assert "\n" not in str(exc)
        return
    # accepted: then it really is a resume state the engine can adopt
    s = out["state"]
    assert s["V"].dtype == np.float64 and s["mode"].dtype == np.int8
    assert np.all(s["V"] > 0) and np.all(np.isfinite(s["P"])) and np.all(np.isin(s["mode"], (-1, 0, 1)))
    from pendular.transport.state import TransportState

    TransportState.from_dict(s)


@SETTINGS
@given(data=_payload)
def test_saved_random_payload_loads_back_or_is_one_error(workdir, data):
    """Near-valid payloads through a real file (save without the finiteness refusal, so NaN gets in)."""
    p = os.path.join(workdir, "saved.npz")
    if not isinstance(data, dict):
        data = {"x": data}
    try:
        save_checkpoint(p, data, {}, require_finite=())
    except ConfigError:  # e.g. a key save refuses ("__list__")
        return
    assert _load_and_validate(p) in ("invalid payload", "valid")
