"""The paper's set-up B claims, each at reduced size (theta_r = 7 deg, <V0> = 0.02 R0^3, exponential
start, network model on the periodic L^3 lattice, rkc rtol = 1e-4, seed 1).

Values measured when these tests were written are quoted in each docstring (L = 10 unless stated;
L = 12, t_end = 10 gave the same picture: plateaus 9.3e-8, 5.0e-7, 3.0e-6, 1.7e-5 R0^6 at
dtheta = 4, 8, 15, 25 deg). The tolerances leave room for the seed, not for a different physics.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from pendular.analysis.claims import bimodality, fit_power_law_se, plateau, window_slope
from pendular.analysis.plots import noise_floor

T_END = 2.0


@functools.lru_cache(maxsize=None)
def run_b(L: int, dtheta: float, t_end: float = T_END, model: str = "network"):
    from pendular.network.lattice import CubicLattice
    from pendular.simulation import ExponentialVolumes, Hysteresis, OutputGrid, Simulation

    sim = Simulation(CubicLattice(L), Hysteresis.from_degrees(7.0, 7.0 + dtheta),
                     volumes=ExponentialVolumes(mean=0.02, seed=1), model=model, attrs={"L": L})
    return sim.run(t_end, output=OutputGrid(n_times=50, t_first=1e-5), progress=False, save_state=True).dataset


def test_plateau_with_hysteresis_while_sigma_p_keeps_falling():
    """dtheta = 25 deg: sigma_v^2 stops (late slope over the last decade |s| < 0.01; measured ~1e-6)
    while sigma_p^2 falls on through its whole resolvable range: from 3.6e-4 (gamma/R0)^2 when
    sigma_v^2 comes within 1 % of its plateau (t = 0.018 at L = 12) to below the integrator floor
    (rtol |<P>|)^2 ~ 6e-7. Without hysteresis sigma_v^2 itself falls below the floor (no plateau)."""
    ds = run_b(10, 25.0)
    pv = plateau(ds, "sigma_v2")
    assert pv.reached and pv.value > 1e3 * noise_floor(ds)[0], pv
    t, v, p = ds["time"].values, ds["sigma_v2"].values, ds["sigma_p2"].values
    k = int(np.argmax(np.abs(v / v[-1] - 1) < 0.01))
    floor_p = noise_floor(ds)[1]
    assert p[k] > 100 * floor_p and p[-1] < floor_p, (t[k], p[k], p[-1], floor_p)
    d0 = run_b(10, 0.0)
    assert d0["sigma_v2"].values[-1] < noise_floor(d0)[0]


def test_plateau_grows_like_dtheta_cubed():
    """sigma_v^2(inf) against dtheta = 4, 8, 15, 25 deg, each checked to be on its plateau first;
    the power-law exponent with its standard error (>= 3 points, residual-scaled covariance).
    Measured at L = 12: a = 2.86; the paper: about 3."""
    dth = [4.0, 8.0, 15.0, 25.0]
    pl = [plateau(run_b(10, d), "sigma_v2") for d in dth]
    assert all(p.reached for p in pl), pl
    fit = fit_power_law_se(dth, [p.value for p in pl])
    assert fit["exponent_se"] > 0
    assert abs(fit["exponent"] - 3.0) < max(3 * fit["exponent_se"], 0.4), fit


def test_final_distribution_becomes_bimodal():
    """dtheta = 25 deg: the final ln V histogram (40 bins over [min, max]) has two separated maxima,
    the valley between them under 1/3 of the smaller one (measured at L = 12 on 24 bins: peaks 1952
    and 667, valley 56); the exponential start has one maximum (at its smallest volumes)."""
    ds = run_b(10, 25.0)
    b = bimodality(ds["V"].values)
    assert b["n_peaks"] >= 2 and b["dip"] < 1 / 3, b
    assert b["V_peak_high"] > 1.5 * b["V_peak_low"]
    V0 = np.random.default_rng(1).exponential(0.02, 3000)
    assert bimodality(V0)["dip"] > 0.5 or bimodality(V0)["n_peaks"] == 1


@pytest.mark.slow
def test_hysteresis_widens_final_distribution_more_than_polydispersity(script, tmp_path):
    """Set-up A at reduced size (120 beads, 2 shaking cycles, t_end = 0.5 T0), both runs on the r_pol = 0.8
    bed of the experiments: the final relative width sigma_v/<V> with hysteresis (dtheta = 25 deg) exceeds
    that of polydispersity alone (dtheta = 0, where only the bead sizes, Derjaguin xi^3, and the gaps keep
    the volumes apart). Measured on 300-bead beds (3 cycles, t_end = 1 T0): 0.249 vs 0.104 at r_pol = 0.8;
    but the most polydisperse bed, r_pol = 0.5, reaches 0.261 at dtheta = 0, as wide as hysteresis at
    r_pol = 0.8 -- so "more than polydispersity" holds here only for the paper's r_pol = 0.8 bed.
    Slow: ~3 min on the loaded 2-core machine (two bed preparations)."""
    small = ["--n-beads", "120", "--cycles", "2", "--no-progress", "--t-end", "0.5"]
    poly = script("setup_a_rpol", "run").main(small + ["--r-pol", "0.8", "--out-dir", str(tmp_path / "r")])
    hyst = script("setup_a_pdfs", "run").main(small + ["--out-dir", str(tmp_path / "h")])
    from pendular.io.results import open_results

    def cv(path):
        ds = open_results(path)
        return float(np.sqrt(ds["sigma_v2"].values[-1]) / ds["mean_V"].values[-1])

    cv_poly = cv(poly["runs"][0]["file"])
    cv_hyst = cv(hyst["runs"][0]["file"])
    assert cv_hyst > 1.5 * cv_poly, (cv_hyst, cv_poly)


@pytest.mark.slow
def test_dtheta0_decay_slope_tends_to_minus_three_halves():
    """dtheta = 0: slope of ln sigma_v^2 against ln t over t = 0.005 ... 0.04 T0 (after the nonlinear
    start, ~2 tau_e, before the box's slowest mode takes over). Measured: L = 16: -2.3, 24: -2.2,
    32: -1.9, 48: -1.5 (window means of the local slopes); the finite box steepens it, and it approaches
    the diffusive -3/2 (d = 3) as L grows. Not yet a clean power law at L = 48: the local slope runs
    from -1.71 through -1.36 (t = 0.027) before the box steepens it again, so the window value is a
    balance of the nonlinear start and the finite size. About 3 minutes (L = 48: 330 000 bridges)."""
    s16 = window_slope(*(run_b(16, 0.0, 1.0)[k].values for k in ("time", "sigma_v2")), 0.005, 0.04)[0]
    s48 = window_slope(*(run_b(48, 0.0, 1.0)[k].values for k in ("time", "sigma_v2")), 0.005, 0.04)[0]
    assert s16 < s48 - 0.3
    assert abs(s48 + 1.5) < 0.2, (s16, s48)
