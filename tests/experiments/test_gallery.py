"""The gallery keeps the entries of experiments beyond the paper's figures (make_gallery regenerates it)."""

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _make_gallery():
    spec = importlib.util.spec_from_file_location("make_gallery", ROOT / "experiments" / "gallery" / "make_gallery.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_every_experiment_entry_is_in_the_gallery_and_its_figure_exists():
    entries = _make_gallery().beyond_the_paper()
    blocks = [e for e in entries if e]
    assert blocks, "no experiments/*/gallery_entry.md found"
    gallery = (ROOT / "docs" / "gallery.md").read_text()
    for block in blocks:
        assert block in gallery, f"docs/gallery.md lacks the entry starting {block[:60]!r}"
        for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", block):
            assert (ROOT / "docs" / link).is_file(), f"gallery entry links a missing figure {link}"
