"""Fixtures of the fault-injection tests (helpers in faultkit.py)."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from faultkit import TinyFS, mount_tmpfs, tiny_table


@pytest.fixture
def tiny_fs(tmp_path):
    """Factory: ``tiny_fs(size_kb=64)`` mounts a fresh tmpfs of that size; unmounted at teardown."""
    mounted: list[Path] = []

    def make(size_kb: int = 64) -> TinyFS:
        mnt = tmp_path / f"tmpfs{len(mounted)}"
        why = mount_tmpfs(mnt, size_kb)
        if why:
            pytest.skip(why)
        mounted.append(mnt)
        return TinyFS(mnt, size_kb)

    yield make
    for mnt in mounted:
        r = subprocess.run(["umount", str(mnt)], capture_output=True)
        if r.returncode != 0:
            subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


@pytest.fixture
def fake_build(monkeypatch):
    """Replace the table build by the synthetic tiny table; ``calls`` counts builds."""
    from pendular.bridge import tables as T

    calls: list[object] = []

    def build(spec, progress=True, *, solver=None):
        calls.append(spec)
        return tiny_table()

    monkeypatch.setattr(T, "build_table", build)
    return calls


