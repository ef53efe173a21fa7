"""The package's import graph: no cycles, and no import from a stage to a later one.

The stages are the pipeline's, in the order of the README's layout section;
a module may import from its own stage and from earlier ones only. The graph
is read from the source (every ``import`` at module level, including those
under a top-level ``if`` or ``try``), not from ``sys.modules``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "fbagen"

#: The pipeline's stages, earliest first: (name, module prefixes). README "Layout".
STAGES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("ground", ("fbagen", "fbagen.errors", "fbagen.resources", "fbagen.progress")),
    ("plant model", ("fbagen.model",)),
    ("config", ("fbagen.config",)),
    ("design", ("fbagen.design",)),
    ("fixed point", ("fbagen.fixed",)),
    ("HDL", ("fbagen.hdl",)),
    ("boards", ("fbagen.boards", "fbagen.board_clock")),
    ("export", ("fbagen.export",)),
    ("co-simulation", ("fbagen.cosim",)),
    ("report", ("fbagen.report",)),
    ("monitor", ("fbagen.monitor",)),
    ("sweep", ("fbagen.sweep",)),
    ("flow", ("fbagen.flow",)),
    ("CLI", ("fbagen.cli",)),
)


def _modules() -> dict[str, Path]:
    mods = {}
    for path in PKG.rglob("*.py"):
        parts = path.relative_to(PKG.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = path
    return mods


MODULES = _modules()


def _top_level_imports(tree: ast.Module):
    """Import statements that run when the module is imported (not inside a def or class)."""
    todo = list(tree.body)
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, (ast.If, ast.Try)):
            todo += node.body + node.orelse + getattr(node, "finalbody", [])
            todo += [s for h in getattr(node, "handlers", []) for s in h.body]


def _targets(module: str, node) -> list[str]:
    """The fbagen modules an import statement loads."""
    is_pkg = MODULES[module].name == "__init__.py"
    package = module if is_pkg else module.rpartition(".")[0]
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        base = node.module or ""
        if node.level:
            parent = package.split(".")[:len(package.split(".")) - node.level + 1]
            base = ".".join(parent + ([base] if base else []))
        names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base
                 for a in node.names]
    return [n for n in names if n == "fbagen" or n.startswith("fbagen.")]


def import_graph() -> dict[str, set[str]]:
    """``{module: the fbagen modules it imports at module level}``."""
    graph = {}
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        graph[module] = {t for node in _top_level_imports(tree) for t in _targets(module, node)
                         if t != module}
    return graph


def stage_of(module: str) -> int:
    """The index in :data:`STAGES` of the longest prefix that matches ``module``."""
    best, index = -1, None
    for i, (_, prefixes) in enumerate(STAGES):
        for p in prefixes:
            if (module == p or module.startswith(p + ".")) and len(p) > best:
                best, index = len(p), i
    if index is None:
        raise AssertionError(f"{module} is in no stage of STAGES")
    return index


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_every_module_is_in_a_stage():
    for module in MODULES:
        stage_of(module)


def test_the_package_has_no_import_cycle():
    assert _cycles(import_graph()) == []


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """Every import of a later stage's module, as one line each."""
    return [f"{m} ({STAGES[stage_of(m)][0]}) imports {t} ({STAGES[stage_of(t)][0]})"
            for m, targets in sorted(graph.items()) for t in sorted(targets)
            if stage_of(t) > stage_of(m)]


def test_no_module_imports_from_a_later_stage():
    assert upward_imports(import_graph()) == []


def test_the_front_never_imports_a_backend():
    graph = import_graph()
    assert not {t for t in graph["fbagen.cosim.front"] if t.startswith("fbagen.cosim.backends")}


@pytest.mark.parametrize("graph, message", [
    ({"a": {"b"}, "b": {"a"}, "c": set()}, [["a", "b"]]),
    ({"a": {"b"}, "b": {"c"}, "c": set()}, []),
])
def test_the_cycle_finder_finds_cycles(graph, message):
    assert _cycles(graph) == message


def test_the_stage_check_sees_an_upward_import():
    # The check is not vacuous: config importing the CLI, or the design the truth plant's
    # users, are upward imports; importing downward or within a stage is not.
    graph = {"fbagen.config.loader": {"fbagen.cli.app", "fbagen.model.plant"},
             "fbagen.design.noise.sweep": {"fbagen.design.summary"}}
    assert upward_imports(graph) == ["fbagen.config.loader (config) imports fbagen.cli.app (CLI)"]
