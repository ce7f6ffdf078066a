"""The exact solver against the Surface Evolver reference table (an independent energy-minimisation method)."""

import csv
import math
from pathlib import Path

import pytest

from pendular.bridge import solver
from pendular.errors import NoSolutionError

ROWS = list(csv.DictReader(open(Path(__file__).parents[1] / "data" / "evolver_bridges.csv")))
OK_ROWS = [r for r in ROWS if r["status"] == "ok"]
FAILED_ROWS = [r for r in ROWS if r["status"] != "ok"]


def _id(r):
    return f"{r['mode']}-S{r['S']}-V{r['V']}-th{r['theta_deg']}-b{r['beta_deg']}"


@pytest.mark.parametrize("row", OK_ROWS, ids=_id)
def test_matches_surface_evolver_within_stated_error(row):
    V, S = float(row["V"]), float(row["S"])
    if row["mode"] == "sliding":
        sol = solver.solve_sliding(V, S, math.radians(float(row["theta_deg"])))
        angle, angle_ref = math.degrees(sol.beta), float(row["beta_deg"])
    else:
        sol = solver.solve_pinned(V, S, math.radians(float(row["beta_deg"])))
        angle, angle_ref = math.degrees(sol.theta), float(row["theta_deg"])
    P_ref = float(row["P"])
    # the row's own accuracy (difference of its last two mesh refinements)
    assert abs(sol.P - P_ref) <= float(row["err_P"])
    assert abs(angle - angle_ref) <= float(row["err_angle_deg"])
    assert abs(sol.P - P_ref) <= 1e-4 * abs(P_ref)
    # force and neck radius are not given error bars; Evolver's P is good to ~1e-4 relative
    assert sol.force == pytest.approx(float(row["force"]), rel=1e-4)
    assert sol.r_neck == pytest.approx(float(row["r_neck"]), rel=1e-4)


@pytest.mark.parametrize("row", FAILED_ROWS, ids=_id)
def test_failed_rows_are_beyond_the_exact_rupture_gap(row):
    V, S, theta = float(row["V"]), float(row["S"]), math.radians(float(row["theta_deg"]))
    assert S > solver.rupture_gap_exact(V, theta)
    with pytest.raises(NoSolutionError):
        solver.solve_sliding(V, S, theta)
