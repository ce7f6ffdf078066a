"""One bridge through a volume cycle: the hysteresis loop in the P-V plane.

This is the paper's Fig. 2 (schematic there) computed from the bridge table:
advancing and receding sliding branches P(V, S, theta_a), P(V, S, theta_r),
joined by steep pinned branches P~(V, S, beta) at fixed filling angle.
"""

from __future__ import annotations

import numpy as np

from pendular.hysteresis import ADVANCING, PINNED, RECEDING, drive_bridge


def volume_cycle(tab, theta_r: float, theta_a: float, *, S: float = 0.0, xi: float = 1.0,
                 v_min: float = 0.005, v_max: float = 0.05, n: int = 400) -> dict:
    """Drive a bridge v_min -> v_max -> v_min -> v_mid -> v_min (log-spaced legs).

    Angles in radians, volumes in R0^3. Returns the arrays of
    :func:`pendular.hysteresis.drive_bridge` (V, P, beta, theta, mode).
    """
    if not 0 < v_min < v_max:
        from pendular.errors import DomainError

        raise DomainError(f"need 0 < v_min < v_max, got v_min = {v_min!r}, v_max = {v_max!r}")
    v_mid = np.sqrt(v_min * v_max)
    legs = [
        np.geomspace(v_min, v_max, n),
        np.geomspace(v_max, v_min, n)[1:],
        np.geomspace(v_min, v_mid, n // 2)[1:],
        np.geomspace(v_mid, v_min, n // 2)[1:],
    ]
    return drive_bridge(tab, np.concatenate(legs), S, xi, theta_r=theta_r, theta_a=theta_a)


def cycle_figure(tab, res: dict, theta_r: float, theta_a: float, *, S: float = 0.0, xi: float = 1.0):
    """Figure of a volume cycle: the path coloured by mode over the two sliding branches."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from pendular.hysteresis import advancing_state

    V = res["V"]
    vv = np.geomspace(V.min(), V.max(), 200)
    fig, ax = plt.subplots(figsize=(6.5, 4.8), constrained_layout=True)
    colours = {ADVANCING: "tab:red", PINNED: "tab:green", RECEDING: "tab:blue"}
    names = {ADVANCING: "advancing (sliding at $\\theta_a$)", PINNED: "pinned (fixed $\\beta$)",
             RECEDING: "receding (sliding at $\\theta_r$)"}
    mode = res["mode"]
    P = res["P"]
    # the driven path: thick, under the reference branches; consecutive runs of one mode as one line
    start = 0
    seen = set()
    for k in range(1, len(V) + 1):
        if k == len(V) or mode[k] != mode[start]:
            m = int(mode[start])
            sl = slice(max(start - 1, 0), k)
            ax.plot(V[sl], P[sl], "-", color=colours[m], lw=3.5, alpha=0.55, zorder=2,
                    label=None if m in seen else f"path: {names[m]}")
            seen.add(m)
            # one arrow in the middle of each run, pointing the way the volume is driven
            mid = (sl.start + k) // 2
            if 0 < mid < len(V) - 1 and k - sl.start > 6:
                ax.annotate("", xy=(V[mid + 1], P[mid + 1]), xytext=(V[mid - 1], P[mid - 1]),
                            arrowprops={"arrowstyle": "-|>", "color": colours[m], "lw": 1.5,
                                        "mutation_scale": 16}, zorder=6)
            start = k
    for th, ls, name in ((theta_a, (0, (5, 2)), "a"), (theta_r, (0, (1, 1.5)), "r")):
        Pb = np.array([advancing_state(tab, v, S, xi, th)[1] for v in vv])
        ax.plot(vv, Pb, ls=ls, color="k", lw=1.0, zorder=5,
                label=rf"sliding branch $\theta_{name}={np.degrees(th):.0f}^\circ$ (reference)")
    ax.set_xscale("log")
    ax.set_xlabel(r"bridge volume $V$ [$R_0^3$]")
    ax.set_ylabel(r"capillary pressure $P$ [$\gamma/R_0$]")
    ax.set_title(rf"one bridge, volume cycle {V.min():.3g} → {V.max():.3g} → {V.min():.3g} → "
                 rf"{np.sqrt(V.min() * V.max()):.3g} → {V.min():.3g} $R_0^3$" + "\n"
                 rf"touching unit beads $S={S:g}\,R_0$, $\theta_r={np.degrees(theta_r):.0f}^\circ$, "
                 rf"$\Delta\theta={np.degrees(theta_a - theta_r):.0f}^\circ$ (from the bridge table)",
                 fontsize=9)
    h, lab = ax.get_legend_handles_labels()
    rank = ["advancing", "pinned", "receding", "theta_a", "theta_r"]
    order = sorted(range(len(lab)), key=lambda i: next((k for k, w in enumerate(rank) if w in lab[i]), 9))
    ax.legend([h[i] for i in order], [lab[i] for i in order], fontsize=7)
    return fig
