"""A writer killed by SIGKILL leaves its temporary file; the next write of the same path removes it.

The temporary name carries the writer's pid (``.NAME.<pid>.XXXXXXXX.tmp``), so
a temporary file of a process that is gone is recognised as an orphan, and one
of a live process (which may be writing right now) is kept.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from faultkit import SRC
from pendular.io.atomic import TMP_SUFFIX, atomic_write, remove_orphans, write_bytes_atomic

_WRITER = r"""
import sys, time
from pendular.io.atomic import atomic_write

def slow(fh):
    fh.write(b"half of it")
    fh.flush()
    print("writing", flush=True)
    time.sleep(60)          # killed here, in the middle of the write

atomic_write(sys.argv[1], slow)
"""


def _temps(folder: Path, name: str) -> list[str]:
    return sorted(n for n in os.listdir(folder) if n.startswith(f".{name}.") and n.endswith(TMP_SUFFIX))


def _spawn(code: str, *args: str) -> subprocess.Popen:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(SRC) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.Popen([sys.executable, "-c", code, *args], stdout=subprocess.PIPE, text=True, env=env)


def test_sigkill_orphan_is_removed_by_next_write(tmp_path):
    dest = tmp_path / "run.nc"
    write_bytes_atomic(dest, b"old")
    proc = _spawn(_WRITER, str(dest))
    try:
        assert proc.stdout.readline().strip() == "writing"
        left = _temps(tmp_path, dest.name)
        assert len(left) == 1 and f".{proc.pid}." in left[0], left
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=20) == -signal.SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()
    assert _temps(tmp_path, dest.name) == left           # the orphan: nothing could clean it up
    assert dest.read_bytes() == b"old"                   # the destination was never half-written
    write_bytes_atomic(dest, b"new")
    assert dest.read_bytes() == b"new"
    assert _temps(tmp_path, dest.name) == []             # the next write of the same path removed it


def test_live_writer_temp_is_kept(tmp_path):
    dest = tmp_path / "run.nc"
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        live = tmp_path / f".{dest.name}.{sleeper.pid}.abcd1234{TMP_SUFFIX}"
        live.write_bytes(b"being written")
        other = tmp_path / f".other.nc.999999999.abcd1234{TMP_SUFFIX}"      # another destination's file
        odd = tmp_path / f".{dest.name}.notapid{TMP_SUFFIX}"                 # not our pattern
        other.write_bytes(b"x")
        odd.write_bytes(b"x")
        write_bytes_atomic(dest, b"data")
        assert live.exists() and other.exists() and odd.exists()
        assert remove_orphans(dest) == []
    finally:
        sleeper.kill()
        sleeper.wait()
    assert remove_orphans(dest) == [live]               # its writer is gone now


def test_temp_name_carries_pid(tmp_path):
    seen = []

    def write(fh):
        seen.extend(_temps(tmp_path, "x.bin"))
        fh.write(b"1")

    atomic_write(tmp_path / "x.bin", write)
    assert len(seen) == 1 and seen[0].startswith(f".x.bin.{os.getpid()}."), seen
    assert _temps(tmp_path, "x.bin") == []
