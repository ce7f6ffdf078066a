"""pendular: capillary-bridge liquid transport in wet granular beds with contact angle hysteresis.

The public API (angles in **radians** throughout; lengths R0, volumes R0^3,
pressures gamma/R0, time T0)::

    import math, pendular as pdl

    sol = pdl.solve_sliding(V=0.02, S=0.0, theta=math.radians(20))     # one exact bridge
    table = pdl.load_table()                                          # or load_table("fine")
    net = pdl.cubic_lattice(20)                                       # or network_from_packing(read_packing(...))
    sim = pdl.Simulation(net, pdl.Hysteresis.from_degrees(7, 32),
                         volumes=pdl.ExponentialVolumes(mean=0.02, seed=1), table=table)
    res = sim.run(t_end=1.0)                                          # Results
    res.dataset                                                        # xarray.Dataset

Importing the package has no side effects: no logging configuration, no numpy
error-state changes, no compilation. The names below are imported on first
access, so ``import pendular`` stays fast; numba kernels compile (or load from
the on-disk cache) on their first call.
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version as _version
from typing import TYPE_CHECKING, Any

from pendular.errors import ConfigError, DomainError, NoSolutionError, OutputError, PendularError

try:
    __version__ = _version("pendular")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.0.0+unknown"

#: public name -> module that defines it
_LAZY = {
    # bridges and tables
    "BridgeSolution": "pendular.bridge.solver", "solve_sliding": "pendular.bridge.solver",
    "solve_pinned": "pendular.bridge.solver", "rupture_gap_exact": "pendular.bridge.solver",
    "rupture_gap_willett": "pendular.bridge.solver",
    "TableSpec": "pendular.bridge.tables", "load_table": "pendular.bridge",
    "drive_bridge": "pendular.hysteresis",
    # networks and their sources
    "cubic_lattice": "pendular.network", "BridgeNetwork": "pendular.network",
    "CubicLattice": "pendular.network", "network_from_packing": "pendular.network",
    "make_network": "pendular.network",
    "Packing": "pendular.io.packings", "read_packing": "pendular.io.packings",
    "read_bed": "pendular.io.beds", "PreparedBed": "pendular.io.beds",
    "PrepareConfig": "pendular.particles.prepare", "prepare": "pendular.particles.prepare",
    # runs
    "Simulation": "pendular.simulation", "Results": "pendular.simulation",
    "Hysteresis": "pendular.simulation", "ExponentialVolumes": "pendular.simulation",
    "OutputGrid": "pendular.simulation", "RunFailed": "pendular.simulation",
    "RunConfig": "pendular.config", "load_config": "pendular.config", "config_to_toml": "pendular.config",
    "run_config": "pendular.runs",
    "open_results": "pendular.io.results", "timescales": "pendular.units",
}

__all__ = ["__version__", "PendularError", "DomainError", "NoSolutionError", "ConfigError", "OutputError",
           *sorted(_LAZY)]


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'pendular' has no attribute {name!r}")
    value = getattr(importlib.import_module(mod), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


if TYPE_CHECKING:  # pragma: no cover - for type checkers and IDEs only
    from pendular.bridge.solver import (BridgeSolution, rupture_gap_exact, rupture_gap_willett, solve_pinned,
                                        solve_sliding)
    from pendular.bridge import load_table
    from pendular.bridge.tables import TableSpec
    from pendular.config import RunConfig, config_to_toml, load_config
    from pendular.hysteresis import drive_bridge
    from pendular.io.beds import read_bed
    from pendular.io.packings import Packing, read_packing
    from pendular.io.results import open_results
    from pendular.network import BridgeNetwork, CubicLattice, cubic_lattice, make_network, network_from_packing
    from pendular.io.beds import PreparedBed
    from pendular.particles.prepare import PrepareConfig, prepare
    from pendular.runs import run_config
    from pendular.simulation import ExponentialVolumes, Hysteresis, OutputGrid, Results, RunFailed, Simulation
    from pendular.units import timescales
