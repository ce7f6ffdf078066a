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


def _run(bed, tmp, *, zero_gaps: bool, rupture: str = "exact", dtheta: float = 25.0):
    b = dataclasses.replace(bed, S=np.zeros_like(bed.S)) if zero_gaps else bed
    path = tmp / ("zero.nc" if zero_gaps else f"real_{rupture}.nc")
    b.save(path)
    cfg = config_from_options(bed=str(path), distribution="bed", theta_r=7.0, theta_a=7.0 + dtheta, model="network",
                              rupture=rupture, t_end=T_END, rtol=1e-4, n_times=20)
    sim = simulation_from_config(cfg, table=load_table("default", progress=False))
    return sim.run(T_END, progress=False, save_state=True).dataset


@pytest.fixture(scope="module")
def runs(bed, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("gaps")
    return {"real": _run(bed, tmp, zero_gaps=False), "zero": _run(bed, tmp, zero_gaps=True)}


@pytest.fixture(scope="module")
def no_hysteresis(bed, tmp_path_factory):
    """The zero-gap bed without hysteresis (theta_a = theta_r = 7 deg): the reference for how much
    hysteresis itself broadens the final distribution."""
    return _run(bed, tmp_path_factory.mktemp("dtheta0"), zero_gaps=True, dtheta=0.0)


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
    """At the end of the static run most bridges are nearer theta_a than theta_r, and the class
    within 2 deg of theta_a (the paper's Fig. 5c classes) is the largest of the three.

    A small bridge at contact has the more negative pressure, so liquid flows from the large
    bridges to the small ones: the receivers advance at theta_a, the donors first pin (theta
    falls from theta_a at fixed beta) and recede only after losing enough volume; as the
    pressures equalise the flows stop with most donors still pinned close to theta_a.
    Measured (experiments/setup_a_gaps, real gaps / S = 0): within 2 deg of theta_a 0.54 / 0.58
    at 400 beads (seed 7) but 0.45 with the real gaps at 1000 beads (seed 3), so "more than
    half within 2 deg" is not a robust statement; the middle class holds 0.22-0.42, near theta_r
    0.13-0.20; the median theta is 29.5-30.9 deg (theta_a = 32 deg), 61-65 % are above 27 deg.
    """
    for name, ds in runs.items():
        h_a, h_r = float(ds.attrs["theta_a"]), float(ds.attrs["theta_r"])
        theta = ds["theta"].values[ds["alive"].values == 1]
        nearer_a = float(np.mean(theta > 0.5 * (h_a + h_r)))
        assert nearer_a > 0.5, f"{name}: fraction nearer theta_a than theta_r = {nearer_a:.3f}"
        cls = {k: float(ds[f"fraction_theta_{k}"].values[-1]) for k in ("near_a", "mid", "near_r")}
        assert max(cls, key=cls.get) == "near_a", f"{name}: classes at the end {cls}"


def test_zero_gaps_against_real_gaps(runs, no_hysteresis):
    """The paper: "contact angle hysteresis broadens the distribution of final bridge volumes
    while the polydispersity of bead radii and the distribution of gap separations in the
    granular bed appear to play only a minor role"; gap bridges have a "negligible impact".

    Same bed and volumes, real S against S = 0 (xi kept), network model, dtheta = 25 deg, to the
    plateau (sigma_v^2 constant from 0.1 T0). Measured: with the real gaps ~9 % of the bridges
    rupture (none at S = 0), so <V> of the survivors rises by ~10 % and the raw sigma_v^2 by
    ~20 %. The normalised final variance sigma_v^2/<V>^2: 0.0663 (real) vs 0.0659 (zero) at
    400 beads seed 7 (0.6 % apart), 0.0722 vs 0.0669 on this bed (400 beads, seed 1: 8 % apart),
    0.0670 (real) at 1000 beads seed 3. "Minor role" is tested against the hysteresis effect
    on the same quantity (zero gaps, dtheta = 25 deg against dtheta = 0): the gaps must move it
    by less than a quarter of what hysteresis does. Volume is conserved in all runs.
    """
    s = {k: ds["sigma_v2"].values for k, ds in runs.items()}
    m = {k: ds["mean_V"].values for k, ds in runs.items()}
    assert s["real"][0] == pytest.approx(s["zero"][0], rel=1e-12)         # the same initial volumes
    for k in runs:
        assert s[k][-1] < s[k][0] / 5, f"{k}: sigma_v^2 {s[k][0]:.3g} -> {s[k][-1]:.3g}"
        assert abs(runs[k]["volume_drift"].values[-1]) < 1e-9
    norm = {k: s[k][-1] / m[k][-1] ** 2 for k in runs}
    ref = float(no_hysteresis["sigma_v2"].values[-1] / no_hysteresis["mean_V"].values[-1] ** 2)
    gaps_effect = abs(norm["real"] - norm["zero"])
    hysteresis_effect = abs(norm["zero"] - ref)
    assert gaps_effect < 0.25 * hysteresis_effect, (norm, ref)
    # bridges at contact never rupture
    assert int(runs["zero"]["n_alive"].values[-1]) == int(runs["zero"]["n_alive"].values[0])
