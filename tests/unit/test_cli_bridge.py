"""The single-bridge CLI: JSON schema, agreement with the API, one-line errors."""

import json
import math

import pytest
from click.testing import CliRunner

from pendular.bridge import solver
from pendular.cli import main
from pendular import units


def run(*args):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def test_every_command_has_help():
    for cmd in (["bridge"], ["timescales"], ["tables"], ["tables", "build"], ["tables", "info"], ["cycle"],
                ["run"], ["sweep"], ["plot"], ["bench"], ["prepare"]):
        r = run(*cmd, "--help")
        assert r.exit_code == 0, cmd
        assert "Usage:" in r.output


def test_bridge_json_sliding_matches_solver():
    r = run("bridge", "--gap", "0.1", "--volume", "0.02", "--theta", "20", "--json")
    assert r.exit_code == 0
    d = json.loads(r.output)
    assert set(d) == {"V", "P", "beta_deg", "theta_deg", "neck_radius", "force",
                      "rupture_gap_willett", "rupture_gap_exact"}
    sol = solver.solve_sliding(0.02, 0.1, math.radians(20))
    assert d["P"] == pytest.approx(sol.P, rel=1e-12)
    assert d["beta_deg"] == pytest.approx(math.degrees(sol.beta), rel=1e-12)
    assert d["rupture_gap_willett"] == pytest.approx((1 + math.radians(20) / 2) * 0.02 ** (1 / 3), rel=1e-12)
    assert d["rupture_gap_exact"] > 0.1


def test_bridge_pinned_round_trips_the_sliding_solution():
    s = json.loads(run("bridge", "--volume", "0.02", "--theta", "30", "--json").output)
    p = json.loads(run("bridge", "--volume", "0.02", "--beta", repr(s["beta_deg"]), "--json").output)
    assert p["theta_deg"] == pytest.approx(30.0, abs=1e-7)
    assert p["P"] == pytest.approx(s["P"], rel=1e-8)


@pytest.mark.parametrize("args, word", [
    (["bridge", "--volume", "-0.01", "--theta", "20"], "V"),
    (["bridge", "--volume", "0.01", "--gap", "-1", "--theta", "20"], "S"),
    (["bridge", "--volume", "0.01", "--theta", "120"], "theta"),
    (["bridge", "--volume", "0.001", "--gap", "0.5", "--theta", "20"], "rupture"),
    (["bridge", "--volume", "0.01"], "--theta"),
    (["timescales", "--h0", "-1"], "h0"),
])
def test_bad_input_is_one_line_and_nonzero(args, word):
    r = CliRunner().invoke(main, args)
    assert r.exit_code != 0
    assert "Traceback" not in r.output
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error:") and word in lines[0]


def test_timescales_json_matches_api():
    r = run("timescales", "--T0", "2.1e5", "--water", "--json")
    d = json.loads(r.output)
    ts = units.timescales(T0=2.1e5, p_sat=units.WATER_P_SAT, n_liquid=units.WATER_N_LIQUID,
                          n_vapour=units.WATER_N_VAPOUR, diffusivity=units.WATER_DIFFUSIVITY)
    assert d["h0"] == pytest.approx(ts.h0, rel=1e-12) and d["J"] == pytest.approx(ts.J, rel=1e-12)


def test_cycle_writes_png(tmp_path):
    out = tmp_path / "cycle.png"
    r = run("cycle", "--theta-r", "7", "--theta-a", "32", "--gap", "0", "--out", str(out), "--json")
    assert r.exit_code == 0
    d = json.loads(r.output)
    modes = set(d["mode"])
    assert modes == {-1, 0, 1}  # advancing, pinned and receding branches all visited
    assert out.stat().st_size > 10_000 and out.read_bytes()[:4] == b"\x89PNG"


def test_cycle_checks_its_inputs_before_the_work(tmp_path):
    for args, what in ((["--gap", "nan"], "--gap = nan"), (["--theta-r", "40", "--theta-a", "30"], "--theta-a"),
                       (["--out", str(tmp_path / "no" / "c.png")], "does not exist")):
        r = CliRunner().invoke(main, ["cycle", *args])
        assert r.exit_code == 2 and what in r.output and len(r.output.strip().splitlines()) == 1, r.output
