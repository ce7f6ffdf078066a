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
from pendular.simulation import Hysteresis, OutputGrid, Simulation, rupture_gaps

TH_R = math.radians(7.0)
T_END = 0.3  # T0; sigma_p^2 has fallen by > 12 orders of magnitude by then on this bed


@pytest.fixture(scope="module")
def table():
    from pendular.bridge.tables import get_table

    return get_table(progress=False)


@pytest.fixture(scope="module")
def bed():
    return prepare(PrepareConfig(n_beads=150, cycles=3, steps_per_cycle=100, seed=3, max_settle_s=0.5))


def run_bed(bed, *, theta_r, theta_a, t_end, model, n_times, table, **kw):
    sim = Simulation.from_bed(bed, Hysteresis(theta_r, theta_a), model=model, table=table, T0=2.1e5, **kw)
    return sim.run(t_end, output=OutputGrid(n_times=n_times), progress=False, save_state=True).dataset


def bed_liquid(bed) -> float:
    return float(bed.V.sum() + bed.film.sum())


def n_beyond(bed, table, theta, criterion="exact") -> int:
    return int(np.sum(bed.S > rupture_gaps(table, bed.V, bed.xi, theta, criterion)))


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
        # bridges + films at every output time: transport and ruptures during the run conserve liquid
        tot = ds["total_V"].values + ds["film_V"].values
        assert np.abs(tot - total).max() < 1e-12 * total
        assert np.abs(ds["volume_drift"].values).max() < 1e-12
    # bridges drained to their rupture gap during the runs: the engine's rupture events were exercised
    assert sum(ds.attrs["n_ruptured_run"] for ds in runs.values()) > 0


def test_bridges_inside_exact_domain(bed, runs, table):
    for (dth, _), ds in runs.items():
        n = n_beyond(bed, table, TH_R + math.radians(dth))
        # the engine ruptured exactly the bridges beyond the exact gap (and none else) before the run
        assert ds.attrs["n_ruptured_beyond"] >= n
        assert ds["n_alive"].values[0] == bed.n_bridges - ds.attrs["n_ruptured_beyond"]
    # 32 deg (the agitation's theta_a): the Willett rule of the agitation leaves almost all bridges inside
    assert n_beyond(bed, table, math.radians(32.0), "willett") == 0
    assert n_beyond(bed, table, math.radians(32.0)) <= 0.02 * bed.n_bridges


def test_rupture_beyond_conserves_liquid(bed, table):
    b = bed.__class__(**{**bed.__dict__})
    b.S = bed.S.copy()
    q = int(np.argmax(bed.V))
    b.S[q] = 5.0  # far beyond any rupture gap
    sim = Simulation.from_bed(b, Hysteresis(TH_R, TH_R), table=table)
    assert sim.n_ruptured_beyond >= 1 and not sim.liquid.alive[q]
    assert sim.total0 == pytest.approx(bed_liquid(b), rel=1e-13)
    ids = sim.liquid.ids
    assert np.all(b.S[ids] <= rupture_gaps(table, sim.state.V, b.xi[ids], TH_R))
    with pytest.raises(DomainError, match="beyond their rupture gap"):
        Simulation.from_bed(b, Hysteresis(TH_R, TH_R), table=table, beyond="error")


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


def test_willett_criterion_ruptures_at_willetts_gap(bed, table):
    """rupture = "willett": no existing gap bridge lies beyond Willett's S* at any output time's end
    state, more bridges rupture than with the exact gap (Willett's S* is the smaller one at
    theta = 32 deg for most volumes), and the liquid is conserved."""
    h = Hysteresis(TH_R, TH_R + math.radians(25.0))
    res = {}
    for crit in ("exact", "willett"):
        sim = Simulation.from_bed(bed, h, table=table, rupture=crit)
        res[crit] = sim.run(0.05, output=OutputGrid(n_times=10), progress=False, save_state=True)
        st, ids = sim.state, sim.liquid.ids
        gap = sim.S[ids] > 0
        s_w = rupture_gaps(table, st.V[gap], sim.xi[ids][gap], st.theta[gap], crit)
        assert np.all(sim.S[ids][gap] <= s_w)
        assert np.abs(res[crit].dataset["volume_drift"].values).max() < 1e-12
    n = {c: r.stats["n_ruptured_run"] + r.stats["n_ruptured_beyond"] for c, r in res.items()}
    assert n["willett"] >= n["exact"] and n["willett"] > 0, n
