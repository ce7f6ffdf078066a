"""The figure of the shaking-period experiment (reads results/*.json and *.npz of run.py).

Left: the bridge-volume PDF after shaking and settling (V / <V>, log-spaced bins) for each
period / T0, with hysteresis (solid) and without (dashed), the paper's model (flow = none) in
black, and the PDF's floor (one bridge in a bin, for the bed with the most bridges: the lowest
floor): no curve can go below it, the empty bins are not drawn. Right: sigma_v^2 / <V>^2 against period / T0 for both
hysteresis cases with their sampling error (bootstrap over the bridges of the bed, one standard
error), the paper's model as a horizontal line (its limit period / T0 -> 0). Writes
docs/figures/shaking_period.png and results/table.md (the README's table).

    python plot.py [--results results] [--out ../../docs/figures/shaking_period.png]
"""

from __future__ import annotations

import argparse
import io
import json
from pathlib import Path

import numpy as np

from pendular.io.atomic import atomic_write

HERE = Path(__file__).resolve().parent
OUT = HERE.parents[1] / "docs" / "figures" / "shaking_period.png"


def load(results: Path) -> list[dict]:
    """The summary rows with their volumes (key "V"), the paper's model first, then by (dtheta, ratio)."""
    rows = []
    for p in sorted(results.glob("*.json")):
        row = json.loads(p.read_text())
        npz = p.with_suffix(".npz")
        if not npz.exists():
            continue
        with np.load(npz) as z:
            row["V"] = z["V"]
            vmin = float(row["config"]["v_new"]) * z["xi"] ** 3
            # within 10 % of the formation volume: new bridges not (much) filled by the flow
            row["near_v_new"] = float(np.mean(np.abs(z["V"] / vmin - 1.0) <= 0.1))
            row["sigma_v2_se"] = spread_error(np.asarray(z["V"], dtype=float))
        rows.append(row)
    rows.sort(key=lambda r: (r["flow"] != "none", -(r["dtheta_deg"] or 0), r["flow_every"], r["period_over_T0"]))
    return rows


def pdf(V: np.ndarray, edges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Density of V / <V> on ``edges`` (normalised over all bridges; NaN in empty bins) and the bin centres."""
    x = V / V.mean()
    h, _ = np.histogram(x, bins=edges)
    d = h / (x.size * np.diff(edges))
    return np.where(h > 0, d, np.nan), np.sqrt(edges[1:] * edges[:-1])     # empty bins not drawn


#: bootstrap resamples for the sampling error of sigma_v^2 / <V>^2 (seeded: the figure is reproducible)
N_BOOT = 400
BOOT_SEED = 20261217


def spread_error(V: np.ndarray, n_boot: int = N_BOOT, seed: int = BOOT_SEED) -> float:
    """Standard error of sigma_v^2 / <V>^2 of the bridges V, by bootstrap over the bridges.

    The bridges of one bed are not independent (they share beads and liquid), so this is the
    sampling error of a bed of this size, not the scatter between seeds.
    """
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, V.size, size=(n_boot, V.size))
    s = V[idx]
    return float(np.std(s.var(axis=1) / s.mean(axis=1) ** 2, ddof=1))


def table(rows: list[dict]) -> str:
    """Markdown table of the sweep (one line per bed)."""
    head = ("| period / T0 | Delta theta [deg] | flow_every | bridges | sigma_v^2/<V>^2 | KS to exp. | "
            "at v_new | within 10 % of v_new | <theta> [deg] | flow time [T0] | ruptured by flow | held bridge-segments |"
            " flow steps | wall [s] |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        st = r["stats"]
        ratio = "paper (flow none)" if r["flow"] == "none" else f"{r['period_over_T0']:.0e}"
        dth = "-" if r["dtheta_deg"] is None else f"{r['dtheta_deg']:g}"
        lines.append(f"| {ratio} | {dth} | {r['flow_every'] if r['flow'] != 'none' else '-'} | {r['n_bridges']} | "
                     f"{r['sigma_v2_rel']:.3f} +- {r['sigma_v2_se']:.3f} | {r['ks_exponential']:.3f} | "
                     f"{r['fraction_at_formation_volume']:.3f} | {r['near_v_new']:.3f} | {r['theta_mean_deg']:.1f} | "
                     f"{st.get('flow_time_T0', 0.0):.2e} | {st.get('n_ruptured_flow', 0)} | {st.get('n_held', 0)} | "
                     f"{st.get('flow_steps', 0)} | {st['wall_s']:.0f} |")
    return head + "\n".join(lines) + "\n"


def plot(rows: list[dict], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import LogLocator, NullFormatter

    paper = [r for r in rows if r["flow"] == "none"]
    main = [r for r in rows if r["flow"] == "coupled" and r["flow_every"] == 10]
    ratios = sorted({r["period_over_T0"] for r in main})
    cmap = plt.get_cmap("viridis")
    colour = {q: cmap(k / max(1, len(ratios) - 1)) for k, q in enumerate(ratios)}
    edges = np.geomspace(1e-3, 20.0, 36)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 7.6))
    for r in paper:
        p, c = pdf(r["V"], edges)
        ax1.plot(c, p, "k-", lw=2.2, label="paper model (no flow while shaken)")
    for r in main:
        p, c = pdf(r["V"], edges)
        hyst = r["dtheta_deg"] > 0
        ax1.plot(c, p, "-" if hyst else "--", color=colour[r["period_over_T0"]], lw=1.4,
                 label=f"period/T0 = {r['period_over_T0']:.0e}, " + (f"$\\Delta\\theta$ = {r['dtheta_deg']:g}$^\\circ$"
                                                                   if hyst else "no hysteresis"))
    x = np.geomspace(1e-3, 20.0, 200)
    ax1.plot(x, np.exp(-x), ":", color="grey", lw=1.2, label="exp(-V/<V>)")
    # the PDF's floor: one bridge in a bin of the bed with the most bridges (fewer bridges: higher)
    n_max = max(r["V"].size for r in paper + main)
    c = np.sqrt(edges[1:] * edges[:-1])
    ax1.plot(c, 1.0 / (n_max * np.diff(edges)), "-", color="lightgrey", lw=3, zorder=0,
             label=f"floor: one bridge per bin (N = {n_max})")
    for ax in (ax1,):
        ax.xaxis.set_major_locator(LogLocator(base=10, numticks=20))
        ax.xaxis.set_minor_locator(LogLocator(base=10, subs=np.arange(2, 10), numticks=20))
        ax.xaxis.set_minor_formatter(NullFormatter())
    ax1.set_xscale("log")
    ax1.set_yscale("log")
    ax1.set_xlim(1e-3, 20.0)
    ax1.set_ylim(1e-3, 1e2)
    ax1.set_xlabel("V / <V>")
    ax1.set_ylabel("PDF of V / <V>")
    ax1.set_title("bridge volumes after shaking and settling")
    ax1.legend(fontsize=6.5, ncol=3, loc="upper left", bbox_to_anchor=(0.0, -0.13))
    for dth, style, name in ((25.0, "o-", "$\\Delta\\theta$ = 25$^\\circ$ ($\\theta_r$ = 7$^\\circ$)"),
                             (0.0, "s--", "no hysteresis ($\\theta_r$ = $\\theta_a$)")):
        sel = sorted((r for r in main if r["dtheta_deg"] == dth), key=lambda r: r["period_over_T0"])
        if sel:
            ax2.errorbar([r["period_over_T0"] for r in sel], [r["sigma_v2_rel"] for r in sel],
                         yerr=[r["sigma_v2_se"] for r in sel], fmt=style, capsize=2, label=name)
    conv = sorted((r for r in rows if r["flow"] == "coupled" and r["flow_every"] != 10),
                  key=lambda r: r["flow_every"])
    for r in conv:
        ax2.plot([r["period_over_T0"]], [r["sigma_v2_rel"]], "x", ms=8,
                 label=f"flow_every = {r['flow_every']} ($\\Delta\\theta$ = {r['dtheta_deg']:g}$^\\circ$)")
    for r in paper:
        ax2.axhline(r["sigma_v2_rel"], color="k", lw=1.5, label="paper model (period/T0 -> 0)")
    ax2.axhline(1.0, color="grey", ls=":", lw=1.2, label="exponential PDF (= 1)")
    ax2.axvline(0.02 / 2.1e5, color="tab:red", lw=1.0, ls="-.", label="the paper's set-up A (T0 = 2.1e5 s, 50 Hz)")
    ax2.set_xscale("log")
    ax2.xaxis.set_major_locator(LogLocator(base=10, numticks=20))
    ax2.xaxis.set_minor_locator(LogLocator(base=10, subs=np.arange(2, 10), numticks=20))
    ax2.xaxis.set_minor_formatter(NullFormatter())
    ax2.set_xlabel("shaking period / T0")
    ax2.set_ylabel("$\\sigma_v^2 / \\langle V\\rangle^2$ after settling (bars: bootstrap s.e.)")
    ax2.set_yscale("log")
    ax2.set_ylim(3e-3, 2.0)
    ax2.set_title("volume spread against the shaking period")
    ax2.legend(fontsize=7.5)
    c0 = (paper or main)[0]["config"]
    dths = sorted({r["dtheta_deg"] for r in main}, reverse=True)
    fig.suptitle(f"Set-up A shaken with flow: {c0['n_beads']} beads, r_pol = {c0['r_pol']}, W = {c0['W']}, "
                 f"$\\Gamma$ = {c0['gamma']:g}, {c0['frequency_hz']:g} Hz, {c0['cycles']} periods, "
                 f"{c0['steps_per_cycle']} CD steps/period, seed {c0['seed']}\n"
                 f"flow (network model, RKC, rtol 1e-4) every {c0['flow_every']} CD steps while shaken and settling; "
                 f"$\\theta_a$ = {c0['theta_a_deg']:g}$^\\circ$, "
                 f"$\\Delta\\theta$ = {', '.join(f'{d:g}' for d in dths)}$^\\circ$; v_new = {c0['v_new']:g}; "
                 f"period / T0 = {min(ratios):.0e} ... {max(ratios):.0e}",
                 fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=130)
    plt.close(fig)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out, lambda f: f.write(buf.getvalue()))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", type=Path, default=HERE / "results")
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args(argv)
    rows = load(a.results)
    plot(rows, a.out)
    text = table(rows)
    atomic_write(a.results / "table.md", lambda f: f.write(text.encode()))
    print(text)


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
