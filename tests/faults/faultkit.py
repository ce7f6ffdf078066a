"""Helpers of the fault-injection tests: tiny and read-only file systems, small results, a hand-made table.

The file-system faults are real: a tmpfs of a few kB (``mount -t tmpfs -o
size=...``; it needs root or CAP_SYS_ADMIN, tests skip with the reason
otherwise), filled to ENOSPC or remounted read-only. Nothing here builds a
real bridge table: cache tests use a synthetic table of a tiny TableSpec.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

SRC = Path(__file__).resolve().parents[2] / "src"


class TinyFS:
    """A mounted tmpfs of ``size_kb`` kB at ``path``."""

    def __init__(self, path: Path, size_kb: int):
        self.path = path
        self.size_kb = size_kb

    def fill(self) -> Path:
        """Fill the free space completely (a file written until ENOSPC); returns the filler's path."""
        filler = self.path / "filler"
        with open(filler, "ab", buffering=0) as fh:
            try:
                while True:
                    fh.write(b"\0" * 1024)
            except OSError as exc:
                assert exc.errno == 28, exc
        return filler

    def remount_ro(self) -> None:
        subprocess.run(["mount", "-o", "remount,ro", str(self.path)], check=True, capture_output=True)

    def listing(self) -> list[str]:
        return sorted(os.listdir(self.path))


def mount_tmpfs(path: Path, size_kb: int) -> str | None:
    """Mount a tmpfs at ``path``; returns None, or why it could not be done."""
    path.mkdir(parents=True, exist_ok=True)
    try:
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", str(path)],
                           capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"mount not available: {exc}"
    if r.returncode != 0:
        return f"cannot mount a tmpfs (needs root/CAP_SYS_ADMIN): {r.stderr.strip() or r.returncode}"
    return None


def python(code: str, *, env: dict | None = None, timeout: float = 60) -> subprocess.CompletedProcess:
    """Run ``python -c code`` with this checkout's src on the path (a fresh process, as the CLI is)."""
    e = dict(os.environ)
    e["PYTHONPATH"] = str(SRC) + os.pathsep + e.get("PYTHONPATH", "")
    e.setdefault("MPLBACKEND", "Agg")
    e.update(env or {})
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=e, timeout=timeout)


def small_dataset(n: int = 5):
    """A valid results Dataset with ``n`` output times (about 8 kB per 1000 times as netCDF)."""
    from pendular.io.results import make_dataset

    t = np.linspace(0.0, 1.0, n)
    return make_dataset({"time": t, "mean_V": 0.02 + 0.001 * t, "sigma_v2": np.full(n, 1e-4)},
                        {"config_toml": "[network]\nL = 3\n", "seed": 1})


def big_dataset(n: int = 40_000):
    """A results Dataset far larger than a 64 kB file system."""
    return small_dataset(n)


# a table spec matching backends.testing.synthetic_table(nx=8, nq=4, ntheta=8) (S* on the p grid)
def tiny_spec():
    from pendular.bridge.tables import TableSpec

    return TableSpec(V_min=1e-10, V_max=1.0, nx=8, nq=4, ntheta=8, theta_max=math.radians(85.0),
                     s_refine=1, n_check=10)


def tiny_table():
    from pendular.backends.testing import synthetic_table

    return synthetic_table(nx=8, nq=4, ntheta=8)


FAKE_SOLVER_VERSION = "fake-faults-1"


def fake_solver():
    from pendular.bridge.tables import SolverFns

    return SolverFns(None, None, FAKE_SOLVER_VERSION)
