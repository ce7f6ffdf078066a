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
