"""The progress bar's projected remaining wall time (runaway runs are seen early)."""

from __future__ import annotations

import math

from pendular.simulation.engine import eta_text


def test_eta_from_wall_time_per_log_time():
    # 1e-5 -> 1e-3 (two decades) took 120 s; three decades are left to t_end = 1: 180 s
    assert eta_text(120.0, 1e-3, 1e-5, 1.0) == "eta 3.0 min"
    assert eta_text(10.0, 1e-3, 1e-5, 1.0) == "eta 15 s"
    assert eta_text(7200.0, 1e-3, 1e-5, 1.0) == "eta 3.0 h"
    assert eta_text(5.0, 1.0, 1e-5, 1.0) == "eta 0 s"


def test_eta_empty_when_not_estimable():
    assert eta_text(1.0, 1e-5, 1e-5, 1.0) == ""       # no log time elapsed yet
    assert eta_text(1.0, 0.0, 1e-5, 1.0) == ""
    assert eta_text(math.nan, 1e-3, 1e-5, 1.0) == ""


def test_step_size_underflow_names_the_bridge_in_physical_words():
    """A step that shrinks to round-off says which bridge failed, its mode, V, theta, and why."""
    import numpy as np

    from pendular.backends.numba_kernels import FAIL_TABLE
    from pendular.transport.integrators import _underflow_reason
    from pendular.transport.state import TransportParams, TransportState

    st = TransportState(np.array([0.02, 0.5]), np.radians([20.0, 40.0]), np.radians([80.0, 80.0]),
                        np.array([1, 1], dtype=np.int8), np.array([5.8, 4.0]))
    p = TransportParams(theta_r=0.0, theta_a=math.radians(80.0))
    why = _underflow_reason(st, p, 1, FAIL_TABLE, math.nan, 1e4)
    assert "bridge 1 (advancing, V = 0.5 R0^3, theta = 80 deg" in why and "left the bridge table" in why
    why = _underflow_reason(st, p, -1, 0, 3.5, 1e4)
    assert "error estimate stayed above the tolerance (err = 3.5" in why
