"""mkdocs hook: fill docs/config.md with the configuration schema of the checkout being built.

The page holds the marker ``<!-- pendular:config-schema -->``; it is replaced by
``pendular.config.schema_markdown()``, so the page lists exactly the keys the code accepts.
The checkout's ``src/`` is put first on ``sys.path``, so the page never describes another
installed copy of pendular.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

MARKER = "<!-- pendular:config-schema -->"
SRC = Path(__file__).resolve().parents[2] / "src"


def _schema() -> str:
    if str(SRC) not in sys.path:
        sys.path.insert(0, str(SRC))
    return importlib.import_module("pendular.config").schema_markdown()


def on_page_markdown(markdown: str, page, config, files) -> str:
    if page.file.src_uri != "config.md":
        return markdown
    if MARKER not in markdown:
        raise RuntimeError(f"docs/config.md lost its marker {MARKER}")
    return markdown.replace(MARKER, _schema())
