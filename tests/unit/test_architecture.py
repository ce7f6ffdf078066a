"""The package's layering: no import cycles, the engine free of plotting, modules of one job each.

Module-level imports only (imports inside functions are deferred on purpose and may
point upwards). The graph is read from the source with ``ast``, so a cycle is found
even where Python's import order happens to hide it.
"""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "pendular"


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _top_level_imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out: set[str] = set()
    for node in tree.body:
        if isinstance(node, ast.If):   # `if TYPE_CHECKING:` blocks do not run
            continue
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("pendular"))
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("pendular"):
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
    return out


@pytest.fixture(scope="module")
def graph():
    mods = {_module_name(p): p for p in SRC.rglob("*.py")}
    g = {}
    for name, path in mods.items():
        deps = set()
        for imp in _top_level_imports(path):
            while imp and imp not in mods:
                imp = imp.rpartition(".")[0]
            if imp and imp != name:
                deps.add(imp)
        g[name] = deps
    return g


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of module-level imports in ``graph``, or None (a package importing its submodules is fine)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph.get(m, ())):
            if d.startswith(m + "."):
                continue
            if state.get(d) == 1:
                return stack[stack.index(d):] + [d]
            if d not in state:
                found = visit(d)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_cycle_finder_finds_cycles():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"p": {"p.x"}, "p.x": set(), "q": {"p"}}) is None


def test_no_import_cycles(graph):
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_engine_does_not_import_plotting_or_the_cli(graph):
    for m, deps in graph.items():
        if m.startswith(("pendular.simulation", "pendular.transport", "pendular.backends", "pendular.bridge",
                         "pendular.network", "pendular.io")):
            bad = {d for d in deps if d.startswith(("pendular.analysis.plots", "pendular.cli", "pendular.runs"))}
            assert not bad, (m, bad)


def test_io_does_not_import_particles(graph):
    for m, deps in graph.items():
        if m.startswith("pendular.io"):
            assert not {d for d in deps if d.startswith("pendular.particles")}, m


def test_modules_do_one_job():
    big = {str(p.relative_to(SRC)): n for p in SRC.rglob("*.py") if (n := len(p.read_text().splitlines())) > 1000}
    assert not big, big


def test_importing_the_package_compiles_nothing():
    import subprocess
    import sys

    code = "import sys, pendular; pendular.Hysteresis; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
