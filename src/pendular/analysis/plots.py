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


def _positive(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    m = (t > 0) & (y > 0)
    return t[m], y[m]


def _style(ds: Any) -> dict[str, Any]:
    return {"ls": "--" if ds.attrs.get("model") == "network" else "-"}


def _colours(datasets: Sequence[Any]) -> list[str]:
    """One colour per dtheta, shared by the network and mean-field curves of that dtheta."""
    keys = [float(ds.attrs.get("dtheta_deg", i)) for i, ds in enumerate(datasets)]
    order = {k: i for i, k in enumerate(sorted(set(keys)))}
    return [f"C{order[k] % 10}" for k in keys]


def plot_variances(datasets: Sequence[Any], out: str | os.PathLike[str] | None = None) -> Any:
    """sigma_v^2(t) and sigma_p^2(t) on log-log axes, one curve per run (NW dashed, MF solid)."""
    fig, (ax_v, ax_p) = _figure(2)
    for ds, c in zip(datasets, _colours(datasets)):
        t = np.asarray(ds["time"])
        ax_v.loglog(*_positive(t, np.asarray(ds["sigma_v2"])), label=label_of(ds), color=c, **_style(ds))
        ax_p.loglog(*_positive(t, np.asarray(ds["sigma_p2"])), label=label_of(ds), color=c, **_style(ds))
    ax_v.set_xlabel("t [T0]")
    ax_v.set_ylabel(r"$\sigma_V^2$ [R0$^6$]")
    ax_p.set_xlabel("t [T0]")
    ax_p.set_ylabel(r"$\sigma_P^2$ [$(\gamma/R_0)^2$]")
    ax_v.legend(fontsize="small")
    return _save(fig, out)


def plot_fractions(ds: Any, out: str | os.PathLike[str] | None = None) -> Any:
    """Fractions of advancing, pinned and receding bridges against t (log t)."""
    fig, (ax,) = _figure()
    t = np.asarray(ds["time"])
    m = t > 0
    for key, lab in (("fraction_advancing", "advancing"), ("fraction_pinned", "pinned"),
                     ("fraction_receding", "receding")):
        ax.semilogx(t[m], np.asarray(ds[key])[m], label=lab)
    ax.set_xlabel("t [T0]")
    ax.set_ylabel("fraction of bridges")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(label_of(ds))
    ax.legend(fontsize="small")
    return _save(fig, out)


def plot_volume_pdfs(ds: Any, out: str | os.PathLike[str] | None = None) -> Any:
    """PDF of bridge volumes at the stored PDF times (log-log)."""
    fig, (ax,) = _figure()
    v = np.asarray(ds["volume"])
    for k, tp in enumerate(np.asarray(ds["pdf_time"])):
        ax.loglog(*_positive(v, np.asarray(ds["volume_pdf"])[k]), marker=".", label=f"t = {tp:.3g} T0")
    ax.set_xlabel(r"V [R0$^3$]")
    ax.set_ylabel(r"PDF [R0$^{-3}$]")
    ax.set_title(label_of(ds))
    ax.legend(fontsize="small")
    return _save(fig, out)


def plot_theta_vs_volume(ds: Any, out: str | os.PathLike[str] | None = None) -> Any:
    """Mean contact angle of the bridges against their volume at the PDF times."""
    fig, (ax,) = _figure()
    v = np.asarray(ds["volume"])
    th = np.asarray(ds["theta_vs_V"])
    for k, tp in enumerate(np.asarray(ds["pdf_time"])):
        m = np.isfinite(th[k])  # NaN marks empty bins
        ax.semilogx(v[m], np.degrees(th[k][m]), marker=".", label=f"t = {tp:.3g} T0")
    for key in ("theta_r", "theta_a"):
        if key in ds.attrs:
            ax.axhline(math.degrees(float(ds.attrs[key])), color="0.6", lw=0.8)
    ax.set_xlabel(r"V [R0$^3$]")
    ax.set_ylabel(r"$\langle\theta\rangle$ [deg]")
    ax.set_title(label_of(ds))
    ax.legend(fontsize="small")
    return _save(fig, out)


def plot_binned_relaxation(datasets: Sequence[Any], out: str | os.PathLike[str] | None = None) -> Any:
    """Mean volume of each initial-volume bin against t (NW dashed, MF solid)."""
    fig, (ax,) = _figure()
    for ds in datasets:
        t = np.asarray(ds["time"])
        m = t > 0
        bm = np.asarray(ds["binned_mean_V"])
        for j in range(bm.shape[1]):
            ax.semilogx(t[m], bm[m, j], color=f"C{j % 10}", **_style(ds),
                        label=label_of(ds) if j == 0 else None)
    ax.set_xlabel("t [T0]")
    ax.set_ylabel(r"$\langle V\rangle_{\rm bin}$ [R0$^3$]")
    ax.legend(fontsize="small")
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

    Needs at least two such points; the exponent's standard error is 0 with two.
    """
    xa, ya = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    m = (xa > 0) & (ya > 0) & np.isfinite(xa) & np.isfinite(ya)
    n = int(m.sum())
    if n < 2:
        raise DomainError(f"power-law fit needs >= 2 points with x > 0 and y > 0, got {n}")
    lx, ly = np.log(xa[m]), np.log(ya[m])
    A = np.vstack([np.ones(n), lx]).T
    coef, *_ = np.linalg.lstsq(A, ly, rcond=None)
    stderr = 0.0
    if n > 2:
        resid = ly - A @ coef
        s2 = float(resid @ resid) / (n - 2)
        stderr = math.sqrt(s2 / float(((lx - lx.mean()) ** 2).sum()))
    return PowerLawFit(prefactor=float(math.exp(coef[0])), exponent=float(coef[1]),
                       exponent_stderr=stderr, n_points=n)


def plot_sweep(dtheta_deg: Sequence[float], sigma_v2_late: Sequence[float],
               fit: PowerLawFit | None = None, out: str | os.PathLike[str] | None = None) -> Any:
    """Late-time sigma_v^2 against dtheta on log-log axes, with the fitted power law."""
    fig, (ax,) = _figure()
    x, y = np.asarray(dtheta_deg, float), np.asarray(sigma_v2_late, float)
    xp, yp = _positive(x, y)
    ax.loglog(xp, yp, "o", label="simulation")
    if fit is not None and xp.size:
        xx = np.geomspace(xp.min(), xp.max(), 50)
        ax.loglog(xx, fit(xx), "-", label=(f"fit $\\propto\\Delta\\theta^{{{fit.exponent:.2f}"
                                           f"\\pm{fit.exponent_stderr:.2f}}}$"))
    ax.set_xlabel(r"$\Delta\theta$ [deg]")
    ax.set_ylabel(r"$\sigma_V^2(t\to\infty)$ [R0$^6$]")
    ax.legend(fontsize="small")
    return _save(fig, out)


def plot_standard(datasets: Sequence[Any], out_dir: str | os.PathLike[str],
                  prefix: str = "") -> list[Path]:
    """Draw all standard figures of the given runs into ``out_dir``; returns the PNG paths.

    Variances and binned relaxation overlay all runs; fractions, PDFs and
    <theta>(V) are drawn per run (suffix = run index when several).
    """
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    paths = [d / f"{prefix}variances.png", d / f"{prefix}binned_relaxation.png"]
    plot_variances(datasets, paths[0])
    plot_binned_relaxation(datasets, paths[1])
    for i, ds in enumerate(datasets):
        sfx = f"_{i}" if len(datasets) > 1 else ""
        for name, fn in (("fractions", plot_fractions), ("volume_pdfs", plot_volume_pdfs),
                         ("theta_vs_volume", plot_theta_vs_volume)):
            p = d / f"{prefix}{name}{sfx}.png"
            fn(ds, p)
            paths.append(p)
    return paths
