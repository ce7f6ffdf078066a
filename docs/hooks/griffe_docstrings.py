"""Griffe extension: render pendular's plain-text docstrings as Markdown, without editing them.

The docstrings are written for ``help()``. They use Sphinx roles (``:class:`X```),
``name : description`` parameter lists without section headers, and math such as ``<V>``
or ``S*``, which Markdown would read as an HTML tag or as emphasis. This extension changes
only the text handed to mkdocstrings, never the source:

* Sphinx roles become code spans (``:class:`~a.B``` becomes ```B```);
* ``<``, and ``*`` that is not an ``*emphasis*``, are escaped outside code spans;
* a ``name : description`` list (in a docstring without numpy section underlines) becomes
  a Markdown list, with blank lines around it, so its items do not run together.
"""

from __future__ import annotations

import re

import griffe

ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|data|attr|exc|obj|const):`(~?)([^`]+)`")
CODE = re.compile(r"(`+)(.+?)\1")
ITEM = re.compile(r"^([A-Za-z_]\w*(?:, [A-Za-z_]\w*)*) : (.*)$")
EMPHASIS = re.compile(r"(?<![\w*])\*(\w(?:[^*\n]*?\w)?)\*(?![\w*])")
UNDERLINE = re.compile(r"^\s*-{3,}\s*$", re.M)


def _role(m: re.Match) -> str:
    target = m.group(2)
    return f"`{target.rsplit('.', 1)[-1] if m.group(1) else target}`"


def _escape_text(text: str) -> str:
    """Escape ``<``, and every ``*`` that is not part of an ``*emphasis*``."""
    out, pos = [], 0
    for m in EMPHASIS.finditer(text):
        out.append(text[pos:m.start()].replace("<", "&lt;").replace("*", r"\*"))
        out.append("*" + m.group(1).replace("<", "&lt;") + "*")
        pos = m.end()
    out.append(text[pos:].replace("<", "&lt;").replace("*", r"\*"))
    return "".join(out)


def _escape(line: str) -> str:
    """Escape ``<`` and stray ``*`` outside code spans."""
    out, pos = [], 0
    for m in CODE.finditer(line):
        out.append(_escape_text(line[pos:m.start()]))
        out.append(m.group(0))
        pos = m.end()
    out.append(_escape_text(line[pos:]))
    return "".join(out)


def to_markdown(text: str) -> str:
    lines = [_escape(ROLE.sub(_role, line)) for line in text.splitlines()]
    if UNDERLINE.search(text):      # a numpy-style docstring: griffe parses its sections
        return "\n".join(lines)
    out: list[str] = []
    in_list = False
    in_fence = False
    for line in lines:
        if line.lstrip().startswith("```"):
            in_fence = not in_fence
        m = None if in_fence else ITEM.match(line)
        if m:
            if not in_list and out and out[-1].strip():
                out.append("")
            out.append(f"- **{m.group(1)}**: {m.group(2)}")
            in_list = True
            continue
        if in_list and line.strip() and not line.startswith(" "):
            out.append("")
            in_list = False
        elif in_list and not line.strip():
            in_list = False
        out.append(line)
    return "\n".join(out)


class PlainDocstrings(griffe.Extension):
    """Rewrite every loaded docstring with :func:`to_markdown`."""

    def on_instance(self, *, obj: griffe.Object, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = to_markdown(obj.docstring.value)
