"""The cold-cache notice: ``_jit.cache_is_cold`` reads numba's index files, and a run logs one line."""

import importlib
import sys

from pendular._jit import cache_is_cold


def test_cache_is_cold_until_the_kernel_was_compiled_once(tmp_path, monkeypatch):
    src = tmp_path / "cold_probe_mod.py"
    src.write_text("from pendular._jit import jit\n\n\n@jit\ndef twice(x):\n    return 2.0 * x\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = importlib.import_module("cold_probe_mod")
    try:
        assert cache_is_cold(mod.twice)
        assert mod.twice(1.5) == 3.0            # compiles and writes the cache index
        assert not cache_is_cold(mod.twice)
        assert cache_is_cold(lambda x: x) is False
    finally:
        sys.modules.pop("cold_probe_mod", None)


def test_run_logs_the_notice_only_on_a_cold_cache(monkeypatch):
    from pendular import runs
    from pendular.backends import numba_kernels as k
    from pendular.config import RunConfig

    lines = []
    cfg = RunConfig()
    monkeypatch.setattr(k, "kernels_cold", lambda: True)
    runs._compile_notice(cfg, lines.append)
    assert len(lines) == 1 and "compiling the numba kernels once" in lines[0]
    monkeypatch.setattr(k, "kernels_cold", lambda: False)
    runs._compile_notice(cfg, lines.append)
    assert len(lines) == 1
    assert f"about {runs._TRANSPORT_COMPILE_S} s on one core" in lines[0]


def test_a_cold_exported_entry_is_announced_once_through_the_notice(tmp_path, monkeypatch):
    """``_export.compile_all`` says one line (to ``set_notice``'s target) before compiling a cold entry point."""
    from pendular.bridge import _export

    src = tmp_path / "cold_entry_mod.py"
    src.write_text("from numba import carray\n\n\ndef entry(x, out_ptr):\n    out = carray(out_ptr, 1)\n"
                   "    out[0] = 3.0 * x\n    return 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    mod = importlib.import_module("cold_entry_mod")
    lines = []
    monkeypatch.setattr(_export, "notice", lines.append)
    monkeypatch.setattr(_export, "announced", False)
    try:
        e = _export.Exported(mod.entry, "int32(f8, CPointer(f8))", "pendular_test_cold_entry_1")
        assert e.cold()
        _export.compile_all([e], "a test entry", seconds=7)
        assert lines == ["pendular: compiling the numba kernels once for this install (a test entry, about 7 s on "
                         "one core; later runs load them from numba's cache)..."]
        assert not e.cold() and e.cfunc.address != 0
        _export.compile_all([e], "a test entry")      # loaded: nothing more is said
        assert len(lines) == 1
    finally:
        sys.modules.pop("cold_entry_mod", None)
