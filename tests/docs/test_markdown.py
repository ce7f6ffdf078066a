"""The documentation runs: the tutorials' Python code and the README's shell commands.

How the blocks are run (nothing is prepended, replaced or hidden):

* **Tutorials** (``docs/tutorials/*.md``, every file found): all ```` ```python ```` blocks of a
  page, concatenated in order, are one script, run by a fresh ``python`` subprocess. Its
  working directory is a temporary directory holding a symlink ``tests/data`` to the
  repository's ``tests/data``. A tutorial is written to run from the repository root and
  names its data relative to it (``tests/data/liggghts_pour.dump``), and it runs unchanged
  here; its output files (figures, run.nc) land in the temporary directory. The page's
  ```` ```bash ```` blocks then run in the same directory, by the rules below.
* **README.md**: every ```` ```bash ```` block, line by line in document order, in one
  temporary directory for the whole README, so a line may use a file an earlier line wrote.
  The directory holds symlinks ``tests/data``, ``experiments`` and ``benchmarks``.

  - Text after an unquoted ``#`` is a comment and is stripped.
  - A line is split at ``&&``. A command that starts with ``pendular`` or ``python`` is
    run by ``bash -o pipefail -c``, so ``a | b`` runs as a pipeline. A ``pip install``
    command is only parsed (``shlex`` and ``bash -n``), because CI performs the installs
    exactly as the README says. ``pytest`` is what CI itself runs, so it is not run here.
    Any other command fails the test: a new kind of command needs a decision, and it is
    never skipped silently.
  - A line whose comment is ``# not run by the tests: <reason>`` is skipped. The reason
    must be given. Keep these marks rare (very long runs only).

The commands run with the current environment: ``PATH`` starts with this interpreter's
directory, ``MPLBACKEND=Agg``, and ``PENDULAR_CACHE_DIR`` and ``PYTHONPATH`` are passed on.
Each command may take ``PENDULAR_DOCS_TIMEOUT`` seconds (default 600; a guard against hangs).
The documented budget is about 60 s a command: a slower one is reported as a warning (not a
failure, because a first run on a fresh install also compiles the kernels); make it cheaper
or mark it. Failures show the file, the block, the line and the tail of the output. The wall
time of every command is printed (``pytest -s``).
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("*.md"))
TIMEOUT = float(os.environ.get("PENDULAR_DOCS_TIMEOUT", "600"))
BUDGET = 60.0   # seconds a documented command should take (warned above; first runs also compile)
SKIP_MARK = "not run by the tests:"
RUN_PREFIXES = ("pendular", "python")

#: Data files that land with another branch of issue 10; a tutorial that needs one is skipped
#: (naming it) while it is absent. Remove an entry once the file is in the repository.
PENDING_DATA = {"tests/data/liggghts_pour.dump"}

pytestmark = pytest.mark.docs


@dataclass(frozen=True)
class Block:
    lang: str
    start: int          # 1-based line of the first code line in the Markdown file
    lines: tuple[str, ...]


def fenced_blocks(path: Path) -> list[Block]:
    """The fenced code blocks of a Markdown file, in order (fences of three or more backticks)."""
    blocks, lang, start, body, fence = [], None, 0, [], ""
    for no, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        m = re.match(r"^(`{3,})\s*([\w+-]*)", line)
        if lang is None and m:
            fence, lang, start, body = m.group(1), m.group(2).lower(), no + 1, []
        elif lang is not None and line.strip() == fence:
            blocks.append(Block(lang, start, tuple(body)))
            lang = None
        elif lang is not None:
            body.append(line)
    if lang is not None:
        raise AssertionError(f"{path.name}: code block opened at line {start - 1} is never closed")
    return blocks


def split_comment(line: str) -> tuple[str, str]:
    """(command, comment) split at the first ``#`` outside quotes that starts a word."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i].strip(), line[i + 1:].strip()
    return line.strip(), ""


def environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["MPLBACKEND"] = "Agg"
    return env


def tail(text: str, n: int = 40) -> str:
    return "\n".join(text.splitlines()[-n:])


def link_repo(dest: Path, names=("tests/data", "experiments", "benchmarks")) -> None:
    for name in names:
        target = ROOT / name
        link = dest / name
        if target.exists() and not link.exists():
            link.parent.mkdir(parents=True, exist_ok=True)
            link.symlink_to(target, target_is_directory=True)


def run_shell(cmd: str, cwd: Path) -> tuple[int, str, float]:
    t0 = time.perf_counter()
    try:
        p = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], cwd=cwd, env=environment(),
                           capture_output=True, text=True, timeout=TIMEOUT)
        return p.returncode, p.stdout + p.stderr, time.perf_counter() - t0
    except subprocess.TimeoutExpired as exc:
        out = (exc.stdout or b"").decode(errors="replace") + (exc.stderr or b"").decode(errors="replace")
        return 124, out + f"\n[killed after {TIMEOUT:g} s]", time.perf_counter() - t0


def bash_block_failures(md: Path, index: int, block: Block, cwd: Path) -> list[str]:
    """Run one bash block by the rules of the module docstring; the failures as messages."""
    failures = []
    for offset, raw in enumerate(block.lines):
        where = f"{md.name}, code block {index}, line {block.start + offset}: {raw.strip()}"
        command, comment = split_comment(raw)
        if not command:
            continue
        if comment.startswith(SKIP_MARK):
            if not comment[len(SKIP_MARK):].strip():
                failures.append(f"{where}\n  '# {SKIP_MARK}' needs a reason")
            else:
                print(f"[skipped] {where}")
            continue
        for part in (p.strip() for p in command.split("&&")):
            if part.startswith("pip install"):
                try:
                    shlex.split(part)
                except ValueError as exc:
                    failures.append(f"{where}\n  `{part}` does not parse: {exc}")
                    continue
                p = subprocess.run(["bash", "-n", "-c", part], capture_output=True, text=True)
                if p.returncode != 0:
                    failures.append(f"{where}\n  `{part}` is not valid shell: {p.stderr.strip()}")
            elif part.split()[0] == "pytest":
                continue
            elif part.split()[0] in RUN_PREFIXES:
                rc, out, wall = run_shell(part, cwd)
                print(f"[{wall:7.1f} s, rc {rc}] {part}")
                if wall > BUDGET:
                    warnings.warn(f"{where}: took {wall:.0f} s (budget about {BUDGET:g} s): make it cheaper "
                                  f"or mark it '# {SKIP_MARK} <reason>'", stacklevel=1)
                if rc != 0:
                    failures.append(f"{where}\n  `{part}` exited with status {rc} after {wall:.1f} s; "
                                    f"output tail:\n{tail(out)}")
            else:
                failures.append(f"{where}\n  `{part}`: the docs tests do not know how to treat this command "
                                f"(run, syntax-check, or mark '# {SKIP_MARK} <reason>')")
    return failures


# ---------------------------------------------------------------------------------- tutorials
def script_of(md: Path) -> tuple[str, list[tuple[int, Block]]]:
    """The page's Python blocks as one script, and (first script line, block) for each block."""
    lines: list[str] = []
    spans = []
    for block in (b for b in fenced_blocks(md) if b.lang == "python"):
        spans.append((len(lines) + 1, block))
        lines.extend(block.lines)
    return "\n".join(lines) + "\n", spans


def locate(traceback: str, script: Path, spans) -> str:
    """Markdown position of the last traceback frame in the script."""
    found = re.findall(rf'File "{re.escape(str(script))}", line (\d+)', traceback)
    if not found:
        return "(no frame in the tutorial script)"
    n = int(found[-1])
    first, block = max((s for s in spans if s[0] <= n), key=lambda s: s[0])
    md_line = block.start + (n - first)
    return f"markdown line {md_line}: {block.lines[n - first].strip()}"


def test_tutorials_found():
    assert [p.name for p in TUTORIALS][:3] == ["01-one-bridge.md", "02-setup-b.md", "03-own-packing.md"]


@pytest.mark.parametrize("md", TUTORIALS, ids=[p.stem for p in TUTORIALS])
def test_tutorial_runs(md: Path, tmp_path: Path):
    source = md.read_text(encoding="utf-8")
    missing = sorted(f for f in PENDING_DATA if f in source and not (ROOT / f).exists())
    if missing:
        pytest.skip(f"{md.name} needs {', '.join(missing)}, which is not in this checkout yet")
    code, spans = script_of(md)
    assert spans, f"{md.name} has no ```python block"
    link_repo(tmp_path, ("tests/data",))
    script = tmp_path / f"{md.stem}.py"
    script.write_text(code, encoding="utf-8")
    t0 = time.perf_counter()
    try:
        p = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=environment(),
                           capture_output=True, text=True, timeout=TIMEOUT)
    except subprocess.TimeoutExpired:
        pytest.fail(f"{md.name}: the tutorial script ran longer than {TIMEOUT:g} s")
    wall = time.perf_counter() - t0
    print(f"[{wall:7.1f} s, rc {p.returncode}] {md.name} (Python blocks)")
    if p.returncode != 0:
        pytest.fail(f"{md.name} failed after {wall:.1f} s at {locate(p.stderr, script, spans)}\n"
                    f"stdout tail:\n{tail(p.stdout, 15)}\nstderr tail:\n{tail(p.stderr)}", pytrace=False)
    bash = [(i, b) for i, b in enumerate(fenced_blocks(md), 1) if b.lang in ("bash", "sh", "console")]
    failures = [f for i, b in bash for f in bash_block_failures(md, i, b, tmp_path)]
    if failures:
        pytest.fail("\n\n".join(failures), pytrace=False)


# ---------------------------------------------------------------------------------- README
README_BASH = [(i, b) for i, b in enumerate(fenced_blocks(README), 1) if b.lang in ("bash", "sh", "console")]


@pytest.fixture(scope="module")
def readme_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("readme")
    link_repo(d)
    return d


def test_readme_has_commands():
    assert README_BASH, "README.md has no ```bash block"


@pytest.mark.parametrize("index,block", README_BASH, ids=[f"block{i}-line{b.start}" for i, b in README_BASH])
def test_readme_bash_block(index: int, block: Block, readme_dir: Path):
    failures = bash_block_failures(README, index, block, readme_dir)
    if failures:
        pytest.fail("\n\n".join(failures), pytrace=False)


def test_readme_python_blocks(tmp_path: Path):
    """The README's Python blocks, in order, as one script (as the tutorials)."""
    code, spans = script_of(README)
    assert spans, "README.md has no ```python block"
    link_repo(tmp_path, ("tests/data",))
    script = tmp_path / "readme.py"
    script.write_text(code, encoding="utf-8")
    p = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=environment(), capture_output=True,
                       text=True, timeout=TIMEOUT)
    if p.returncode != 0:
        pytest.fail(f"README.md failed at {locate(p.stderr, script, spans)}\nstderr tail:\n{tail(p.stderr)}",
                    pytrace=False)


# ---------------------------------------------------------------------------------- the rules themselves
def test_block_rules(tmp_path: Path):
    """The runner's rules on a small page: comments, skips, pip syntax, pipelines, unknown commands."""
    md = tmp_path / "page.md"
    md.write_text("text\n\n```bash\n"
                  "pip install \".[test]\" && python -c 'print(\"a # b\")'  # a comment\n"
                  "python -c 'print(1)' | python -c 'import sys; assert sys.stdin.read() == \"1\\n\"'\n"
                  "pendular --version  # not run by the tests: slow on purpose\n"
                  "pytest -m slow\n"
                  "make all\n"
                  "python -c 'raise SystemExit(3)'\n"
                  "```\n", encoding="utf-8")
    (block,) = fenced_blocks(md)
    assert block.lang == "bash" and block.start == 4 and len(block.lines) == 6
    assert split_comment("python -c 'print(\"a # b\")'  # a comment") == ("python -c 'print(\"a # b\")'", "a comment")
    failures = bash_block_failures(md, 1, block, tmp_path)
    assert len(failures) == 2, failures
    assert "line 8: make all" in failures[0] and "do not know" in failures[0]
    assert "line 9:" in failures[1] and "status 3" in failures[1]
