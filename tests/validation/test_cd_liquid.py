"""Liquid bookkeeping through a whole (short) agitation: conservation and event rules."""

import math

import numpy as np
import pytest

from pendular.errors import ConfigError, DomainError
from pendular.particles.liquid import rupture_gap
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
    assert (bed.S <= rupture_gap(bed.V, bed.theta, bed.xi) + 1e-12).all()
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
