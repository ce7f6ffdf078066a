"""Paper Fig. 2: the P-V diagram of one bridge with advancing, receding and pinned branches.

Usage: python run.py [--dtheta 25] [--out-dir results] [--figure PATH]
Writes pv_cycle.json (the driven path and the branch end points) and the figure
(default docs/figures/fig2_pv_diagram.png is written only with --figure).
"""

from __future__ import annotations

import argparse
import json
import math
import tomllib
from pathlib import Path

import numpy as np

from pendular.analysis.cycle import cycle_figure, volume_cycle
from pendular.analysis.plots import save_figure
from pendular.bridge.tables import get_table
from pendular.io.atomic import atomic_write

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dtheta", type=float, default=None, help="theta_a - theta_r [deg] (override config)")
    ap.add_argument("--out-dir", default=str(HERE / "results"))
    ap.add_argument("--figure", default=None, help="figure path (default OUT_DIR/pv_diagram.png)")
    args = ap.parse_args(argv)
    cfg = tomllib.loads((HERE / "cycle.toml").read_text())
    r = math.radians(cfg["theta_r_deg"])
    a = r + math.radians(args.dtheta) if args.dtheta is not None else math.radians(cfg["theta_a_deg"])
    tab = get_table(progress=False)
    res = volume_cycle(tab, r, a, S=cfg["S"], v_min=cfg["v_min"], v_max=cfg["v_max"], n=cfg["n"])
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig = cycle_figure(tab, res, r, a, S=cfg["S"])
    path = save_figure(fig, args.figure or out / "pv_diagram.png", dpi=120)
    mode = res["mode"]
    switches = np.flatnonzero(np.diff(mode) != 0) + 1
    result = {"theta_r_deg": math.degrees(r), "theta_a_deg": math.degrees(a), "S": cfg["S"],
              "v_min": cfg["v_min"], "v_max": cfg["v_max"], "figure": str(path),
              "mode_switches": [{"V": float(res["V"][k]), "P": float(res["P"][k]), "to_mode": int(mode[k])}
                                for k in switches],
              "P_range": [float(res["P"].min()), float(res["P"].max())]}
    atomic_write(out / "pv_cycle.json", lambda fh: fh.write(json.dumps(result, indent=1).encode()))
    return result


if __name__ == "__main__":
    main()
