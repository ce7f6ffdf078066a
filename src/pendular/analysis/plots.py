"""Standard figures of a network run (SPEC section 7), drawn from results Datasets.

Every function takes results Datasets (see :mod:`pendular.io.results`),
returns the matplotlib ``Figure`` and, when ``out`` is given, writes a PNG.
Figures are built with the object-oriented API on an Agg canvas created inside
each function, so importing this module (or plotting) never touches the
global pyplot state or the user's backend.

Axes units: t in T0, V in R0^3, P in gamma/R0, angles in degrees (display only).
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pendular.errors import DomainError

__all__ = [
    "PowerLawFit",
    "fit_power_law",
    "label_of",
    "plot_variances",
    "plot_fractions",
    "plot_volume_pdfs",
    "plot_theta_vs_volume",
    "plot_binned_relaxation",
    "plot_sweep",
    "plot_standard",
    "run_params",
    "noise_floor",
    "file_tag",
    "bin_colours",
    "bin_label",
    "degree_ticks",
    "adaptive_histogram",
    "save_figure",
]


def _figure(ncols: int = 1, width: float = 5.0, height: float = 4.0) -> tuple[Any, list[Any]]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width * ncols, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = [fig.add_subplot(1, ncols, i + 1) for i in range(ncols)]
    return fig, axes


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: float = 120) -> Path:
    """Write ``fig`` to ``path`` atomically (:func:`pendular.io.atomic.atomic_write`).

    The figure is rendered into the temporary file object, so the format is
    given explicitly: the file suffix where matplotlib knows it, else PNG. A
    full disk or read-only folder raises :class:`~pendular.errors.OutputError`
    ("no space left writing PATH") and leaves an older file as it was.
    """
    from pendular.io.atomic import atomic_write

    p = Path(path)
    fmt = p.suffix[1:].lower()
    try:
        known = fig.canvas.get_supported_filetypes()
    except AttributeError:
        known = {}
    if fmt not in known:
        fmt = "png"
    return atomic_write(p, lambda fh: fig.savefig(fh, format=fmt, dpi=dpi))


def _save(fig: Any, out: str | os.PathLike[str] | None) -> Any:
    if out is not None:
        save_figure(fig, out, dpi=120)
    return fig


def label_of(ds: Any) -> str:
    """Legend label of a run: model and dtheta (from the Dataset attributes)."""
    model = {"network": "NW", "meanfield": "MF"}.get(str(ds.attrs.get("model", "")), "run")
    dth = ds.attrs.get("dtheta_deg")
    return f"{model} $\\Delta\\theta$={float(dth):g}°" if dth is not None else model


def file_tag(ds: Any) -> str:
    """A file-name part naming a run by content: ``network_dtheta25`` (model and dtheta [deg])."""
    model = str(ds.attrs.get("model", "run"))
    dth = ds.attrs.get("dtheta_deg")
    return f"{model}_dtheta{float(dth):g}" if dth is not None else model


def run_params(ds: Any, *, model: bool = True) -> str:
    """One line of the run's parameters for a title: size, angles, <V0>, integrator, seed."""
    a = ds.attrs
    parts = []
    if model and "model" in a:
        parts.append({"network": "NW", "meanfield": "MF"}.get(str(a["model"]), str(a["model"])))
    if "L" in a:
        parts.append(f"L={int(a['L'])}")
    elif "n_beads" in a:
        parts.append(f"{int(a['n_beads'])} beads")
    if "n_bridges" in a:
        parts.append(f"{int(a['n_bridges'])} bridges")
    if "theta_r" in a and "theta_a" in a:
        parts.append(f"$\\theta_r$={math.degrees(float(a['theta_r'])):.3g}°, "
                     f"$\\theta_a$={math.degrees(float(a['theta_a'])):.3g}°")
    if "mean_volume" in a:
        parts.append(f"$\\langle V_0\\rangle$={float(a['mean_volume']):.3g} $R_0^3$")
    if "integrator" in a:
        parts.append(f"{a['integrator']} rtol={float(a.get('rtol', float('nan'))):.0e}")
    if "seed" in a:
        parts.append(f"seed {int(a['seed'])}")
    return ", ".join(parts)


def noise_floor(ds: Any) -> tuple[float, float]:
    """(sigma_v^2, sigma_p^2) below which the integrator does not resolve the variances.

    The adaptive schemes keep each bridge's local volume error below
    dV = atol + rtol <V>; a relative volume error rtol moves a pendular bridge's
    pressure by about |dln P/dln V| rtol |P| <= rtol |<P>| (P ~ V^-1/2 at small V).
    The floors are the squares: (atol + rtol <V>)^2 [R0^6] and (rtol |<P>|)^2
    [(gamma/R0)^2], with <V>, <P> at the last output. Values below them are
    integration noise, not physics (they are drawn faint in a grey band).
    """
    a = ds.attrs
    rtol = float(a.get("rtol", 0.0))
    atol = float(a.get("atol", 0.0))
    mv = float(np.asarray(ds["mean_V"])[-1])
    mp = abs(float(np.asarray(ds["mean_P"])[-1]))
    return (atol + rtol * mv) ** 2, (rtol * mp) ** 2


def _positive(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    m = (t > 0) & (y > 0)
    return t[m], y[m]


def _style(ds: Any) -> dict[str, Any]:
    return {"ls": "--" if ds.attrs.get("model") == "network" else "-"}


def _order(datasets: Sequence[Any]) -> list[int]:
    """Indices of the runs sorted by dtheta, then model (network first)."""
    return sorted(range(len(datasets)), key=lambda i: (float(datasets[i].attrs.get("dtheta_deg", i)),
                                                       str(datasets[i].attrs.get("model", "")) != "network"))


def _colours(datasets: Sequence[Any]) -> list[str]:
    """One colour per dtheta, shared by the network and mean-field curves of that dtheta."""
    keys = [float(ds.attrs.get("dtheta_deg", i)) for i, ds in enumerate(datasets)]
    order = {k: i for i, k in enumerate(sorted(set(keys)))}
    return [f"C{order[k] % 10}" for k in keys]


def _common_title(datasets: Sequence[Any]) -> str:
    """The parameters shared by all runs (model and theta_a dropped when they differ)."""
    if not datasets:
        return ""
    ds = datasets[0]
    same_model = len({str(d.attrs.get("model")) for d in datasets}) == 1
    txt = run_params(ds, model=same_model)
    if len({float(d.attrs.get("theta_a", 0)) for d in datasets}) > 1:
        txt = ", ".join(p for p in txt.split(", ") if "theta_a" not in p)
    return txt


def _floor_band(ax: Any, floor: float, label: str | None = None, decades: float = 3.0) -> None:
    """Grey band from the floor down: the axis stops ``decades`` below the floor (curves end there)."""
    if floor > 0:
        lo = floor * 10.0 ** -decades
        ax.set_ylim(bottom=lo)
        ax.axhspan(lo, floor, color="0.85", zorder=0, lw=0, label=label)


def _above_below(ax: Any, t: np.ndarray, y: np.ndarray, floor: float, **kw: Any) -> None:
    """Curve y(t) drawn normally where y >= floor and faint (no label) below it."""
    t, y = _positive(t, y)
    hi = y >= floor
    ax.loglog(np.where(hi, t, np.nan), np.where(hi, y, np.nan), **kw)
    if (~hi).any():
        kw = dict(kw, label=None, alpha=0.3, lw=0.8)
        # include the last point above the floor so the faint part joins the curve
        lo = ~hi | np.r_[hi[:-1] & ~hi[1:], False]
        ax.loglog(np.where(lo, t, np.nan), np.where(lo, y, np.nan), **kw)


def plot_variances(datasets: Sequence[Any], out: str | os.PathLike[str] | None = None) -> Any:
    """sigma_v^2(t) and sigma_p^2(t) on log-log axes, one curve per run (NW dashed, MF solid), legend
    sorted by dtheta; values below the integrator's noise floor (:func:`noise_floor`) drawn faint over a
    grey band."""
    fig, (ax_v, ax_p) = _figure(2)
    cols = _colours(datasets)
    fv = max((noise_floor(ds)[0] for ds in datasets), default=0.0)
    fp = max((noise_floor(ds)[1] for ds in datasets), default=0.0)
    for i in _order(datasets):
        ds, c = datasets[i], cols[i]
        t = np.asarray(ds["time"])
        _above_below(ax_v, t, np.asarray(ds["sigma_v2"]), fv, label=label_of(ds), color=c, **_style(ds))
        _above_below(ax_p, t, np.asarray(ds["sigma_p2"]), fp, label=label_of(ds), color=c, **_style(ds))
    _floor_band(ax_v, fv, "below integrator resolution")
    _floor_band(ax_p, fp, "below integrator resolution")
    ax_v.set_xlabel("t [T0]")
    ax_v.set_ylabel(r"$\sigma_V^2$ [R0$^6$]")
    ax_p.set_xlabel("t [T0]")
    ax_p.set_ylabel(r"$\sigma_P^2$ [$(\gamma/R_0)^2$]")
    ax_v.legend(fontsize="small")
    ax_p.legend(fontsize="small")
    fig.suptitle(_common_title(datasets), fontsize="small")
    return _save(fig, out)


def plot_fractions(ds: Any, out: str | os.PathLike[str] | None = None) -> Any:
    """Contact-line modes (kept labels: advancing, pinned, receding) and the contact-angle classes
    (theta near theta_a, between, near theta_r) against t (log t)."""
    fig, (ax,) = _figure(width=6.0)
    t = np.asarray(ds["time"])
    m = t > 0
    for key, lab, c in (("fraction_advancing", "mode: advancing", "C3"), ("fraction_pinned", "mode: pinned", "C2"),
                        ("fraction_receding", "mode: receding", "C0")):
        ax.semilogx(t[m], np.asarray(ds[key])[m], label=lab, color=c, lw=2.0)
    w = ds.attrs.get("theta_class_deg")
    wt = f" ({float(w):g}°)" if w is not None else ""
    for key, lab, c in (("fraction_theta_near_a", rf"$\theta$ near $\theta_a${wt}", "C3"),
                        ("fraction_theta_mid", r"$\theta$ between", "C2"),
                        ("fraction_theta_near_r", rf"$\theta$ near $\theta_r${wt}", "C0")):
        if key in ds:
            ax.semilogx(t[m], np.asarray(ds[key])[m], ":", marker=".", ms=3, label=lab, color=c, lw=1.2)
    ax.set_xlabel("t [T0]")
    ax.set_ylabel("fraction of bridges")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(run_params(ds), fontsize="x-small")
    ax.legend(fontsize="x-small", ncol=2)
    return _save(fig, out)


_MARKERS = "osD^v<>ph*"


def _pdf_arrays(ds: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(centres (k, nb), pdf (k, nb), theta mean (k, nb), count (k, nb)): the per-time bins where the
    file has them, else the fixed bins broadcast to every PDF time."""
    if "adaptive_volume_pdf" in ds:
        return (np.asarray(ds["adaptive_volume"]), np.asarray(ds["adaptive_volume_pdf"]),
                np.asarray(ds["adaptive_theta_vs_V"]), np.asarray(ds["adaptive_theta_count"]))
    pdf = np.asarray(ds["volume_pdf"])
    v = np.broadcast_to(np.asarray(ds["volume"]), pdf.shape)
    return v, pdf, np.asarray(ds["theta_vs_V"]), np.asarray(ds["theta_count"])


def adaptive_histogram(x: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(bin centres, density) of samples x on k equal-count bins (the recorder's per-time bins)."""
    from pendular.analysis.observables import adaptive_edges

    e = adaptive_edges(np.asarray(x, float), k)
    cnt, _ = np.histogram(x, bins=e)
    return 0.5 * (e[1:] + e[:-1]), cnt / (x.size * np.diff(e))


def plot_volume_pdfs(ds: Any, out: str | os.PathLike[str] | None = None) -> Any:
    """PDF of bridge volumes at the stored PDF times (log-log), on bins chosen per time (equal-count)."""
    fig, (ax,) = _figure()
    v, pdf, _, _ = _pdf_arrays(ds)
    for k, tp in enumerate(np.asarray(ds["pdf_time"])):
        ax.loglog(*_positive(v[k], pdf[k]), marker=_MARKERS[k % len(_MARKERS)], ms=4, mfc="none",
                  lw=1.0, label=f"t = {tp:.3g} T0", zorder=3 + k)
    ax.set_xlabel(r"V [R0$^3$]")
    ax.set_ylabel(r"PDF [R0$^{-3}$]")
    ax.set_title(run_params(ds), fontsize="x-small")
    ax.legend(fontsize="small", title="equal-count bins per time", title_fontsize="x-small")
    return _save(fig, out)


def plot_theta_vs_volume(ds: Any, out: str | os.PathLike[str] | None = None) -> Any:
    """Mean contact angle of the bridges against their volume at the PDF times (per-time bins)."""
    fig, (ax,) = _figure()
    v, _, th, cnt = _pdf_arrays(ds)
    for k, tp in enumerate(np.asarray(ds["pdf_time"])):
        m = cnt[k] > 0  # NaN marks empty bins
        ax.semilogx(v[k][m], np.degrees(th[k][m]), marker=_MARKERS[k % len(_MARKERS)], ms=4, mfc="none",
                    lw=1.0, label=f"t = {tp:.3g} T0", zorder=3 + k)
    for key, name in (("theta_r", r"$\theta_r$"), ("theta_a", r"$\theta_a$")):
        if key in ds.attrs:
            ax.axhline(math.degrees(float(ds.attrs[key])), color="k", lw=0.8, ls=(0, (6, 3)), zorder=20,
                       label=f"{name} = {math.degrees(float(ds.attrs[key])):.3g}°")
    ax.set_xlabel(r"V [R0$^3$]")
    ax.set_ylabel(r"$\langle\theta\rangle$ [deg]")
    ax.set_title(run_params(ds), fontsize="x-small")
    ax.legend(fontsize="small")
    return _save(fig, out)


def bin_colours(n: int) -> list[Any]:
    """n distinct colours (viridis, no repeats) for the initial-volume bins."""
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    return [cmap(x) for x in (np.linspace(0.0, 0.92, n) if n > 1 else [0.4])]


def bin_label(lo: float, hi: float, count: int) -> str:
    """Legend text of an initial-volume bin: its V(0) range [R0^3] and its bridge count."""
    return f"$V_0$ ∈ [{lo:.2g}, {hi:.2g}) (n={int(count)})"


def plot_binned_relaxation(datasets: Sequence[Any], out: str | os.PathLike[str] | None = None,
                           min_count: int = 3) -> Any:
    """Mean volume of each initial-volume bin against t (NW dashed, MF solid); one colour per bin,
    the legend names each bin's V(0) range; bins with fewer than ``min_count`` bridges are left out."""
    fig, (ax,) = _figure(width=8.0, height=4.5)
    from matplotlib.lines import Line2D

    handles = []
    first = datasets[0] if datasets else None
    for i in _order(datasets):
        ds = datasets[i]
        t = np.asarray(ds["time"])
        m = t > 0
        bm = np.asarray(ds["binned_mean_V"])
        cnt = np.asarray(ds["initial_bin_count"])
        lo, hi = np.asarray(ds["initial_bin_lo"]), np.asarray(ds["initial_bin_hi"])
        cols = bin_colours(bm.shape[1])
        for j in range(bm.shape[1]):
            if cnt[j] < min_count:
                continue
            lab = bin_label(lo[j], hi[j], cnt[j]) if ds is first else None
            ax.semilogx(t[m], bm[m, j], color=cols[j], **_style(ds), label=lab)
        handles.append(Line2D([], [], color="k", **_style(ds), label=label_of(ds)))
    fig.legend(*ax.get_legend_handles_labels(), fontsize="x-small", loc="outside right upper",
               title="initial volume bins", title_fontsize="x-small")
    fig.legend(handles=handles, fontsize="x-small", loc="outside right lower")
    ax.set_xlabel("t [T0]")
    ax.set_ylabel(r"$\langle V\rangle_{\rm bin}$ [R0$^3$]")
    ax.set_title(_common_title(list(datasets)), fontsize="x-small")
    return _save(fig, out)


@dataclass(frozen=True)
class PowerLawFit:
    """y = prefactor * x**exponent fitted by least squares in log-log; stderr of the exponent."""

    prefactor: float
    exponent: float
    exponent_stderr: float
    n_points: int

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self.prefactor * np.asarray(x, dtype=float) ** self.exponent


def fit_power_law(x: Sequence[float], y: Sequence[float]) -> PowerLawFit:
    """Least-squares fit of log y = log A + a log x over the points with x > 0 and y > 0.

    Needs at least two such points; the exponent's standard error (from the residuals) is NaN with
    two: a line through two points has no error estimate.
    """
    xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    m = (xa > 0) & (ya > 0) & np.isfinite(xa) & np.isfinite(ya)
    n = int(m.sum())
    if n < 2:
        raise DomainError(f"power-law fit needs >= 2 points with x > 0 and y > 0, got {n}")
    lx, ly = np.log(xa[m]), np.log(ya[m])
    A = np.vstack([np.ones(n), lx]).T
    coef, *_ = np.linalg.lstsq(A, ly, rcond=None)
    stderr = math.nan
    if n > 2:
        resid = ly - A @ coef
        s2 = float(resid @ resid) / (n - 2)
        stderr = math.sqrt(s2 / float(((lx - lx.mean()) ** 2).sum()))
    return PowerLawFit(prefactor=float(math.exp(coef[0])), exponent=float(coef[1]),
                       exponent_stderr=stderr, n_points=n)


def degree_ticks(ax: Any, values: Sequence[float], axis: str = "x") -> None:
    """Tick a log axis in degrees at the given values, written as plain numbers (no "4x10^0")."""
    from matplotlib.ticker import FixedLocator, NullFormatter, NullLocator, ScalarFormatter

    a = ax.xaxis if axis == "x" else ax.yaxis
    a.set_major_locator(FixedLocator(sorted(set(float(v) for v in values))))
    f = ScalarFormatter()
    f.set_scientific(False)
    a.set_major_formatter(f)
    a.set_minor_locator(NullLocator())
    a.set_minor_formatter(NullFormatter())


def plot_sweep(dtheta_deg: Sequence[float], sigma_v2_late: Sequence[float],
               fit: PowerLawFit | None = None, out: str | os.PathLike[str] | None = None, *,
               yerr: Sequence[float] | None = None, plateau: Sequence[bool] | None = None,
               title: str = "", cubic: bool = True) -> Any:
    """Late-time sigma_v^2 against dtheta [deg] on log-log axes: the points (open where the curve had not
    reached its plateau), the fitted power law with its standard error, and a dtheta^3 guide line."""
    fig, (ax,) = _figure()
    x, y = np.asarray(dtheta_deg, float), np.asarray(sigma_v2_late, float)
    ok = (x > 0) & (y > 0)
    pl = np.ones(x.size, bool) if plateau is None else np.asarray(plateau, bool)
    err = None if yerr is None else np.asarray(yerr, float)
    for sel, mfc, lab in ((ok & pl, None, "simulation (plateau reached)"),
                          (ok & ~pl, "none", "simulation (no plateau yet: lower bound)")):
        if sel.any():
            ax.errorbar(x[sel], y[sel], yerr=None if err is None else err[sel], fmt="o", color="C0",
                        mfc=mfc, capsize=2, label=lab, zorder=3)
    xp, yp = x[ok], y[ok]
    if fit is not None and xp.size:
        xx = np.geomspace(xp.min(), xp.max(), 50)
        e = "no error: 2 points" if not math.isfinite(fit.exponent_stderr) else f"± {fit.exponent_stderr:.2f}"
        ax.loglog(xx, fit(xx), "-", color="C1",
                  label=f"fit $\\propto\\Delta\\theta^{{{fit.exponent:.2f}}}$ ({e}, {fit.n_points} points)")
    if cubic and xp.size:
        xx = np.geomspace(xp.min(), xp.max(), 50)
        k = float(np.exp(np.mean(np.log(yp) - 3 * np.log(xp))))
        ax.loglog(xx, k * xx ** 3, ":", color="0.3", label=r"$\propto\Delta\theta^3$ (guide)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    if xp.size:
        degree_ticks(ax, xp)
    ax.set_xlabel(r"$\Delta\theta$ [deg]")
    ax.set_ylabel(r"$\sigma_V^2(t\to\infty)$ [R0$^6$]")
    if title:
        ax.set_title(title, fontsize="x-small")
    ax.legend(fontsize="x-small")
    return _save(fig, out)


def plot_standard(datasets: Sequence[Any], out_dir: str | os.PathLike[str],
                  prefix: str = "") -> list[Path]:
    """Draw all standard figures of the given runs into ``out_dir``; returns the PNG paths.

    Variances and binned relaxation overlay all runs; fractions, PDFs and
    <theta>(V) are drawn per run, named by content when several
    (``fractions_network_dtheta25.png``; a counter only if two runs share model and dtheta).
    """
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    paths = [d / f"{prefix}variances.png", d / f"{prefix}binned_relaxation.png"]
    plot_variances(datasets, paths[0])
    plot_binned_relaxation(datasets, paths[1])
    tags = [file_tag(ds) for ds in datasets]
    for i, ds in enumerate(datasets):
        sfx = ""
        if len(datasets) > 1:
            sfx = f"_{tags[i]}" + (f"_{tags[:i].count(tags[i]) + 1}" if tags.count(tags[i]) > 1 else "")
        for name, fn in (("fractions", plot_fractions), ("volume_pdfs", plot_volume_pdfs),
                         ("theta_vs_volume", plot_theta_vs_volume)):
            p = d / f"{prefix}{name}{sfx}.png"
            fn(ds, p)
            paths.append(p)
    return paths
