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
