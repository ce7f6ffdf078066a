"""Shaking with flow (issue 15.3): PrepareConfig(flow="coupled") against its limits and invariants.

One small bed (60 beads, one wall period at 100 CD steps, seed 5) prepared several ways; the
bead motion is the same in all (set-up A has no capillary forces), only the liquid differs.
"""

import math

import numpy as np
import pytest

from pendular.errors import DomainError
from pendular.particles.prepare import PrepareConfig, prepare

BASE = dict(n_beads=60, cycles=1, steps_per_cycle=100, seed=5, max_settle_s=0.3)


@pytest.fixture(scope="module")
def beds():
    """Beds by name, prepared on first use (each ~5-30 s on a busy box)."""
    cache: dict = {}

    def get(name: str):
        if name not in cache:
            kw = {"none": {}, "inf": dict(flow="coupled", T0_s=1e30),
                  "1e13": dict(flow="coupled", T0_s=1e13), "1e12": dict(flow="coupled", T0_s=1e12),
                  "hyst": dict(flow="coupled", T0_s=0.01, theta_r_deg=7.0),
                  "slow": dict(flow="coupled", T0_s=2e-3, theta_r_deg=32.0)}[name]
            cache[name] = prepare(PrepareConfig(**BASE, **kw))
        return cache[name]

    return get


def _total(bed) -> float:
    return math.fsum(bed.V) + math.fsum(bed.film)


def test_flow_none_records_the_paper_limit(beds):
    bed = beds("none")
    assert bed.stats["flow"] == "none" and bed.stats["T0_s"] == 2.1e5
    assert bed.stats["period_over_T0"] == pytest.approx(0.02 / 2.1e5, rel=1e-12)
    assert "flow_segments" not in bed.stats
    assert np.all(bed.theta == math.radians(32.0))      # every bridge advancing, as in the paper


def test_infinite_T0_is_the_paper_model_bit_for_bit(beds):
    """T0 -> inf: the flow of a segment (dt t_g / T0 ~ 1e-32 T0) changes nothing; events are set-up A's."""
    a, b = beds("none"), beds("inf")
    assert np.array_equal(a.bridge_i, b.bridge_i) and np.array_equal(a.bridge_j, b.bridge_j)
    assert np.array_equal(a.V, b.V) and np.array_equal(a.film, b.film)
    assert b.stats["n_formed"] == a.stats["n_formed"] and b.stats["n_ruptured"] == a.stats["n_ruptured"]
    assert b.stats["n_ruptured_flow"] == 0
    # one segment per flow_every CD steps (and one for each remainder: end of shaking, end of settling)
    n_steps = round(b.stats["sim_time_s"] / b.stats["dt_s"])
    assert b.stats["flow_segments"] in (math.ceil(n_steps / 10), math.ceil(n_steps / 10) + 1)
    assert b.stats["flow_time_T0"] == pytest.approx(b.stats["sim_time_s"] / 1e30, rel=1e-9)
    assert b.stats["flow_time_shaking_T0"] == pytest.approx(0.02 / 1e30, rel=1e-9)


def test_small_flow_is_first_order_in_period_over_T0(beds):
    """period / T0 -> 0: the volumes approach the paper model's linearly in the flow time (no
    event changes: the same bridges), so |V - V_paper| / flow time converges (the mean flux)."""
    a, b, c = beds("none"), beds("1e13"), beds("1e12")
    for bed in (b, c):
        assert np.array_equal(a.bridge_i, bed.bridge_i) and np.array_equal(a.bridge_j, bed.bridge_j)
    d13, d12 = b.V - a.V, c.V - a.V
    assert np.abs(d13).max() > 0
    # the stated bound: |dV| <= 1e3 R0^3 / T0 x flow time (the fluxes into the smallest new bridges ~5e2)
    assert np.abs(d13).max() <= 1e3 * b.stats["flow_time_T0"]
    # first order: ten times the flow time, ten times the change, where the change is well above
    # the rounding of V (1e4 ulp: 1e-4 relative); the second order is ~1e-10 relative here
    big = np.abs(d13) > 1e4 * np.spacing(a.V)
    assert big.sum() > 0.5 * a.V.size
    assert np.allclose(d12[big] / d13[big], 10.0, rtol=1e-3)


def test_liquid_is_conserved_through_a_coupled_prepare(beds):
    for name in ("hyst", "1e12"):
        bed = beds(name)
        assert abs(bed.stats["liquid_drift"]) <= 1e-12
        assert abs(_total(bed) - bed.stats["liquid_total"]) <= 1e-12 * bed.stats["liquid_total"]
    assert beds("hyst").stats["flow_time_T0"] > 1.0     # the flow did move liquid there


def test_contact_angles_stay_in_the_hysteresis_band(beds):
    bed = beds("hyst")
    th = np.degrees(bed.theta)
    assert th.min() >= 7.0 - 1e-9 and th.max() <= 32.0 + 1e-9
    assert th.min() < 31.0        # some contact lines pinned or receded while the liquid flowed
    assert bed.stats["period_over_T0"] == pytest.approx(2.0, rel=1e-12)


@pytest.mark.slow
def test_slow_limit_equalises_pressures_without_hysteresis(beds):
    """period / T0 = 10 and theta_r = theta_a: the Laplace pressures of the bridges equalise
    while shaken and settling; their spread falls far below the paper limit's. Pressures from
    the exact Young-Laplace solver (not the table the flow used)."""
    from pendular.bridge.scaling import solve_sliding_scaled
    from pendular.errors import NoSolutionError

    def pressures(bed):
        out = []
        for V, S, xi in zip(bed.V, bed.S, bed.xi):
            try:
                out.append(solve_sliding_scaled(float(V), float(S), math.radians(32.0), float(xi)).P)
            except NoSolutionError:          # beyond the exact rupture gap: set-up A keeps it, no shape
                pass
        return np.array(out)

    p_paper, p_slow = pressures(beds("none")), pressures(beds("slow"))
    assert p_slow.size > 0.9 * beds("slow").V.size
    assert np.var(p_slow) < 1e-2 * np.var(p_paper)
    v = beds("slow").V
    assert np.var(v) / v.mean() ** 2 < 0.5 * np.var(beds("none").V) / beds("none").V.mean() ** 2


@pytest.mark.parametrize("kw, text", [
    (dict(flow="both"), "flow = 'both' is not one of 'none', 'coupled'"),
    (dict(T0_s=0.0), "T0_s = 0.0"), (dict(T0_s=-1.0), "T0_s = -1.0"), (dict(T0_s=math.inf), "T0_s = inf"),
    (dict(T0_s=math.nan), "T0_s = nan"),
    (dict(theta_r_deg=40.0), "theta_r_deg = 40.0"), (dict(theta_r_deg=-1.0), "theta_r_deg = -1.0"),
    (dict(flow_every=0), "flow_every = 0"), (dict(flow_every=2.5), "flow_every = 2.5"),
])
def test_bad_flow_inputs_are_one_line(kw, text):
    with pytest.raises(DomainError) as e:
        PrepareConfig(**kw)
    msg = str(e.value)
    assert text in msg and "\n" not in msg
