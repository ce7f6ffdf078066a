"""What a lattice Simulation allocates: its state and the bead films, and no per-bridge temporaries.

Measured with tracemalloc (NumPy reports its array buffers to it), so the test counts bytes that
the engine's code actually requested, independently of the engine's own accounting.
"""

import math
import tracemalloc

import numpy as np
import pytest

from pendular.backends.testing import synthetic_table
from pendular.network import cubic_lattice
from pendular.simulation import ExponentialVolumes, Hysteresis, Simulation

H = Hysteresis.from_degrees(7.0, 32.0)


@pytest.fixture(scope="module")
def tab():
    return synthetic_table()


def test_lattice_simulation_allocates_its_state_and_nothing_per_bridge_besides(tab):
    net = cubic_lattice(20)
    Simulation(cubic_lattice(3), H, table=tab)          # imports and compiled kernels first
    tracemalloc.start()
    try:
        sim = Simulation(net, H, volumes=ExponentialVolumes(0.02, 7), table=tab)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    n = net.n_bridges
    held = sim.state.nbytes() + sim.liquid.film.nbytes
    assert held == n * (4 * 8 + 1) + net.n_beads * 8
    # the peak, transients included, exceeds what the simulation keeps by under 1 B per bridge
    # (the draw's and the checks' boolean masks come and go one at a time)
    assert peak - held < 1.0 * n, (peak - held) / n


def test_drawn_volumes_become_the_state_and_equal_the_seeded_draw(tab):
    net = cubic_lattice(5)
    sim = Simulation(net, H, volumes=ExponentialVolumes(0.02, 11), table=tab)
    V, _ = ExponentialVolumes(0.02, 11).draw(net.n_bridges, math.exp(tab.x_max))
    assert sim.V0 is None and np.array_equal(sim.state.V, V)


def test_given_volumes_are_copied_not_taken(tab):
    net = cubic_lattice(3)
    V = np.full(net.n_bridges, 0.01)
    sim = Simulation(net, H, volumes=V, table=tab)
    sim.run(1e-3, progress=False)
    assert np.all(V == 0.01) and not np.shares_memory(V, sim.state.V)


def test_resume_pressure_check_works_block_by_block(tab, monkeypatch):
    """The check of a payload's pressures goes in blocks (bounded temporaries) and still names
    the bridge, by its index in the whole state, wherever it lies."""
    from pendular.errors import ConfigError
    from pendular.io import checkpoint

    sim = Simulation(cubic_lattice(3), H, volumes=ExponentialVolumes(0.02, 2), table=tab)
    sim.run(1e-4, progress=False)
    monkeypatch.setattr(checkpoint, "_CHECK_BLOCK", 7)
    payload = sim.payload()
    other = Simulation(cubic_lattice(3), H, volumes=ExponentialVolumes(0.02, 2), table=tab)
    other.resume(payload)                       # every block agrees
    payload["state"]["P"][50] *= 1.01
    fresh = Simulation(cubic_lattice(3), H, volumes=ExponentialVolumes(0.02, 2), table=tab)
    with pytest.raises(ConfigError, match=r"state/P\[50\]"):
        fresh.resume(payload)
