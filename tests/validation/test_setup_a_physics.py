"""Set-up A end to end at reduced size: prepare a shaken bed, run network and mean field on it.

Checks the physics the set-up A figures show (paper, set-up A; SPEC sections 5, 7):
liquid is conserved over prepare + run, every bridge is inside the exact bridge
domain (bridges that drain beyond their rupture gap rupture, conserving liquid),
the mean field tracks the network at early times, with dtheta = 0 the pressures
equalise, with dtheta = 25 deg the final volume spread is larger than with 0, the
initial-volume bins converge toward each other, the mode fractions sum to 1.
"""

import math

import numpy as np
import pytest

from pendular.analysis import setup_a as an
from pendular.errors import DomainError
from pendular.particles import PrepareConfig, prepare
from pendular.setup_a import bed_liquid, check_bed, run_bed, rupture_beyond

TH_R = math.radians(7.0)
T_END = 0.3  # T0; sigma_p^2 has fallen by > 12 orders of magnitude by then on this bed


@pytest.fixture(scope="module")
def table():
    from pendular.bridge.tables import get_table

    return get_table(progress=False)


@pytest.fixture(scope="module")
def bed():
    return prepare(PrepareConfig(n_beads=150, cycles=3, steps_per_cycle=100, seed=3, max_settle_s=0.5))


@pytest.fixture(scope="module")
def runs(bed, table):
    out = {}
    for dth in (25.0, 0.0):
        for model in ("network", "meanfield"):
            out[dth, model] = run_bed(bed, theta_r=TH_R, theta_a=TH_R + math.radians(dth), t_end=T_END,
                                      model=model, n_times=25, table=table)
    return out


def test_liquid_conserved_over_prepare_and_run(bed, runs):
    total = bed.stats["liquid_total"]
    assert abs(bed_liquid(bed) - total) <= 1e-12 * total          # agitation events
    for ds in runs.values():
        assert ds.attrs["liquid_total"] == pytest.approx(total, rel=1e-12)
        assert abs(ds.attrs["liquid_drift_run"]) < 1e-9          # transport + ruptures during the run
        # bridges + films at every output time
        tot = ds["total_V"].values + ds["film_V"].values
        assert np.abs(tot - total).max() < 1e-9 * total


def test_bridges_inside_exact_domain(bed, runs, table):
    for (dth, _), ds in runs.items():
        chk = check_bed(bed, table, TH_R + math.radians(dth))
        assert ds.attrs["n_beyond_exact"] == chk.n_beyond_exact
        assert ds.attrs["n_bridges"] == bed.n_bridges - chk.n_beyond_exact
    # 32 deg (the agitation's theta_a): the Willett rule of the agitation leaves almost all bridges inside
    chk32 = check_bed(bed, table, math.radians(32.0))
    assert chk32.n_beyond_willett == 0
    assert chk32.n_beyond_exact <= 0.02 * bed.n_bridges


def test_rupture_beyond_conserves_liquid(bed, table):
    b = bed.__class__(**{**bed.__dict__})
    b.S = bed.S.copy()
    q = int(np.argmax(bed.V))
    b.S[q] = 5.0  # far beyond any rupture gap
    new, n = rupture_beyond(b, table, TH_R)
    assert n >= 1 and new.n_bridges == b.n_bridges - n
    assert bed_liquid(new) == pytest.approx(bed_liquid(b), rel=1e-13)
    assert check_bed(new, table, TH_R).n_beyond_exact == 0
    with pytest.raises(DomainError, match="beyond the exact rupture gap"):
        run_bed(b, theta_r=TH_R, theta_a=TH_R, t_end=0.1, beyond="error", table=table)


def test_mean_field_tracks_network_early(runs):
    for dth in (25.0, 0.0):
        nw, mf = runs[dth, "network"], runs[dth, "meanfield"]
        early = an.binned_deviation(nw, mf, 1e-4)
        assert early < 0.05, (dth, early)
        # and they are different models: the bins deviate more later on
        assert an.binned_deviation(nw, mf, T_END) > early


def test_pressures_equalise_without_hysteresis(runs):
    for model in ("network", "meanfield"):
        sp = runs[0.0, model]["sigma_p2"].values
        assert sp[-1] < 1e-8 * sp[0], (model, sp[0], sp[-1])


def test_hysteresis_keeps_a_wider_final_spread(runs):
    for model in ("network", "meanfield"):
        v25 = an.final_variance(runs[25.0, model])
        v0 = an.final_variance(runs[0.0, model])
        assert v25 > 2.0 * v0, (model, v25, v0)


def test_initial_bins_converge(runs):
    for ds in runs.values():
        s = an.bin_spread(ds)
        assert s[-1] < 0.5 * s[0]


def test_mode_fractions(runs):
    for (dth, _), ds in runs.items():
        f = an.mode_fractions(ds)
        np.testing.assert_allclose(f.sum(1), 1.0, atol=1e-12)
        np.testing.assert_array_equal(f[0], [1.0, 0.0, 0.0])    # all advancing after agitation
    f25 = an.mode_fractions(runs[25.0, "network"])
    assert f25[-1, 1] > 0.5                                     # with hysteresis most end pinned
    assert f25[1:, 2].max() > 0.0                               # and some bridges recede on the way


def test_physical_time(runs):
    ds = runs[25.0, "network"]
    np.testing.assert_allclose(ds["time_s"].values, ds["time"].values * 2.1e5, rtol=1e-15)
    assert ds["time_s"].attrs["units"] == "s"
    assert ds["time"].values[-1] == T_END


def test_run_bed_file_cli_edge(bed, table, tmp_path):
    from pendular.errors import ConfigError
    from pendular.io.results import open_results
    from pendular.setup_a import run_bed_file

    bed.save(tmp_path / "bed.nc")
    with pytest.raises(DomainError, match="theta_a_deg"):
        run_bed_file(tmp_path / "bed.nc", theta_r_deg=7.0, theta_a_deg=5.0, t_end=0.05)
    with pytest.raises(ConfigError, match="model"):
        run_bed_file(tmp_path / "bed.nc", theta_r_deg=7.0, theta_a_deg=32.0, t_end=0.05, model="mf", table=table)
    ds = run_bed_file(tmp_path / "bed.nc", tmp_path / "run.nc", theta_r_deg=7.0, theta_a_deg=32.0, t_end=0.05,
                      n_times=10, table=table)
    back = open_results(tmp_path / "run.nc")
    assert back.attrs["bed_path"] == str(tmp_path / "bed.nc")
    assert back.attrs["dtheta_deg"] == pytest.approx(25.0)
    np.testing.assert_array_equal(back["V"].values, ds["V"].values)
    np.testing.assert_array_equal(back["V0"].values[back["alive"].values == 1] > 0, True)
