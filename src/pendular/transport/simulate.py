"""``simulate``: the engine's run loop on a given state (kept for engine-level code and tests).

This is :class:`pendular.simulation.Simulation` started from a
:class:`TransportState` with exact :class:`TransportParams`; new code should build
a ``Simulation`` (``pendular.Simulation``) instead.
"""

from __future__ import annotations

import math

import numpy as np

from pendular.errors import DomainError
from pendular.transport.integrators import get_integrator

__all__ = ["simulate"]


def simulate(network, state, params, *, table=None, model="network", integrator="rkc", t_end,
             output_times=None, n_output=40, pdf_times=None, n_pdf_bins=60, n_initial_bins=10,
             observers=(), checkpoint_every=None, checkpoint_cb=None, resume=None, progress=True,
             backend="numba", threads=None):
    """Integrate ``state`` on ``network`` to ``t_end`` [T0]; returns :class:`pendular.simulation.Results`.

    output_times : increasing times [T0] (default ``n_output`` log-spaced from 1e-6 of the
    span); the start time is recorded first and t_end last. pdf_times : times of the volume
    PDFs (default: the start and 5 log-spaced grid times). ``resume=payload`` (a payload
    passed to ``checkpoint_cb``) continues that run bit for bit (``state`` is ignored).
    Raises IntegrationError (``.state`` the last good state) on NaN/inf or leaving the table.
    """
    from pendular.simulation import OutputGrid, Simulation
    from pendular.transport.state import TransportState

    get_integrator(integrator)
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end)):
        raise DomainError(f"t_end = {t_end!r} is outside the allowed range (t0, inf)")
    if table is None:
        from pendular.bridge.tables import get_table

        table = get_table()
    if resume is not None:
        state = TransportState.from_dict(resume["state"])
    sim = Simulation.from_state(network, state, params, table=table, model=model, integrator=integrator,
                                backend=backend)
    if resume is not None:
        sim.resume(resume)
        if output_times is not None:   # the caller's grid beyond what was recorded
            done = np.asarray(sim.recorder.t, dtype=np.float64)
            g = np.asarray(output_times, dtype=np.float64)
            g = np.concatenate([done, g[g > done[-1] * (1 + 1e-12)]])
            if g[-1] < t_end * (1 - 1e-12):
                g = np.append(g, float(t_end))
            sim.grid = g
    t0 = float(sim.state.t)
    if output_times is None and resume is None:
        from pendular.analysis.observables import log_time_grid

        output_times = log_time_grid(t_end - t0, n_output) + t0
    grid = OutputGrid(n_times=max(2, int(n_output)), n_volume_bins=n_pdf_bins, n_initial_bins=n_initial_bins)
    times = None if resume is not None else np.asarray(output_times, dtype=np.float64)
    if times is not None:
        # the grid and bins of an explicit-times run, in the Simulation's terms
        sim.grid, pdf = sim._first_grid(float(t_end), times, pdf_times)
        from pendular.simulation.recorder import Recorder

        h = sim.hysteresis
        sim.recorder = Recorder(sim.state.V if sim.V0 is None else sim.V0, None, sim.total0, pdf, grid.n_volume_bins, grid.n_initial_bins,
                                (h.theta_a - grid.theta_class, h.theta_r + grid.theta_class))
    return sim.run(t_end, observers=observers, checkpoint_every=checkpoint_every, checkpoint_cb=checkpoint_cb,
                   progress=progress, threads=threads)
