"""Helpers to run the experiments/ scripts at reduced size."""

import importlib.util
from pathlib import Path

import pytest

EXPERIMENTS = Path(__file__).resolve().parents[2] / "experiments"


def load_script(folder: str, name: str):
    """Import experiments/<folder>/<name>.py as a module (the scripts are not a package)."""
    path = EXPERIMENTS / folder / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"exp_{folder}_{name}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture
def script():
    return load_script
