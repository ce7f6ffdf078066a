"""Poured packings against published packing fraction and coordination.

Reference: I. Agnolin and J.-N. Roux, Phys. Rev. E 76, 061302 (2007)
(arXiv:0705.3194): frictional beads (mu = 0.3) assembled by fast compression
reach Phi ~ 0.593 with a force-carrying (rattler-free) coordination
z* ~ 4.5; frictionless ones reach random close packing Phi_RCP ~ 0.639 with
z* ~ 6 (isostatic). Their assemblies are isotropic compressions of ~4000 equal
beads without gravity; ours are small (600 beads, radii in [0.9, 1] to avoid
wall-induced crystallisation), poured under gravity onto a flat wall and
measured in a bulk slab two diameters away from wall and surface. Pouring
and the small system widen the spread, hence the tolerances below; the two
windows do not overlap, so the test tells friction from no friction.
"""

import numpy as np
import pytest

from pendular.particles.deposit import random_deposit, random_radii
from pendular.particles.dynamics import Beads, Box, CDParams, CDSystem
from pendular.particles.prepare import bed_statistics, settle


def _pour(mu, t_settle, seed=2, n=600, L=10.0):
    rng = np.random.default_rng(seed)
    r = random_radii(n, 0.9, rng)
    x = random_deposit(r, L, L, rng, solid_fraction=0.2)
    s = CDSystem(Beads.at_rest(x, r), Box(L, L), wall_on=False)
    info, _ = settle(s, CDParams(dt=0.02, mu=mu, tol=1e-4, max_iter=2000), 1e-9, t_settle)
    return bed_statistics(s, info), info


@pytest.mark.slow
def test_poured_frictional_packing_mu_03():
    st, info = _pour(0.3, 25.0)
    assert 0.575 <= st["packing_fraction"] <= 0.615, st
    assert 4.2 <= st["mean_coordination"] <= 5.2, st
    assert -info.contacts.gap.min() < 1e-3  # CD keeps the beads rigid


@pytest.mark.slow
def test_poured_frictionless_packing_is_rcp_and_isostatic():
    st, info = _pour(0.0, 60.0)
    assert 0.625 <= st["packing_fraction"] <= 0.655, st
    assert 5.6 <= st["mean_coordination"] <= 6.1, st
