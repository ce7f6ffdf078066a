"""Crafted and damaged checkpoints: one ConfigError line naming the file key and the value."""

from __future__ import annotations

import json
import math
import zipfile

import numpy as np
import pytest

from pendular.errors import ConfigError
from pendular.io.checkpoint import FORMAT, load_checkpoint, save_checkpoint, validate_payload

THETA_R, THETA_A = math.radians(7.0), math.radians(32.0)


@pytest.fixture(scope="module")
def table():
    from pendular.backends.testing import synthetic_table

    return synthetic_table()


def good_payload(n=6):
    """A resume payload laid out as the engine writes it, consistent with the synthetic table."""
    from pendular.backends.testing import synthetic_P
    from pendular.transport.state import TransportState

    V = np.geomspace(1e-3, 0.05, n)
    theta = np.linspace(THETA_R, THETA_A, n)
    mode = np.zeros(n, np.int8)
    mode[0], mode[-1] = -1, 1
    st = TransportState(V, np.full(n, 0.4), theta, mode, synthetic_P(V, theta), t=0.25, h=1e-4, n_steps=10)
    return {"state": st.to_dict(), "recorder": {"t": [0.0, 0.1]}, "integrator": "rkc", "model": "network",
            "atol": 1e-7, "grid": np.linspace(0.0, 1.0, 8), "t_end": 1.0}


def check_kw(table):
    return dict(n_bridges=6, table=table, t_end=1.0, theta_r=THETA_R, theta_a=THETA_A)


def test_good_payload_passes_and_survives_a_file_round_trip(tmp_path, table):
    data = good_payload()
    assert validate_payload(data, **check_kw(table)) is data
    p = save_checkpoint(tmp_path / "c.npz", data, {"config_toml": ""})
    validate_payload(load_checkpoint(p).data, **check_kw(table))


def _set(path, value):
    def edit(d):
        keys = path.split("/")
        for k in keys[:-1]:
            d = d[k]
        if value is KeyError:
            del d[keys[-1]]
        elif callable(value):
            d[keys[-1]] = value(d[keys[-1]])
        else:
            d[keys[-1]] = value
    return edit


def _at(key, i, v):
    def f(a):
        a = a.copy()
        a[i] = v
        return a
    return _set(f"state/{key}", f)


CRAFTED = {
    # name: (edit, words the one line must contain)
    "t = -1": (_set("state/t", -1.0), ["state/t", "-1.0"]),
    "t = t_end": (_set("state/t", 1.0), ["state/t", "t_end"]),
    "t nan": (_set("state/t", float("nan")), ["state/t", "nan"]),
    "t a string": (_set("state/t", "0.5"), ["state/t", "'0.5'"]),
    "t huge int": (_set("state/t", 10 ** 400), ["state/t", "inf"]),
    "h negative": (_set("state/h", -1e-3), ["state/h", "-0.001"]),
    "h a 2-d array": (_set("state/h", np.zeros((2, 2))), ["state/h", "not a number"]),
    "mode = 7": (_at("mode", 2, 7), ["state/mode[2]", "7"]),
    "mode int64": (_set("state/mode", lambda a: a.astype(np.int64)), ["state/mode", "int64"]),
    "theta = 3 rad": (_at("theta", 1, 3.0), ["state/theta[1]", "3.0"]),
    "theta above theta_a": (_at("theta", 1, THETA_A + 1e-6), ["state/theta[1]", "theta_a"]),
    "theta below theta_r": (_at("theta", 4, THETA_R - 1e-6), ["state/theta[4]", "theta_r"]),
    "float32 volumes": (_set("state/V", lambda a: a.astype(np.float32)), ["state/V", "float32"]),
    "V list": (_set("state/V", lambda a: a.tolist()), ["state/V", "not an array"]),
    "V 2-d": (_set("state/V", lambda a: a.reshape(2, 3)), ["state/V", "(2, 3)"]),
    "V negative": (_at("V", 3, -0.01), ["state/V[3]", "-0.01"]),
    "V zero": (_at("V", 0, 0.0), ["state/V[0]", "0.0"]),
    "V nan": (_at("V", 5, np.nan), ["state/V[5]", "nan"]),
    "P inf": (_at("P", 0, np.inf), ["state/P[0]", "inf"]),
    "beta nan": (_at("beta", 2, np.nan), ["state/beta[2]", "nan"]),
    "beta 0": (_at("beta", 2, 0.0), ["state/beta[2]", "0.0"]),
    "shapes differ": (_set("state/theta", lambda a: a[:-1]), ["state/theta", "(5,)", "(6,)"]),
    "P off the table": (_at("P", 3, -1.0), ["state/P[3]", "-1.0", "table"]),
    "missing P": (_set("state/P", KeyError), ["state/P", "missing"]),
    "missing h": (_set("state/h", KeyError), ["state/h", "missing"]),
    "negative counter": (_set("state/n_steps", -3), ["state/n_steps", "-3"]),
    "bool counter": (_set("state/n_rhs", True), ["state/n_rhs", "True"]),
    "state a list": (_set("state", [1, 2]), ["state", "list"]),
    "grid decreasing": (_set("grid", lambda g: g[::-1].copy()), ["grid", "increasing"]),
    "atol zero": (_set("atol", 0.0), ["atol", "0.0"]),
    "t_end nan": (_set("t_end", float("nan")), ["t_end", "nan"]),
    "integrator a number": (_set("integrator", 3), ["integrator", "3"]),
}


@pytest.mark.parametrize("name", list(CRAFTED))
def test_crafted_payload_is_one_config_error(name, table):
    edit, words = CRAFTED[name]
    data = good_payload()
    edit(data)
    with pytest.raises(ConfigError) as err:
        validate_payload(data, **check_kw(table), source="checkpoint 'c.npz'")
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith("checkpoint 'c.npz': "), msg
    for w in words:
        assert w in msg, (w, msg)


def test_bridge_count_and_empty_state():
    with pytest.raises(ConfigError, match=r"state/V has 6 bridges; the network has 7"):
        validate_payload(good_payload(), n_bridges=7)
    data = good_payload()
    for k in ("V", "beta", "theta", "P"):
        data["state"][k] = np.zeros(0)
    data["state"]["mode"] = np.zeros(0, np.int8)
    with pytest.raises(ConfigError, match="empty"):
        validate_payload(data)
    with pytest.raises(ConfigError, match="payload is a str"):
        validate_payload("state")
    with pytest.raises(ConfigError, match="state is missing"):
        validate_payload({"recorder": {}})


def test_crafted_file_with_nan_state_is_rejected_after_loading(tmp_path):
    """save_checkpoint refuses NaN, but a file written by other means must still be caught."""
    data = good_payload()
    p = save_checkpoint(tmp_path / "c.npz", data, {})
    # rewrite one member with a NaN volume, metadata unchanged (a valid zip with a valid CRC)
    with np.load(p) as z:
        members = {k: z[k] for k in z.files}
    doc = json.loads(members["__meta_json__"].tobytes())
    member = doc["names"]["/state/V"]
    members[member] = members[member].copy()
    members[member][1] = np.nan
    np.savez(p, **members)
    ck = load_checkpoint(p)
    with pytest.raises(ConfigError, match=r"state/V\[1\] = nan is not finite"):
        validate_payload(ck.data)


def _npz_with_meta(path, meta_bytes, **arrays):
    np.savez(path, __meta_json__=np.frombuffer(meta_bytes, dtype=np.uint8), **arrays)
    return path


def _doc(**over):
    d = {"format": FORMAT, "meta": {}, "data": {"x": 1}, "names": {}}
    d.update(over)
    return json.dumps(d).encode()


def _zip(path, members):
    with zipfile.ZipFile(path, "w") as z:
        for k, v in members.items():
            z.writestr(k, v)


def _zip_append(path, members):
    with zipfile.ZipFile(path, "a") as z:
        for k, v in members.items():
            z.writestr(k, v)


def _deep():
    head = json.dumps({"format": FORMAT, "meta": {}, "names": {}})[:-1].encode()
    return head + b', "data": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"


BAD_FILES = {
    "empty": (lambda p: p.write_bytes(b""), "empty"),
    "text": (lambda p: p.write_text("[network]\nL = 3\n"), "not an .npz archive"),
    "npy": (lambda p: np.save(open(p, "wb"), np.ones(3)), "not an .npz archive"),
    "pickle": (lambda p: p.write_bytes(b"\x80\x04\x95" + b"\0" * 20), "not an .npz archive"),
    "truncated zip": (None, "damaged or truncated"),
    "zip of junk": (lambda p: _zip(p, {"a.npy": b"junk"}), "no metadata"),
    "junk metadata member": (lambda p: _zip(p, {"__meta_json__.npy": b"junk"}), "unreadable metadata"),
    "junk array member": (lambda p: (_npz_with_meta(p, _doc(names={"/x": "a0"})),
                                     _zip_append(p, {"a0.npy": b"junk"})), "member 'a0' is not a .npy array"),
    "bad CRC": (None, "damaged or truncated"),
    "object array": (lambda p: np.savez(p, __meta_json__=np.array([{"a": 1}], dtype=object)), "pickled"),
    "no metadata": (lambda p: np.savez(p, V=np.ones(2)), "no metadata"),
    "metadata not utf-8": (lambda p: _npz_with_meta(p, b"\xff\xfe{"), "unreadable metadata"),
    "metadata not json": (lambda p: _npz_with_meta(p, b"{format"), "unreadable metadata"),
    "metadata a list": (lambda p: _npz_with_meta(p, b"[1, 2]"), "metadata is a list"),
    "metadata float array": (lambda p: np.savez(p, __meta_json__=np.ones(3)), "unreadable metadata"),
    "wrong format": (lambda p: _npz_with_meta(p, _doc(format="pendular-checkpoint-0")), "has format"),
    "format missing": (lambda p: _npz_with_meta(p, json.dumps({"data": {}}).encode()), "has format None"),
    "missing keys": (lambda p: _npz_with_meta(p, json.dumps({"format": FORMAT}).encode()),
                     "lacks meta, data, names"),
    "meta a list": (lambda p: _npz_with_meta(p, _doc(meta=[1])), "meta is a list"),
    "names a list": (lambda p: _npz_with_meta(p, _doc(names=["a0"])), "names is not"),
    "array missing": (lambda p: _npz_with_meta(p, _doc(names={"/x": "a0"})), "array 'a0' is missing"),
    "bad array ref": (lambda p: _npz_with_meta(p, _doc(data={"x": {"__array__": "/nope"}})), "malformed"),
    "bad list": (lambda p: _npz_with_meta(p, _doc(data={"x": {"__list__": 5}})), "malformed"),
    "bad float": (lambda p: _npz_with_meta(p, _doc(data={"x": {"__float__": "one"}})), "malformed"),
    "payload a list": (lambda p: _npz_with_meta(p, _doc(data=[1])), "payload is a list"),
    "deep nesting": (lambda p: _npz_with_meta(p, _deep()), "unreadable metadata"),
}


@pytest.mark.parametrize("name", list(BAD_FILES))
def test_damaged_file_is_one_line(tmp_path, name):
    make, words = BAD_FILES[name]
    p = tmp_path / "c.npz"
    if make is None:  # a real checkpoint cut short, or with one flipped byte in an array's data
        save_checkpoint(p, good_payload(200), {})
        b = bytearray(p.read_bytes())
        if name == "bad CRC":
            i = b.index(b"\x93NUMPY") + 200  # inside the first member's array data
            b[i] ^= 0xFF
        else:
            b = b[: len(b) // 2]
        p.write_bytes(bytes(b))
    else:
        make(p)
    with pytest.raises(ConfigError) as err:
        load_checkpoint(p)
    msg = str(err.value)
    assert "\n" not in msg and str(p) in msg and words in msg, msg
    assert "allow_pickle" not in msg
