"""The paper's two definitions of D_e (sliding at theta_r; pinned at beta(V_inf, theta_r)) against
finite differences of the table's P(V) and P~(V), and the paper's D_e ~ 1e3 (set-up A, N_c ~ 10)."""

import math

import pytest

from pendular.bridge import tables as T
from pendular.bridge.tables import get_table
from pendular.transport import effective_diffusion


@pytest.fixture(scope="module")
def tab():
    return get_table(progress=False)


def test_definitions_match_finite_differences(tab):
    V, r, a = 0.02, math.radians(7.0), math.radians(32.0)
    de = effective_diffusion(tab, V, r, a, N_c=6.0, d=3)   # N_c / 2d = 1: D = dP/dV
    h = 1e-4 * V
    Pp, _, _ = T.sliding_lookup(tab, V + h, 0.0, r)
    Pm, _, _ = T.sliding_lookup(tab, V - h, 0.0, r)
    assert de.D_sliding_r == pytest.approx((Pp - Pm) / (2 * h), rel=1e-4)
    _, beta, _ = T.sliding_lookup(tab, V, 0.0, r)
    assert de.beta_inf == pytest.approx(beta)
    Qp = T.pinned_lookup(tab, V + h, 0.0, beta, r)[1]
    Qm = T.pinned_lookup(tab, V - h, 0.0, beta, r)[1]
    assert de.D_pinned_beta_r == pytest.approx((Qp - Qm) / (2 * h), rel=1e-3)
    q2 = (math.pi / 4) ** 2
    assert de.tau_pinned_beta_r == pytest.approx(1 / (de.D_pinned_beta_r * q2))
    assert de.tau_sliding_r == pytest.approx(1 / (de.D_sliding_r * q2))
    # pinned is stiffer than sliding (the contact line cannot give way)
    assert de.D_pinned_beta_r > de.D_sliding_r > 0


def test_paper_value_at_setup_a_parameters(tab):
    """Paper: D_e ~ 1e3 R0^2/T0 for set-up A (theta_r = 7 deg, <V> = 0.02, N_c ~ 10). Measured here:
    pinned at beta(V_inf, theta_r) 1000.7, sliding at theta_r 586.6, the headline pinned-at-mid value
    1975 at dtheta = 25 deg. The pinned-at-beta_inf value does not depend on theta_a."""
    vals = [effective_diffusion(tab, 0.02, math.radians(7.0), math.radians(7.0 + d), N_c=10.0)
            for d in (0.0, 8.0, 25.0)]
    for de in vals:
        assert de.D_pinned_beta_r == pytest.approx(vals[0].D_pinned_beta_r, rel=1e-9)
    assert 0.7e3 < vals[0].D_pinned_beta_r < 1.4e3
    assert vals[-1].D_e == pytest.approx(1975, rel=0.02)
