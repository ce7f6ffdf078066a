"""runs.prepared_bed: the bed file is reused only when it was made with the same [prepare] configuration."""

import importlib
from dataclasses import asdict

import pytest

import pendular.io.beds as beds
from pendular import runs
from pendular.config import load_experiment

# the module (pendular.particles re-exports its function prepare under the same name)
prep = importlib.import_module("pendular.particles.prepare")


class FakeBed:
    def __init__(self, config):
        self.config = config

    def save(self, path):
        path.write_text("bed")
        FakeBed.saved[str(path)] = self.config


@pytest.fixture
def fake(monkeypatch):
    """prepare() and read_bed() replaced: counts preparations, 'reads' what was saved."""
    calls = []
    FakeBed.saved = {}
    monkeypatch.setattr(prep, "prepare", lambda cfg, progress=False: calls.append(cfg) or FakeBed(asdict(cfg)))
    monkeypatch.setattr(beds, "read_bed", lambda path, **kw: FakeBed(FakeBed.saved[str(path)]))
    return calls


def _exp(tmp_path, n_beads=120):
    p = tmp_path / "c.toml"
    p.write_text('[network]\nsource = "prepare"\n[prepare]\nn_beads = 400\ncycles = 2\n')
    return load_experiment(p, prepare={"n_beads": n_beads})


def test_prepared_bed_reuses_same_config_and_replaces_other(tmp_path, fake):
    exp = _exp(tmp_path)
    path = tmp_path / "bed.nc"
    a = runs.prepared_bed(exp, path)                         # RunConfig: its [prepare]
    assert len(fake) == 1 and path.is_file()
    b = runs.prepared_bed(exp.prepare.to_prepare_config(), path)   # same config as a PrepareConfig: read
    assert len(fake) == 1 and b.config == a.config
    runs.prepared_bed(_exp(tmp_path, n_beads=130).prepare, path)   # another config: prepared again
    assert len(fake) == 2 and FakeBed.saved[str(path)]["n_beads"] == 130
    runs.prepared_bed(exp, None)                             # no path: prepared, nothing written
    assert len(fake) == 3
