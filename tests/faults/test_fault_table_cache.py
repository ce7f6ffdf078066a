"""Damaged, truncated and empty table caches are reported once and rebuilt; concurrent builds run once.

No real table is built: ``fake_build`` replaces build_table by a synthetic
table of a tiny TableSpec, and every test has its own PENDULAR_CACHE_DIR.
"""

from __future__ import annotations

import os
import time
import warnings

import numpy as np
import pytest

from faultkit import SRC, fake_solver, python, tiny_spec, tiny_table
from pendular.bridge import tables as T


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PENDULAR_CACHE_DIR", str(tmp_path))
    return T.cache_path(tiny_spec(), fake_solver().version)


def get(**kw):
    return T.get_table(tiny_spec(), progress=False, solver=fake_solver(), **kw)


def same(a, b):
    # the stored arrays and scalars (pb and the exact band are derived on load)
    for f in ("p", "b", "s", "p0", "b0", *T._FLOAT_FIELDS):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))


def test_cache_key_is_unchanged(cache):
    # the spec hash of the format before checksums were stored: existing caches stay valid
    assert cache.name == "bridge_table_a0ee1176c35fc0f0.npz"
    assert T.cache_path(T.TableSpec(), "v").name == "bridge_table_4537dbe2dc2ec35e.npz"


def test_build_once_then_load_verified(cache, fake_build):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a clean build and a clean load say nothing
        t1 = get()
        t2 = get()
    assert len(fake_build) == 1
    same(t1, t2)
    assert sorted(os.listdir(cache.parent)) == [cache.name]  # no temp file, no lock file
    with np.load(cache) as z:
        assert len(str(z["sha256"])) == 64


def _rewrite(path, **change):
    """Rewrite the npz with members replaced (a valid zip: its CRCs match the new content)."""
    with np.load(path) as z:
        members = {k: z[k] for k in z.files}
    for k, v in change.items():
        if v is None:
            del members[k]
        else:
            members[k] = v
    with open(path, "wb") as fh:
        np.savez(fh, **members)


def _nan_in_p(path):
    with np.load(path) as z:
        p = z["p"].copy()
    p[1, 2, 3] = np.nan
    _rewrite(path, p=p)


def _nan_in_p_no_checksum(path):  # a file of the format before checksums: finiteness still checked
    with np.load(path) as z:
        p = z["p"].copy()
    p[0, 0, 0] = np.nan
    _rewrite(path, p=p, sha256=None)


def _changed_value(path):  # finite but altered: only the checksum can tell
    with np.load(path) as z:
        b = z["b"].copy()
    b[2, 1, 0] += 1e-9
    _rewrite(path, b=b)


def _truncated(path):
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _flipped_byte(path):  # the zip's own CRC catches it
    data = bytearray(path.read_bytes())
    i = data.index(b"\x93NUMPY") + 300
    data[i] ^= 0x01
    path.write_bytes(bytes(data))


def _wrong_shape(path):
    _rewrite(path, s=np.ones((3, 3)), sha256=None)


DAMAGE = {
    "NaN in p, valid CRC": (_nan_in_p, "checksum mismatch"),
    "NaN in p, no checksum": (_nan_in_p_no_checksum, "array p is not finite"),
    "value changed": (_changed_value, "checksum mismatch"),
    "truncated": (_truncated, "cannot be read"),
    "flipped byte": (_flipped_byte, "cannot be read"),
    "empty": (lambda p: p.write_bytes(b""), "is empty"),
    "text": (lambda p: p.write_text("not a table"), "cannot be read"),
    "wrong format": (lambda p: _rewrite(p, format=np.array("pendular-bridge-table-9")), "has format"),
    "member missing": (lambda p: _rewrite(p, s=None), "cannot be read"),
    "wrong shape": (_wrong_shape, "array s has shape (3, 3)"),
    "float32 p": (lambda p: _rewrite(p, p=np.zeros((8, 4, 8), np.float32)), "dtype float32"),
}


@pytest.mark.parametrize("name", list(DAMAGE))
def test_damaged_cache_is_reported_once_and_rebuilt(cache, fake_build, name):
    damage, words = DAMAGE[name]
    good = get()
    damage(cache)
    with pytest.warns(T.TableCacheWarning) as rec:
        tab = get()
    msgs = [str(w.message) for w in rec if issubclass(w.category, T.TableCacheWarning)]
    assert len(msgs) == 1, msgs
    assert "\n" not in msgs[0] and str(cache) in msgs[0] and words in msgs[0] and "rebuilding" in msgs[0], msgs
    assert len(fake_build) == 2
    same(tab, good)
    # the rebuilt file is good again: loaded silently, no third build
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        same(get(), good)
    assert len(fake_build) == 2
    assert sorted(os.listdir(cache.parent)) == [cache.name]


def test_log_callback_gets_the_line_instead_of_a_warning(cache, fake_build):
    get()
    cache.write_bytes(b"")
    lines: list[str] = []
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        get(log=lines.append)
    # the problem, then the notice of the build that replaces the file
    assert len(lines) == 2 and "is empty; rebuilding it" in lines[0], lines
    from pendular.bridge.tables.cache import build_minutes

    minutes = build_minutes(tiny_spec())     # the estimate's own formula (re-fitted in session 9: 1 min here)
    assert minutes >= 1
    assert lines[1] == f"pendular: building the bridge table once (about {minutes} min); it will be cached at {cache}"


def test_load_table_raises_one_line_domain_error(cache, fake_build):
    get()
    _truncated(cache)
    with pytest.raises(T.TableCacheError) as err:
        T.load_table(cache)
    assert isinstance(err.value, ValueError) and "\n" not in str(err.value)


def test_stale_temporaries_of_killed_builds_are_removed(cache, fake_build):
    cache.parent.mkdir(parents=True)
    old = [cache.parent / f".{cache.name}.k1ll3d.tmp", cache.parent / "bridge_table_0123abcdw9x.tmp.npz"]
    fresh = cache.parent / f".{cache.name}.wr1t1n.tmp"  # maybe another process writing right now
    for f in (*old, fresh):
        f.write_bytes(b"partial")
    past = time.time() - 2 * 3600
    for f in old:
        os.utime(f, (past, past))
    get()
    assert sorted(os.listdir(cache.parent)) == sorted([cache.name, fresh.name])


def test_interrupted_save_leaves_no_temp_and_keeps_the_old_file(cache, fake_build, monkeypatch):
    get()
    before = cache.read_bytes()

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(KeyboardInterrupt):
        get(rebuild=True)
    assert cache.read_bytes() == before and sorted(os.listdir(cache.parent)) == [cache.name]


_WORKER = r"""
import os, sys, time
sys.path.insert(0, {kit!r})
from faultkit import fake_solver, tiny_spec, tiny_table
from pendular.bridge import tables as T

def build(spec, progress=True, *, solver=None):
    with open({log!r}, "a") as fh:
        fh.write(f"{{os.getpid()}}\n")
    time.sleep(1.5)           # long enough for the other process to arrive and wait
    return tiny_table()

T.build_table = build
open({ready!r} + str(os.getpid()), "w").close()
tab = T.get_table(tiny_spec(), progress=False, solver=fake_solver())
print(float(tab.p.sum()), float(tab.s.sum()))
"""


def test_two_processes_build_the_same_table_once(cache):
    tmp = cache.parent.parent
    log = tmp / "builds.log"
    code = _WORKER.format(kit=os.path.dirname(__file__), log=str(log), ready=str(tmp / "ready."))
    env = {"PENDULAR_CACHE_DIR": str(tmp)}
    import subprocess
    import sys

    e = dict(os.environ, PYTHONPATH=str(SRC), **env)
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env=e) for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err
        assert "Warning" not in err, err
    assert len(log.read_text().split()) == 1          # built once, by one of the two
    assert outs[0][0] == outs[1][0]                  # the other loaded the very same table
    ref = tiny_table()
    assert outs[0][0].split() == [repr(float(ref.p.sum())), repr(float(ref.s.sum()))]
    assert sorted(os.listdir(cache.parent)) == [cache.name]  # lock file released and removed


def test_lock_is_exclusive_and_survives_removal_races(cache):
    """While one holder has the lock, a second process cannot take it; after release it can."""
    cache.parent.mkdir(parents=True)
    code = (f"import fcntl, os, sys; fd = os.open({str(cache) + '.lock'!r}, os.O_RDWR | os.O_CREAT);"
            "fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)")
    with T._cache_lock(cache):
        assert (cache.parent / (cache.name + ".lock")).exists()
        r = python(code)
        assert r.returncode != 0 and "BlockingIOError" in r.stderr
    assert not (cache.parent / (cache.name + ".lock")).exists()
    assert python(code).returncode == 0
