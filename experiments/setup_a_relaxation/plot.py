"""Redraw binned_relaxation.png from the result files of run.py alone."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from pendular.analysis.setup_a import plot_binned_relaxation
from pendular.io.results import open_results

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out-dir", default=str(HERE / "results"))
    args = ap.parse_args(argv)
    out = Path(args.out_dir)
    runs: dict[float, dict] = {}
    for f in sorted(out.glob("*_dtheta*.nc")):
        m = re.fullmatch(r"(network|meanfield)_dtheta([0-9.]+)\.nc", f.name)
        if m:
            runs.setdefault(float(m.group(2)), {})[m.group(1)] = open_results(f)
    return plot_binned_relaxation(runs, out / "binned_relaxation.png")


if __name__ == "__main__":
    print(main())
