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
    fig, ax = plt.subplots(figsize=(6.0, 4.5), constrained_layout=True)
    for th, ls, name in ((theta_a, "--", "advancing"), (theta_r, ":", "receding")):
        Pb = np.array([advancing_state(tab, v, S, xi, th)[1] for v in vv])
        ax.plot(vv, Pb, ls, color="0.4", lw=1.0,
                label=rf"sliding, $\theta_{{{name[0]}}}={np.degrees(th):.0f}^\circ$ ({name})")
    colours = {ADVANCING: "tab:red", PINNED: "tab:green", RECEDING: "tab:blue"}
    names = {ADVANCING: "advancing", PINNED: "pinned", RECEDING: "receding"}
    mode = res["mode"]
    # Draw consecutive runs of one mode as one line so the path reads as a loop.
    start = 0
    seen = set()
    for k in range(1, len(V) + 1):
        if k == len(V) or mode[k] != mode[start]:
            m = int(mode[start])
            sl = slice(max(start - 1, 0), k)
            ax.plot(V[sl], res["P"][sl], "-", color=colours[m], lw=2.0,
                    label=None if m in seen else names[m])
            seen.add(m)
            start = k
    ax.set_xscale("log")
    ax.set_xlabel(r"bridge volume $V$ [$R_0^3$]")
    ax.set_ylabel(r"capillary pressure $P$ [$\gamma/R_0$]")
    ax.set_title(rf"one bridge through a volume cycle, $S={S:g}\,R_0$, "
                 rf"$\Delta\theta={np.degrees(theta_a - theta_r):.0f}^\circ$")
    ax.legend(fontsize=8)
    return fig
