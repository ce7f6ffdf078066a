"""Redraw pdfs_theta_modes_<model>_dtheta<d>.png from the result files of run.py alone."""

from __future__ import annotations

import argparse
from pathlib import Path

from pendular.analysis.setup_a import plot_pdfs_theta_modes
from pendular.io.results import open_results

HERE = Path(__file__).resolve().parent


def main(argv: list[str] | None = None) -> list[Path]:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out-dir", default=str(HERE / "results"))
    args = ap.parse_args(argv)
    out = Path(args.out_dir)
    return [plot_pdfs_theta_modes(open_results(f), out / f"pdfs_theta_modes_{f.stem}.png")
            for f in sorted(out.glob("*_dtheta*.nc"))]


if __name__ == "__main__":
    print(main())
