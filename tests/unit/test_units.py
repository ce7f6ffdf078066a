"""Time scales against values worked out by hand from the paper's formulas."""

import math

import pytest

from pendular import units
from pendular.errors import DomainError

# Paper inputs (SPEC section 4).
R0, GAMMA, ETA = 280e-6, 72e-3, 1e-3
P_SAT, N_L, N_V, D = 3.52e3, 5.56e4, 1.41, 2.57e-5


def test_viscous_time_by_hand():
    # h0 = 100 nm: T_v = 1e-3 * (2.8e-4)^4 / (0.072 * 1e-21)
    #    = 1e-3 * 6.146560e-15 / 7.2e-23 = 8.536889e4 s
    T_v = units.viscous_time(R0, GAMMA, ETA, 100e-9)
    assert T_v == pytest.approx(8.536889e4, rel=1e-6)


def test_diffusion_time_by_hand():
    # 3.52e3 * (5.56e4)^2 * (2.8e-4)^3 / (0.072 * 1.41^2 * 2.57e-5)
    # numerator = 3.52e3 * 3.09136e9 * 2.1952e-11 = 2.388739e2
    # denominator = 0.072 * 1.9881 * 2.57e-5 = 3.678780e-6
    T_d = units.diffusion_time(R0, GAMMA, P_SAT, N_L, N_V, D)
    assert T_d == pytest.approx(2.388739e2 / 3.678780e-6, rel=1e-5)


def test_combined_and_J():
    ts = units.timescales(R0, GAMMA, ETA, h0=100e-9, p_sat=P_SAT, n_liquid=N_L, n_vapour=N_V,
                          diffusivity=D)
    assert ts.T0 == pytest.approx(ts.T_v * ts.T_d / (ts.T_v + ts.T_d), rel=1e-14)
    assert 1.0 / ts.T0 == pytest.approx(1.0 / ts.T_v + 1.0 / ts.T_d, rel=1e-12)
    assert ts.J == pytest.approx(ts.T_v / ts.T_d, rel=1e-14)
    # Water films of ~100 nm on 280 um beads: film flow dominates by far (J << 1).
    assert ts.J < 1e-2


def test_inverse_film_thickness_round_trip_and_paper_value():
    ts = units.timescales(R0, GAMMA, ETA, T0=2.1e5, p_sat=P_SAT, n_liquid=N_L, n_vapour=N_V,
                          diffusivity=D)
    assert ts.T0 == pytest.approx(2.1e5, rel=1e-12)
    # By hand, film flow only: h0 = (1e-3 * 6.14656e-15 / (0.072 * 2.1e5))^(1/3)
    #   = (4.065185e-22)^(1/3) = 7.40787e-8 m.
    h_film_only = units.timescales(R0, GAMMA, ETA, T0=2.1e5).h0
    assert h_film_only == pytest.approx(7.40787e-8, rel=1e-5)
    # The vapour path carries part of the flux, so T_v = T0 T_d / (T_d - T0) > T0 and the film
    # needed is thinner; with T_d ~ 6.5e7 s >> T0 only by ~0.1 %.
    assert ts.h0 < h_film_only
    assert ts.h0 == pytest.approx(h_film_only * (1 - 2.1e5 / ts.T_d) ** (1 / 3), rel=1e-12)


def test_hydrostatic_length_by_hand():
    # 0.072 / (1000 * 9.81 * 2.8e-4) = 2.6212e-2 m
    assert units.hydrostatic_length(R0, GAMMA, 1000.0) == pytest.approx(0.072 / 2.7468, rel=1e-12)


@pytest.mark.parametrize("kw", [dict(h0=-1e-9), dict(h0=0.0), dict(T0=-5.0)])
def test_bad_inputs_name_value_and_range(kw):
    with pytest.raises(DomainError, match=r"allowed range|not reachable"):
        units.timescales(R0, GAMMA, ETA, **kw)


def test_unreachable_T0_and_partial_vapour_inputs():
    with pytest.raises(DomainError, match="not reachable"):
        units.timescales(R0, GAMMA, ETA, T0=1e9, p_sat=P_SAT, n_liquid=N_L, n_vapour=N_V, diffusivity=D)
    with pytest.raises(DomainError, match="all of"):
        units.timescales(R0, GAMMA, ETA, h0=1e-7, p_sat=P_SAT)
    with pytest.raises(DomainError, match="exactly one"):
        units.timescales(R0, GAMMA, ETA)
    assert math.isinf(units.timescales(R0, GAMMA, ETA, h0=1e-7).T_d)
