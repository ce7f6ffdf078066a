"""analysis.claims measurements on curves with known answers, and the figure conventions of analysis.plots."""

import math

import numpy as np
import pytest
import xarray as xr

from pendular.analysis import claims, plots
from pendular.errors import DomainError


def _ds(t, sv, sp=None, **attrs):
    sp = np.ones_like(t) if sp is None else sp
    a = {"model": "network", "dtheta_deg": 25.0, "theta_r": math.radians(7), "theta_a": math.radians(32),
         "rtol": 1e-4, "atol": 2e-9, "L": 10, "n_bridges": 3000, "seed": 1, **attrs}
    return xr.Dataset({"time": ("time", t), "sigma_v2": ("time", sv), "sigma_p2": ("time", sp),
                       "mean_V": ("time", np.full(t.size, 0.02)), "mean_P": ("time", np.full(t.size, -8.0))},
                      attrs=a)


def test_window_slope_of_a_power_law_and_plateau_check():
    t = np.geomspace(1e-4, 10, 60)
    s, se, n = claims.window_slope(t, 3 * t ** -1.5, 1e-3, 1e-1)
    assert s == pytest.approx(-1.5, abs=1e-12) and se < 1e-10 and n >= 3
    with pytest.raises(DomainError):
        claims.window_slope(t, t, 1.0, 1.01)
    flat = claims.plateau(_ds(t, 1e-5 * (1 + 1e-3 * np.exp(-t))))
    assert flat.reached and abs(flat.late_slope) < 1e-3
    falling = claims.plateau(_ds(t, 1e-5 * (1 + 10 / (1 + t) ** 2)))
    assert not falling.reached   # still decaying over the last decade: no sigma_v^2(inf) yet


def test_power_law_fit_errors_mean_something():
    """On noisy data the exponent's standard error covers the true exponent about as often as it should
    (68 % +- sampling: 200 trials), and two points are refused rather than given a zero error."""
    rng = np.random.default_rng(0)
    x = np.array([4.0, 8.0, 15.0, 25.0])
    hits = 0
    for _ in range(200):
        y = 2e-9 * x ** 3 * np.exp(0.1 * rng.standard_normal(x.size))
        f = claims.fit_power_law_se(x, y)
        hits += abs(f["exponent"] - 3) < f["exponent_se"]
    assert 0.5 < hits / 200 < 0.85, hits
    with pytest.raises(DomainError):
        claims.fit_power_law_se(x[:2], x[:2] ** 3)
    assert math.isnan(plots.fit_power_law(x[:2], x[:2] ** 3).exponent_stderr)


def test_bimodality_tells_two_modes_from_one():
    rng = np.random.default_rng(1)
    two = np.r_[rng.normal(0.016, 0.0005, 3000), rng.normal(0.028, 0.0008, 1500)]
    b = claims.bimodality(two)
    assert b["n_peaks"] >= 2 and b["dip"] < 0.1
    assert b["V_peak_low"] == pytest.approx(0.016, rel=0.05) and b["V_peak_high"] == pytest.approx(0.028, rel=0.05)
    assert claims.bimodality(rng.normal(0.02, 0.001, 4000))["dip"] > 0.3


def test_noise_floor_and_titles(tmp_path):
    t = np.geomspace(1e-5, 1, 30)
    ds = _ds(t, 1e-4 * t ** -0.1, 1e3 * t ** -3)
    fv, fp = plots.noise_floor(ds)
    assert fv == pytest.approx((2e-9 + 1e-4 * 0.02) ** 2) and fp == pytest.approx((1e-4 * 8.0) ** 2)
    title = plots.run_params(ds)
    for part in ("NW", "L=10", "3000 bridges", "7°", "32°", "seed 1"):
        assert part in title
    fig = plots.plot_variances([ds], tmp_path / "v.png")
    ax_p = fig.axes[1]
    assert ax_p.get_ylim()[0] == pytest.approx(fp * 1e-3)   # curves stop 3 decades under the floor
    assert "below integrator resolution" in [t.get_text() for t in ax_p.get_legend().get_texts()]


def test_degree_ticks_are_plain_numbers(tmp_path):
    fig = plots.plot_sweep([0, 4, 8, 15, 25], [1e-9, 1e-7, 5e-7, 3e-6, 1.7e-5],
                           plots.fit_power_law([4, 8, 15, 25], [1e-7, 5e-7, 3e-6, 1.7e-5]), tmp_path / "s.png")
    ax = fig.axes[0]
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
    assert labels == ["4", "8", "15", "25"], labels
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("Delta\\theta^3" in s for s in legend) and any("4 points" in s for s in legend)


def test_binned_relaxation_names_every_bin_in_distinct_colours():
    t = np.geomspace(1e-5, 1, 10)
    nb = 12
    ds = _ds(t, np.ones(10)).assign(
        binned_mean_V=(("time", "initial_bin"), np.tile(np.linspace(0.001, 0.08, nb), (10, 1))),
        initial_bin_count=("initial_bin", np.full(nb, 10)),
        initial_bin_lo=("initial_bin", np.geomspace(1e-4, 0.1, nb + 1)[:-1]),
        initial_bin_hi=("initial_bin", np.geomspace(1e-4, 0.1, nb + 1)[1:]))
    fig = plots.plot_binned_relaxation([ds])
    lines = [ln for ln in fig.axes[0].get_lines()]
    assert len({tuple(np.round(ln.get_color(), 6)) for ln in lines}) == nb   # no repeated colours (C0..C9 cycled)
    texts = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
    assert sum("V_0" in s for s in texts) == nb and "NW $\\Delta\\theta$=25°" in texts
