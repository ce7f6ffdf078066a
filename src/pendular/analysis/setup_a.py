"""Set-up A analyses and figures (the paper's shaken-bed results, SPEC section 7).

Inputs are results Datasets of :func:`pendular.setup_a.run_bed` (variables of
``pendular.io.results.VARIABLES``, physical time ``time_s`` [s]) and bed
volumes. Plain NumPy/SciPy; figures with matplotlib's Agg backend, chosen
inside the plotting functions (no import-time side effects). Volumes R0^3,
angles rad in data (degrees on axes), time T0 or s as labelled.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

import numpy as np
import xarray as xr

from pendular.analysis.plots import save_figure
from pendular.errors import DomainError

__all__ = ["ExponentialFit", "fit_exponential", "mode_fractions", "bin_spread", "binned_deviation",
           "final_variance", "plot_initial_distribution", "plot_binned_relaxation",
           "plot_pdfs_theta_modes", "plot_final_pdf_vs_rpol"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


class ExponentialFit(NamedTuple):
    """Maximum-likelihood fit of pdf(V) = exp(-V/m)/m to bridge volumes, with its quality.

    mean m [R0^3] (the MLE is the sample mean); n bridges; cv = std/mean (1 for
    an exponential); ks_D: Kolmogorov-Smirnov distance to the fitted
    exponential; ks_p: its p-value (optimistic: m was estimated from the same
    data, Lilliefors); gamma_shape k and gamma_scale of the MLE Gamma
    distribution V^(k-1) exp(-V/s) (k = 1 is the exponential); loglik_ratio:
    log-likelihood of that Gamma fit minus that of the exponential (>= 0;
    2x it is chi^2_1 distributed if the exponential is true).
    """

    mean: float
    n: int
    cv: float
    ks_D: float
    ks_p: float
    gamma_shape: float
    gamma_scale: float
    loglik_ratio: float


def fit_exponential(V) -> ExponentialFit:
    """MLE exponential fit of volumes V (n,) [R0^3] > 0, with KS distance and a Gamma alternative."""
    from scipy import stats

    V = np.asarray(V, dtype=float).ravel()
    if V.size < 2 or not np.all(np.isfinite(V) & (V > 0)):
        raise DomainError(f"fit_exponential needs >= 2 finite volumes > 0 (got {V.size})")
    m = float(V.mean())
    ks = stats.kstest(V, "expon", args=(0.0, m))
    k, _, s = stats.gamma.fit(V, floc=0.0)
    ll_exp = float(np.sum(stats.expon.logpdf(V, 0.0, m)))
    ll_gam = float(np.sum(stats.gamma.logpdf(V, k, 0.0, s)))
    return ExponentialFit(mean=m, n=int(V.size), cv=float(V.std() / m), ks_D=float(ks.statistic),
                          ks_p=float(ks.pvalue), gamma_shape=float(k), gamma_scale=float(s),
                          loglik_ratio=max(0.0, ll_gam - ll_exp))


def mode_fractions(ds: xr.Dataset) -> np.ndarray:
    """(k, 3) fractions of bridges advancing, pinned, receding at each output time (rows sum to 1)."""
    return np.stack([ds["fraction_advancing"].values, ds["fraction_pinned"].values,
                     ds["fraction_receding"].values], axis=1)


def bin_spread(ds: xr.Dataset) -> np.ndarray:
    """(k,) spread of the initial-volume bins' mean volumes: (max - min) / <V> over non-empty bins."""
    b = ds["binned_mean_V"].values
    ok = ds["initial_bin_count"].values > 0
    return (np.nanmax(b[:, ok], axis=1) - np.nanmin(b[:, ok], axis=1)) / ds["mean_V"].values[0]


def binned_deviation(nw: xr.Dataset, mf: xr.Dataset, t_max: float) -> float:
    """Largest |<V>_bin,MF - <V>_bin,NW| / <V> over times <= t_max [T0] and bins with >= 5 bridges."""
    if not np.array_equal(nw["time"].values, mf["time"].values):
        raise DomainError("network and mean-field runs must share the output grid")
    sel = nw["time"].values <= t_max
    ok = nw["initial_bin_count"].values >= 5
    d = np.abs(mf["binned_mean_V"].values[sel][:, ok] - nw["binned_mean_V"].values[sel][:, ok])
    return float(d.max() / nw["mean_V"].values[0])


def final_variance(ds: xr.Dataset) -> float:
    """sigma_v^2 at t_end [R0^6] (bridges existing at t_end)."""
    return float(ds["sigma_v2"].values[-1])


def plot_initial_distribution(V, path, *, fit: ExponentialFit | None = None, bins: int = 30,
                              title: str = "") -> Path:
    """Histogram of post-shaking volumes V (n,) [R0^3] (linear V, log density) with the MLE exponential."""
    plt = _pyplot()
    V = np.asarray(V, float)
    fit = fit or fit_exponential(V)
    fig, ax = plt.subplots(figsize=(5, 4))
    cnt, edges = np.histogram(V, bins=bins)
    c = 0.5 * (edges[1:] + edges[:-1])
    dens = cnt / (V.size * np.diff(edges))
    ax.semilogy(c[cnt > 0], dens[cnt > 0], "o", label=f"bed ({V.size} bridges)")
    x = np.linspace(0, edges[-1], 200)
    ax.semilogy(x, np.exp(-x / fit.mean) / fit.mean, "-",
                label=f"exp fit <V> = {fit.mean:.3g}, KS D = {fit.ks_D:.2f}")
    from scipy import stats

    ax.semilogy(x[1:], stats.gamma.pdf(x[1:], fit.gamma_shape, 0, fit.gamma_scale), ":",
                label=f"Gamma fit k = {fit.gamma_shape:.2f}")
    ax.set_xlabel(r"$V$ [$R_0^3$]")
    ax.set_ylabel(r"pdf [$R_0^{-3}$]")
    ax.set_title(title or f"post-shaking volumes, cv = {fit.cv:.2f}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    try:
        return save_figure(fig, path, dpi=120)
    finally:
        plt.close(fig)


def _bin_lines(ax, ds, style, label, color=None):
    t = ds["time_s"].values
    b = ds["binned_mean_V"].values
    cnt = ds["initial_bin_count"].values
    first = True
    for k in range(b.shape[1]):
        if cnt[k] < 3:
            continue
        ax.loglog(t[1:], b[1:, k], style, color=color or f"C{k % 10}", lw=1.2,
                  label=label if first else None)
        first = False


def plot_binned_relaxation(runs: Mapping[float, Mapping[str, xr.Dataset]], path) -> Path:
    """Mean volume of each initial-volume bin vs physical time [s], network dashed, mean field solid.

    runs: {dtheta_deg: {"network": ds, "meanfield": ds}} (either model optional); one panel per dtheta.
    """
    plt = _pyplot()
    keys = sorted(runs, reverse=True)
    fig, axes = plt.subplots(1, len(keys), figsize=(5 * len(keys), 4), squeeze=False)
    for ax, dth in zip(axes[0], keys):
        r = runs[dth]
        if "meanfield" in r:
            _bin_lines(ax, r["meanfield"], "-", "MF", color="C3")
        if "network" in r:
            _bin_lines(ax, r["network"], "--", "NW", color="k")
        any_ds = next(iter(r.values()))
        ax.set_title(rf"$\Delta\theta$ = {dth:g}$^\circ$, $\theta_r$ = "
                     rf"{math.degrees(any_ds.attrs['theta_r']):.3g}$^\circ$, $T_0$ = {any_ds.attrs['T0_s']:.3g} s")
        ax.set_xlabel("t [s]")
        ax.set_ylabel(r"$\langle V\rangle_{\rm bin}$ [$R_0^3$]")
        ax.legend(fontsize=8)
    fig.tight_layout()
    try:
        return save_figure(fig, path, dpi=120)
    finally:
        plt.close(fig)


def plot_pdfs_theta_modes(ds: xr.Dataset, path) -> Path:
    """Three panels: volume PDFs at the stored times; mean theta vs V; mode fractions vs time [s]."""
    plt = _pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(14, 4))
    v = ds["volume"].values
    for k, ts in enumerate(ds["pdf_time_s"].values):
        pdf = ds["volume_pdf"].values[k]
        ok = pdf > 0
        ax[0].loglog(v[ok], pdf[ok], "-o", ms=3, label=f"t = {ts:.3g} s")
        th = ds["theta_vs_V"].values[k]
        good = ds["theta_count"].values[k] > 0
        ax[1].semilogx(v[good], np.degrees(th[good]), "-o", ms=3, label=f"t = {ts:.3g} s")
    ax[0].set_xlabel(r"$V$ [$R_0^3$]")
    ax[0].set_ylabel(r"pdf [$R_0^{-3}$]")
    ax[0].legend(fontsize=7)
    ax[1].set_xlabel(r"$V$ [$R_0^3$]")
    ax[1].set_ylabel(r"$\langle\theta\rangle$ [deg]")
    for a in (ds.attrs["theta_r"], ds.attrs["theta_a"]):
        ax[1].axhline(math.degrees(a), color="gray", lw=0.5)
    t = ds["time_s"].values[1:]
    f = mode_fractions(ds)[1:]
    for j, name in enumerate(("advancing", "pinned", "receding")):
        ax[2].semilogx(t, f[:, j], label=name)
    ax[2].set_xlabel("t [s]")
    ax[2].set_ylabel("fraction of bridges")
    ax[2].set_ylim(-0.02, 1.02)
    ax[2].legend(fontsize=8)
    fig.suptitle(f"set-up A, {ds.attrs['model']}, dtheta = {ds.attrs['dtheta_deg']:.3g} deg")
    fig.tight_layout()
    try:
        return save_figure(fig, path, dpi=120)
    finally:
        plt.close(fig)


def plot_final_pdf_vs_rpol(runs: Mapping[float, xr.Dataset], path) -> Path:
    """Final volume PDF for each r_pol (dtheta = 0) and sigma_v^2(t_end) vs r_pol."""
    plt = _pyplot()
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    keys = sorted(runs)
    for r in keys:
        ds = runs[r]
        if "V" in ds and "alive" in ds:  # the final state itself: a histogram of V / <V> on fine bins
            V = ds["V"].values[ds["alive"].values == 1]
            x = V / V.mean()
            cnt, e = np.histogram(x, bins=40, range=(0.0, max(2.0, float(x.max()))))
            ax[0].semilogy(0.5 * (e[1:] + e[:-1]), np.where(cnt > 0, cnt / (x.size * np.diff(e)), np.nan),
                           "-o", ms=3, label=f"r_pol = {r:g}")
            xlabel = r"$V(t_{end}) / \langle V\rangle$"
        else:
            pdf = ds["volume_pdf"].values[-1] * ds["mean_V"].values[-1]
            ok = pdf > 0
            ax[0].semilogy(ds["volume"].values[ok] / ds["mean_V"].values[-1], pdf[ok], "-o", ms=3,
                           label=f"r_pol = {r:g}")
            xlabel = r"$V(t_{end}) / \langle V\rangle$"
    ax[0].set_xlabel(xlabel)
    ax[0].set_ylabel("pdf")
    ax[0].legend(fontsize=8)
    ax[1].plot(keys, [final_variance(runs[r]) for r in keys], "o-")
    ax[1].set_xlabel(r"$r_{pol}$")
    ax[1].set_ylabel(r"$\sigma_v^2(t_{end})$ [$R_0^6$]")
    fig.tight_layout()
    try:
        return save_figure(fig, path, dpi=120)
    finally:
        plt.close(fig)
