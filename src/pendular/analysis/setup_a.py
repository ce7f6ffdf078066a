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


def _bin_lines(ax, ds, style, with_labels, min_count=3):
    from pendular.analysis.plots import bin_colours, bin_label

    t = ds["time_s"].values
    b = ds["binned_mean_V"].values
    cnt = ds["initial_bin_count"].values
    lo, hi = ds["initial_bin_lo"].values, ds["initial_bin_hi"].values
    cols = bin_colours(b.shape[1])
    for k in range(b.shape[1]):
        if cnt[k] < min_count:
            continue
        ax.loglog(t[1:], b[1:, k], style, color=cols[k], lw=1.2,
                  label=bin_label(lo[k], hi[k], cnt[k]) if with_labels else None)


def _size(ds) -> str:
    a = ds.attrs
    return f"{int(a.get('n_beads', 0))} beads, {int(a.get('n_bridges', 0))} bridges"


def plot_binned_relaxation(runs: Mapping[float, Mapping[str, xr.Dataset]], path, *, main: float = 25.0,
                           inset: float = 0.0) -> Path:
    """Paper Fig. 3: mean volume of each initial-volume bin vs physical time [s] at dtheta = ``main``
    (network dashed, mean field solid, one colour per bin named in the legend) and, inset, the network
    at dtheta = ``inset``. runs: {dtheta_deg: {"network": ds, "meanfield": ds}} (either model optional);
    a missing dtheta is left out."""
    from matplotlib.lines import Line2D

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9.5, 5.0), layout="constrained")
    key = main if main in runs else sorted(runs)[-1]
    r = runs[key]
    any_ds = next(iter(r.values()))
    if "meanfield" in r:
        _bin_lines(ax, r["meanfield"], "-", True)
    if "network" in r:
        _bin_lines(ax, r["network"], "--", "meanfield" not in r)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"$\langle V\rangle_{\rm bin}$ [$R_0^3$]")
    ax.set_title(rf"set-up A, $\Delta\theta$ = {key:g}°, $\theta_r$ = {math.degrees(any_ds.attrs['theta_r']):.3g}°, "
                 rf"$T_0$ = {any_ds.attrs['T0_s']:.3g} s, {_size(any_ds)}", fontsize=9)
    style = [Line2D([], [], color="k", ls="--", label="NW (network)"),
             Line2D([], [], color="k", ls="-", label="MF (mean field)")]
    fig.legend(*ax.get_legend_handles_labels(), fontsize=7, loc="outside right upper",
               title="initial volume bins", title_fontsize=7)
    fig.legend(handles=[h for h, m in zip(style, ("network", "meanfield")) if m in r], fontsize=7,
               loc="outside right lower")
    if inset in runs and inset != key and "network" in runs[inset]:
        ins = ax.inset_axes([0.62, 0.08, 0.36, 0.36])
        _bin_lines(ins, runs[inset]["network"], "--", False)
        ins.set_title(rf"NW, $\Delta\theta$ = {inset:g}°", fontsize=7)
        ins.tick_params(which="both", labelsize=6)
    try:
        return save_figure(fig, path, dpi=120)
    finally:
        plt.close(fig)


def _classes(ds, ax, t):
    w = ds.attrs.get("theta_class_deg", float("nan"))
    for key, lab, c in (("fraction_theta_near_a", rf"$\theta$ > $\theta_a$ - {w:g}°", "C3"),
                        ("fraction_theta_mid", r"between", "C2"),
                        ("fraction_theta_near_r", rf"$\theta$ < $\theta_r$ + {w:g}°", "C0")):
        ax.semilogx(t, ds[key].values[1:], "-", color=c, label=lab)


def plot_pdfs_theta_modes(ds: xr.Dataset, path) -> Path:
    """Paper Fig. 5: (a) volume PDFs at the stored times on per-time equal-count bins; (b) mean theta vs V;
    (c) the contact-angle classes (theta near theta_a, between, near theta_r) vs time [s]."""
    from pendular.analysis.plots import _pdf_arrays, run_params

    plt = _pyplot()
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.6), layout="constrained")
    v, pdf, th, cnt = _pdf_arrays(ds)
    marks = "osD^v<>ph*"
    for k, ts in enumerate(ds["pdf_time_s"].values):
        ok = pdf[k] > 0
        ax[0].loglog(v[k][ok], pdf[k][ok], "-", marker=marks[k % 10], mfc="none", ms=4, lw=1,
                     label=f"t = {ts:.3g} s", zorder=3 + k)
        good = cnt[k] > 0
        ax[1].semilogx(v[k][good], np.degrees(th[k][good]), "-", marker=marks[k % 10], mfc="none", ms=4, lw=1,
                       label=f"t = {ts:.3g} s", zorder=3 + k)
    ax[0].set_xlabel(r"$V$ [$R_0^3$]")
    ax[0].set_ylabel(r"pdf [$R_0^{-3}$]")
    ax[0].set_title("(a) volume PDFs (equal-count bins per time)", fontsize=9)
    ax[0].legend(fontsize=7)
    ax[1].set_xlabel(r"$V$ [$R_0^3$]")
    ax[1].set_ylabel(r"$\langle\theta\rangle$ [deg]")
    for a, name in ((ds.attrs["theta_r"], r"$\theta_r$"), (ds.attrs["theta_a"], r"$\theta_a$")):
        ax[1].axhline(math.degrees(a), color="k", ls=(0, (6, 3)), lw=0.8, zorder=20,
                      label=f"{name} = {math.degrees(a):.3g}°")
    ax[1].set_title(r"(b) mean contact angle against volume", fontsize=9)
    ax[1].legend(fontsize=7)
    t = ds["time_s"].values[1:]
    _classes(ds, ax[2], t)
    ax[2].set_xlabel("t [s]")
    ax[2].set_ylabel("fraction of bridges")
    ax[2].set_ylim(-0.02, 1.02)
    ax[2].set_title("(c) contact-angle classes", fontsize=9)
    ax[2].legend(fontsize=7)
    fig.suptitle(f"set-up A: {run_params(ds)}", fontsize=9)
    try:
        return save_figure(fig, path, dpi=120)
    finally:
        plt.close(fig)


def plot_final_pdf_vs_rpol(runs: Mapping[float, xr.Dataset], path) -> Path:
    """Paper Fig. 4: final volume PDF (V / <V>, equal-count bins) for each r_pol; inset sigma_v(t_end) vs r_pol."""
    from pendular.analysis.plots import adaptive_histogram

    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4.6), layout="constrained")
    keys = sorted(runs)
    marks = "osD^v<>ph*"
    for i, r in enumerate(keys):
        ds = runs[r]
        if "V" in ds and "alive" in ds:
            V = ds["V"].values[ds["alive"].values == 1]
        else:
            V = None
        if V is not None and V.size >= 20:
            x = V / V.mean()
            c, dens = adaptive_histogram(x, max(2, min(30, x.size // 10)))
        else:
            c = ds["adaptive_volume"].values[-1] / ds["mean_V"].values[-1]
            dens = ds["adaptive_volume_pdf"].values[-1] * ds["mean_V"].values[-1]
        ax.semilogy(c, dens, "-", marker=marks[i % 10], mfc="none", ms=4, lw=1, label=f"$r_{{pol}}$ = {r:g}")
    ax.set_xlabel(r"$V(t_{end}) / \langle V\rangle$")
    ax.set_ylabel("pdf")
    ds0 = runs[keys[0]]
    ax.set_title(rf"set-up A, final PDFs, $\Delta\theta$ = {ds0.attrs['dtheta_deg']:.3g}°, "
                 rf"$t_{{end}}$ = {ds0['time_s'].values[-1]:.3g} s, {_size(ds0)}", fontsize=8)
    ax.legend(fontsize=8, loc="lower left")
    ins = ax.inset_axes([0.62, 0.6, 0.35, 0.35])
    ins.plot(keys, [math.sqrt(final_variance(runs[r])) for r in keys], "o-")
    ins.set_xlabel(r"$r_{pol}$", fontsize=7)
    ins.set_ylabel(r"$\sigma_v(t_{end})$ [$R_0^3$]", fontsize=7)
    ins.tick_params(which="both", labelsize=6)
    try:
        return save_figure(fig, path, dpi=120)
    finally:
        plt.close(fig)
