"""Writes onto a full or read-only file system: one OutputError line, the old file intact, no temp file.

Every writer of the package (results, checkpoints, figures, the table cache)
goes through pendular.io.atomic; here each one meets a real ENOSPC / EROFS
from a tmpfs of 64 kB.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from faultkit import big_dataset, fake_solver, python, small_dataset, tiny_spec, tiny_table
from pendular.errors import OutputError


def _checkpoint_payload(n):
    rng = np.random.default_rng(0)
    return {"state": {"V": rng.random(n) + 0.01, "beta": np.full(n, 0.3), "theta": np.full(n, 0.5),
                      "mode": np.ones(n, np.int8), "P": -rng.random(n), "t": 0.5, "h": 1e-3}}


def _figure(n_points):
    from pendular.analysis.plots import _figure

    fig, ax = _figure()
    rng = np.random.default_rng(1)
    # noise does not compress: a large PNG
    ax[0].imshow(rng.random((n_points, n_points)))
    return fig


def _write_results(path, big):
    from pendular.io.results import write_results

    write_results(big_dataset() if big else small_dataset(), path)


def _write_checkpoint(path, big):
    from pendular.io.checkpoint import save_checkpoint

    save_checkpoint(path, _checkpoint_payload(20_000 if big else 10), {"config_toml": ""})


def _write_figure(path, big):
    from pendular.analysis.plots import save_figure

    save_figure(_figure(400 if big else 4), path, dpi=100)


def _write_table(path, big):
    from pendular.bridge.tables import save_table
    from faultkit import FAKE_SOLVER_VERSION

    tab = tiny_table()
    if big:  # a table far larger than the file system: the same kind of file, more nodes
        from pendular.backends.testing import synthetic_table
        from pendular.bridge.tables import TableSpec

        spec = TableSpec(nx=40, nq=20, ntheta=40, s_refine=1)
        save_table(synthetic_table(nx=40, nq=20, ntheta=40), path, spec, FAKE_SOLVER_VERSION)
    else:
        save_table(tab, path, tiny_spec(), FAKE_SOLVER_VERSION)


WRITERS = {"results": (_write_results, "r.nc"), "checkpoint": (_write_checkpoint, "c.npz"),
           "figure": (_write_figure, "f.png"), "table cache": (_write_table, "bridge_table_x.npz")}


@pytest.mark.parametrize("kind", list(WRITERS))
def test_full_disk_keeps_old_file_and_leaves_no_temp(tiny_fs, kind):
    write, name = WRITERS[kind]
    fs = tiny_fs(64)
    target = fs.path / name
    write(target, big=False)
    old = target.read_bytes()
    assert 0 < len(old) < 32 * 1024
    with pytest.raises(OutputError) as err:
        write(target, big=True)
    msg = str(err.value)
    assert msg.startswith("no space left writing") and str(target) in msg and "\n" not in msg
    assert target.read_bytes() == old                      # the previous file survives byte-identical
    assert fs.listing() == [name]                          # no orphan temporary file
    # completely full (not even a new inode's first block): still one line, still intact
    fs.fill()
    with pytest.raises(OutputError, match="no space left writing"):
        write(target, big=False)
    assert target.read_bytes() == old and fs.listing() == sorted([name, "filler"])


@pytest.mark.parametrize("kind", list(WRITERS))
def test_read_only_file_system_is_one_line(tiny_fs, kind):
    write, name = WRITERS[kind]
    fs = tiny_fs(64)
    target = fs.path / name
    write(target, big=False)
    old = target.read_bytes()
    fs.remount_ro()
    with pytest.raises(OutputError) as err:
        write(target, big=False)
    msg = str(err.value)
    assert msg.startswith("read-only file system writing") and str(target) in msg and "\n" not in msg
    assert target.read_bytes() == old and fs.listing() == [name]


def test_read_only_directory_by_permissions(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("running as root, which ignores directory permissions (the read-only tmpfs test covers it)")
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    try:
        with pytest.raises(OutputError, match="^permission denied writing"):
            _write_results(d / "r.nc", big=False)
        assert os.listdir(d) == []
    finally:
        d.chmod(0o755)


_SUBPROCESS = r"""
import sys, click
sys.path.insert(0, {kit!r})
from faultkit import big_dataset
from pendular.cli.common import user_errors
from pendular.io.results import write_results

@click.command()
@user_errors
def main():
    write_results(big_dataset(), {path!r})

main()
"""


def test_cli_style_process_exits_nonzero_without_a_signal(tiny_fs):
    fs = tiny_fs(64)
    target = fs.path / "r.nc"
    from pendular.io.results import write_results

    write_results(small_dataset(), target)
    old = target.read_bytes()
    kit = os.path.dirname(__file__)
    r = python(_SUBPROCESS.format(kit=kit, path=str(target)))
    assert r.returncode > 0, (r.returncode, r.stderr)       # an exit status, not a signal (-11: SIGSEGV)
    assert r.returncode == 2
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert lines == [f"Error: no space left writing {str(target)!r}"], r.stderr
    assert "Traceback" not in r.stderr
    assert target.read_bytes() == old and fs.listing() == ["r.nc"]


def test_table_cache_on_full_disk_warns_and_returns_the_table(tiny_fs, monkeypatch, fake_build):
    """An unwritable cache is not fatal: the built table is used, one warning says it was not cached."""
    from pendular.bridge import tables as T

    fs = tiny_fs(64)
    monkeypatch.setenv("PENDULAR_CACHE_DIR", str(fs.path))
    (fs.path / "tables").mkdir()
    fs.fill()
    msgs: list[str] = []
    tab = T.get_table(tiny_spec(), progress=False, solver=fake_solver(), log=msgs.append)
    np.testing.assert_array_equal(tab.p, tiny_table().p)
    assert len(fake_build) == 1
    # the notice before the build, then one line: not cached
    assert len(msgs) == 2 and msgs[0].startswith("pendular: building the bridge table once"), msgs
    assert msgs[1].startswith("table not cached: no space left writing"), msgs
    assert os.listdir(fs.path / "tables") == []              # no temp file, no lock file left
