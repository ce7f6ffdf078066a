"""Liquid bookkeeping through a whole (short) agitation: conservation and event rules."""

import math

import numpy as np
import pytest

from pendular.errors import ConfigError, DomainError
from pendular.particles.liquid import willett_gap
from pendular.particles.prepare import PrepareConfig, prepare


@pytest.fixture(scope="module")
def bed():
    cfg = PrepareConfig(n_beads=150, cycles=3, steps_per_cycle=100, seed=3, max_settle_s=0.5)
    return prepare(cfg)


def test_liquid_conserved_exactly_through_agitation(bed):
    st = bed.stats
    assert st["n_formed"] > 50 and st["n_ruptured"] > 50  # the agitation really moved liquid
    assert abs(st["liquid_drift"]) < 1e-13
    total = math.fsum(bed.V) + math.fsum(bed.film)
    assert total == pytest.approx(st["liquid_total"], rel=1e-13)
    # W = liquid / sample volume of the poured bed
    v_beads = (4 / 3 * np.pi * bed.radii ** 3).sum()
    assert st["liquid_total"] == pytest.approx(0.02 * v_beads / st["poured_packing_fraction"], rel=1e-12)


def test_bridges_are_valid_after_settling(bed):
    assert bed.n_bridges > bed.n_beads  # a wet bed: more bridges than beads
    assert (bed.V > 0).all() and (bed.bridge_i < bed.bridge_j).all()
    assert (bed.S <= willett_gap(bed.V, bed.theta, bed.xi) + 1e-12).all()
    r = bed.radii
    np.testing.assert_allclose(bed.xi, 2 * r[bed.bridge_i] * r[bed.bridge_j] / (r[bed.bridge_i] + r[bed.bridge_j]))
    on_bridge = np.zeros(bed.n_beads, bool)
    on_bridge[bed.bridge_i] = on_bridge[bed.bridge_j] = True
    assert (bed.film[on_bridge] == 0).all()  # films only on bridge-less beads
    keys = bed.bridge_i * bed.n_beads + bed.bridge_j
    assert np.unique(keys).size == keys.size
    assert bed.stats["settled"]
    assert bed.stats["max_overlap"] < 1e-3


def test_bad_liquid_content_is_rejected():
    with pytest.raises(DomainError, match="W = 0.3"):
        PrepareConfig(W=0.3)
    with pytest.raises(DomainError, match="W = -0.1"):
        PrepareConfig(W=-0.1)
    with pytest.raises(ConfigError, match="wobble"):
        PrepareConfig.from_dict({"wobble": 1})


def test_prepared_bed_builds_network_in_same_bridge_order(bed):
    pytest.importorskip("pendular.network.core")
    net = bed.to_network()
    np.testing.assert_array_equal(net.bead_a, bed.bridge_i)
    np.testing.assert_array_equal(net.bead_b, bed.bridge_j)
    np.testing.assert_array_equal(net.S, bed.S)
    assert net.n_bridges == bed.n_bridges


def test_wall_motion_from_gamma_and_amplitude_agree():
    from pendular.particles.dynamics import WallMotion

    R0, f = 280e-6, 50.0
    w = WallMotion.from_gamma(3.0, f, R0)
    assert w.gamma == pytest.approx(3.0, rel=1e-12)
    amp = 3.0 * 9.81 / (2 * math.pi * f) ** 2
    w2 = WallMotion.from_amplitude(amp, f, R0)
    assert w2.amplitude == pytest.approx(amp / R0, rel=1e-12) and w2.omega == pytest.approx(w.omega, rel=1e-12)
    assert PrepareConfig(amplitude_m=amp).wall.gamma == pytest.approx(3.0, rel=1e-12)


def test_too_coarse_time_step_for_wall_motion_is_rejected():
    with pytest.raises(DomainError, match="steps_per_cycle >= "):
        PrepareConfig(frequency_hz=20.0, gamma=3.0, steps_per_cycle=200)
    PrepareConfig(frequency_hz=20.0, gamma=3.0, steps_per_cycle=450)
