"""The paper's set-up B figures (Figs. 6 and 7) from results Datasets.

Fig. 6: sigma_p^2(t) and sigma_v^2(t), network vs mean field, dtheta = 0 and 25 deg, with
linear early-time insets. Fig. 7: sigma_v^2(t) for several dtheta and, inset, the plateau
sigma_v^2(inf) against dtheta with the fitted power law and a dtheta^3 guide. Values below
the integrator's noise floor (:func:`pendular.analysis.plots.noise_floor`) are drawn faint over a
grey band. Times T0, volumes R0^3, pressures gamma/R0, angles degrees on axes.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from pendular.analysis.claims import fit_power_law_se, plateau
from pendular.analysis.plots import (_above_below, _colours, _common_title, _figure, _floor_band, _order,
                                     _save, _style, degree_ticks, label_of, noise_floor)

__all__ = ["plot_fig6", "plot_fig7", "sweep_table"]


def plot_fig6(datasets: Sequence[Any], out: str | os.PathLike[str] | None = None,
              early: float | None = None) -> Any:
    """sigma_p^2 (left) and sigma_v^2 (right) against t, log-log, NW dashed / MF solid, colour by dtheta;
    insets: the same on linear axes for t <= ``early`` (default: the time sigma_v^2 of the first run has
    lost half its initial value)."""
    fig, (ax_p, ax_v) = _figure(2, width=6.0, height=4.6)
    cols = _colours(datasets)
    fv = max(noise_floor(ds)[0] for ds in datasets)
    fp = max(noise_floor(ds)[1] for ds in datasets)
    if early is None:
        d0 = datasets[0]
        v = d0["sigma_v2"].values
        early = float(d0["time"].values[int(np.argmax(v < 0.5 * v[0]))])
    insets = [ax.inset_axes([0.08, 0.08, 0.42, 0.38]) for ax in (ax_p, ax_v)]
    for i in _order(datasets):
        ds, c = datasets[i], cols[i]
        t = ds["time"].values
        for ax, ins, name, f in ((ax_p, insets[0], "sigma_p2", fp), (ax_v, insets[1], "sigma_v2", fv)):
            y = ds[name].values
            _above_below(ax, t, y, f, color=c, label=label_of(ds), **_style(ds))
            # sigma_p^2 from the first output on: at t = 0 the tiniest draws' pressures dominate it
            m = (t <= early) & ((t > 0) if name == "sigma_p2" else True)
            ins.plot(t[m], y[m], color=c, lw=1.0, **_style(ds))
    for ax, ins, f, lab in ((ax_p, insets[0], fp, r"$\sigma_P^2$ [$(\gamma/R_0)^2$]"),
                            (ax_v, insets[1], fv, r"$\sigma_V^2$ [$R_0^6$]")):
        _floor_band(ax, f, "below integrator resolution")
        ax.set_xlabel("t [T0]")
        ax.set_ylabel(lab)
        ins.set_title(f"linear axes, t ≤ {early:.2g} T0" + (" (t > 0)" if ax is ax_p else ""), fontsize=6)
        ins.tick_params(labelsize=5)
        ins.ticklabel_format(style="sci", scilimits=(-2, 2))
        ins.xaxis.get_offset_text().set_fontsize(5)
        ins.yaxis.get_offset_text().set_fontsize(5)
    fig.legend(*ax_v.get_legend_handles_labels(), loc="outside lower center", ncol=5, fontsize="x-small")
    fig.suptitle("set-up B: " + _common_title(datasets), fontsize="small")
    return _save(fig, out)


def sweep_table(datasets: Sequence[Any], tol: float = 0.01) -> dict[str, Any]:
    """Plateau check of sigma_v^2 for each run (late slope over the last decade) and the power-law fit of
    the plateaus against dtheta over the runs with dtheta > 0 that reached theirs (>= 3 needed)."""
    rows = []
    for ds in sorted(datasets, key=lambda d: float(d.attrs["dtheta_deg"])):
        p = plateau(ds, "sigma_v2", tol=tol)
        rows.append({"dtheta_deg": round(float(ds.attrs["dtheta_deg"]), 6), "sigma_v2_end": p.value,
                     "late_slope": p.late_slope, "plateau": bool(p.reached), "late_spread": p.spread,
                     "below_floor": bool(p.value < noise_floor(ds)[0])})
    use = [r for r in rows if r["dtheta_deg"] > 0 and r["plateau"] and not r["below_floor"]]
    out: dict[str, Any] = {"runs": rows, "plateau_tol": tol}
    try:
        out["fit"] = fit_power_law_se([r["dtheta_deg"] for r in use], [r["sigma_v2_end"] for r in use])
    except ValueError as exc:
        out["fit"] = None
        out["fit_error"] = str(exc)
    return out


def plot_fig7(datasets: Sequence[Any], out: str | os.PathLike[str] | None = None,
              table: dict[str, Any] | None = None) -> Any:
    """sigma_v^2(t) for each dtheta (legend sorted, noise floor marked) and, inset, sigma_v^2(inf) against
    dtheta (filled: plateau reached; open: not yet) with the fit and a dtheta^3 guide."""
    table = table or sweep_table(datasets)
    fig, (ax,) = _figure(width=7.0, height=5.0)
    cols = _colours(datasets)
    fv = max(noise_floor(ds)[0] for ds in datasets)
    for i in _order(datasets):
        ds = datasets[i]
        _above_below(ax, ds["time"].values, ds["sigma_v2"].values, fv, color=cols[i], label=label_of(ds),
                     **_style(ds))
    _floor_band(ax, fv, "below integrator resolution")
    ax.set_xlabel("t [T0]")
    ax.set_ylabel(r"$\sigma_V^2$ [$R_0^6$]")
    ax.legend(fontsize="x-small", loc="upper right", ncol=3)   # above the plateaus
    ins = ax.inset_axes([0.12, 0.12, 0.40, 0.32])   # bottom left, clear of the dtheta = 0 tail
    rows = [r for r in table["runs"] if r["dtheta_deg"] > 0 and not r["below_floor"]]
    x = np.array([r["dtheta_deg"] for r in rows])
    y = np.array([r["sigma_v2_end"] for r in rows])
    ok = np.array([r["plateau"] for r in rows], bool)
    if x.size:
        ins.loglog(x[ok], y[ok], "o", color="C0", ms=4, label="plateau")
        if (~ok).any():
            ins.loglog(x[~ok], y[~ok], "o", mfc="none", color="C0", ms=4, label="no plateau yet")
        xx = np.geomspace(x.min(), x.max(), 30)
        f = table.get("fit")
        if f:
            ins.loglog(xx, f["prefactor"] * xx ** f["exponent"], "-", color="C1", lw=1,
                       label=rf"fit $\Delta\theta^{{{f['exponent']:.2f}\pm{f['exponent_se']:.2f}}}$")
        k = float(np.exp(np.mean(np.log(y) - 3 * np.log(x))))
        ins.loglog(xx, k * xx ** 3, ":", color="0.3", lw=1, label=r"$\propto\Delta\theta^3$")
        degree_ticks(ins, x)
        ins.legend(fontsize=5)
    ins.set_xlabel(r"$\Delta\theta$ [deg]", fontsize=6)
    ins.set_ylabel(r"$\sigma_V^2(\infty)$", fontsize=6)
    ins.tick_params(labelsize=5)
    ax.set_title("set-up B: " + _common_title(datasets), fontsize="x-small")
    return _save(fig, out)
