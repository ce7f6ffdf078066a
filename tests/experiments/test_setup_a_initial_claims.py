"""Set-up A claims at reduced size: the default preparation, the contact angles at the end of the
static run, and the paper's claim that the gaps between beads hardly matter.

One 400-bead bed prepared with the package defaults (PrepareConfig; only n_beads reduced), then
the network model at theta_r = 7 deg, theta_a = 32 deg (the paper's Fig. 3 case) to t_end = 1 T0
with the real gaps and with every S set to 0 (xi kept). Numbers measured on this machine are in
each docstring; experiments/setup_a_initial/README.md and experiments/setup_a_gaps/README.md
give the dependences.
"""

from __future__ import annotations

import dataclasses
import numpy as np
import pytest

from pendular import load_table
from pendular.config import config_from_options
from pendular.particles.prepare import PrepareConfig, prepare
from pendular.runs import simulation_from_config

pytestmark = pytest.mark.slow

N_BEADS = 400
T_END = 1.0


@pytest.fixture(scope="module")
def bed():
    return prepare(PrepareConfig(n_beads=N_BEADS))


def _run(bed, tmp, *, zero_gaps: bool, rupture: str = "exact"):
    b = dataclasses.replace(bed, S=np.zeros_like(bed.S)) if zero_gaps else bed
    path = tmp / ("zero.nc" if zero_gaps else f"real_{rupture}.nc")
    b.save(path)
    cfg = config_from_options(bed=str(path), distribution="bed", theta_r=7.0, theta_a=32.0, model="network",
                              rupture=rupture, t_end=T_END, rtol=1e-4, n_times=20)
    sim = simulation_from_config(cfg, table=load_table("default", progress=False))
    return sim.run(T_END, progress=False, save_state=True).dataset


@pytest.fixture(scope="module")
def runs(bed, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("gaps")
    return {"real": _run(bed, tmp, zero_gaps=False), "zero": _run(bed, tmp, zero_gaps=True)}


def test_default_preparation_volume_distribution(bed):
    """KS distance of all bridge volumes to the fitted exponential at the default preparation.

    Measured (400 beads, seed 1): 0.147 with the default v_new = 1e-3 (0.195 with the old 1e-4).
    The paper's rules with the film-estimated formation volume do not reach 0.1 (that needs
    v_new >= 3e-3, see experiments/setup_a_initial/README.md): the bound is the achievable one,
    0.147 for this bed plus a margin of 0.013 (other beds: 0.150 at 400 beads seed 7, 0.163 at
    1000 beads seed 3; the old v_new gave 0.188-0.195 at 400 beads).
    The excess of small bridges that makes the distance is checked directly too: below a tenth
    of the mean volume an exponential holds 9.5 %; measured 24 %, 28-29 % at v_new = 1e-4.
    """
    st = bed.volume_statistics()
    assert st["ks_exponential"] <= 0.16
    V = np.asarray(bed.V)
    assert np.mean(V < 0.1 * V.mean()) < 0.27
    assert abs(bed.stats["liquid_drift"]) < 1e-12


def test_most_bridges_end_near_theta_a(runs):
    """At the end of the static run most bridges are near theta_a (within 2 deg).

    A small bridge at contact has the more negative pressure, so liquid flows from the large
    bridges to the small ones: the receivers advance at theta_a, the donors first pin (theta
    falls from theta_a at fixed beta) and recede only after losing enough volume; as the
    pressures equalise the flows stop with most donors still pinned close to theta_a.
    Measured (400 beads, seed 7, experiments/setup_a_gaps): 0.54 with the real gaps, 0.58 with
    S = 0; the bridges in the pinned mode are 86 %, most of them still within 2 deg of theta_a.
    """
    for name, ds in runs.items():
        frac = float(ds["fraction_theta_near_a"].values[-1])
        assert frac > 0.5, f"{name}: fraction near theta_a at the end = {frac:.3f}"


def test_zero_gaps_against_real_gaps(runs):
    """The paper: gap bridges are rare and the gap PDF has a "negligible impact".

    Same bed and volumes, real S against S = 0 (xi kept), network model, dtheta = 25 deg, to the
    plateau (sigma_v^2 constant from 0.1 T0). Measured (400 beads, seed 7): sigma_v^2 falls from
    9.34e-4 to 6.31e-5 (real) and 5.21e-5 (zero gaps); 131 of 1487 bridges (8.8 %) rupture with
    the real gaps (the same with either rupture criterion), none at S = 0, so <V> of the
    existing bridges rises by 9.7 % and sigma_v^2 by 21 %. The shape does not change:
    sigma_v^2 / <V>^2 = 0.0663 (real) vs 0.0659 (zero), 0.6 % apart. The claim tested: the
    normalised final variances agree within 5 %, while the run itself reduced sigma_v^2 by
    more than 5x; volume is conserved in both.
    """
    s = {k: ds["sigma_v2"].values for k, ds in runs.items()}
    m = {k: ds["mean_V"].values for k, ds in runs.items()}
    assert s["real"][0] == pytest.approx(s["zero"][0], rel=1e-12)         # the same initial volumes
    for k in runs:
        assert s[k][-1] < s[k][0] / 5, f"{k}: sigma_v^2 {s[k][0]:.3g} -> {s[k][-1]:.3g}"
        assert abs(runs[k]["volume_drift"].values[-1]) < 1e-9
    norm = {k: s[k][-1] / m[k][-1] ** 2 for k in runs}
    assert norm["real"] == pytest.approx(norm["zero"], rel=0.05), norm
    # bridges at contact never rupture
    assert int(runs["zero"]["n_alive"].values[-1]) == int(runs["zero"]["n_alive"].values[0])
