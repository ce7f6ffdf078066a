"""Redraw final_pdf_vs_rpol.png from the result files of run.py alone."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from pendular.analysis.setup_a import plot_final_pdf_vs_rpol
from pendular.io.results import open_results

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> Path:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out-dir", default=str(HERE / "results"))
    args = ap.parse_args(argv)
    out = Path(args.out_dir)
    runs = {float(m.group(1)): open_results(f) for f in sorted(out.glob("network_rpol*.nc"))
            if (m := re.fullmatch(r"network_rpol([0-9.]+)\.nc", f.name))}
    return plot_final_pdf_vs_rpol(runs, out / "final_pdf_vs_rpol.png")


if __name__ == "__main__":
    print(main())
