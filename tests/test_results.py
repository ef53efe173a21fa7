"""Typed stage results (issue 27): what crosses a stage boundary is a frozen dataclass.

The reader walks the real source files. No public function or method returns a
bare ``dict``; one that returns an untyped record (``dict[str, Any]``) is not
imported by another stage, unless it is a JSON document (:data:`fbagen.records.Document`:
what a file holds) or a TOML table (the config loader's input). The checks are
shown to fail on violations planted in a copy of the tree. And the one
serialiser, :func:`fbagen.records.jsonable`, gives what the documents held
before the results were typed.
"""

from __future__ import annotations

import ast
import dataclasses
import enum
import shutil
from pathlib import Path

import numpy as np
import pytest

from fbagen.records import Record, jsonable, not_in_json, omitted_if_none

from test_imports import PKG, STAGES, _imports, _modules, _targets, stage_of

#: An untyped record: a mapping of names to anything. The named kinds that may cross a
#: stage boundary (``Document``, ``TomlTable``, ``TemplateContext``) are not these.
UNTYPED = {"dict", "dict | None", "dict[str, Any]", "dict[str, Any] | None"}


def _returns(tree: ast.Module):
    """``(name, annotation text, is module level)`` of every public def with a return type."""
    top = {id(n) for n in tree.body}
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.returns is not None \
                and not node.name.startswith("_"):
            yield node.name, ast.unparse(node.returns), id(node) in top


def untyped_results(pkg: Path = PKG) -> list[str]:
    """Every bare ``dict`` return, and every untyped record another stage imports."""
    modules = _modules(pkg)
    trees = {m: ast.parse(p.read_text(encoding="utf-8")) for m, p in modules.items()}
    found, untyped = [], {}
    for m, tree in sorted(trees.items()):
        for name, ann, top in _returns(tree):
            if ann in ("dict", "dict | None"):
                found.append(f"{m}.{name} returns a bare {ann}")
            elif ann in UNTYPED and top:
                untyped[m, name] = ann
    for m, tree in sorted(trees.items()):
        for node in _imports(tree):
            if not isinstance(node, ast.ImportFrom):
                continue
            for target in _targets(m, node, modules):
                for alias in node.names:
                    ann = untyped.get((target, alias.name))
                    if ann is not None and stage_of(target) != stage_of(m):
                        found.append(f"{m} ({STAGES[stage_of(m)][0]}) imports {target}."
                                     f"{alias.name} -> {ann} ({STAGES[stage_of(target)][0]})")
    return sorted(set(found))


def test_no_stage_returns_an_untyped_record():
    assert untyped_results() == []


def _planted(tmp_path: Path, module: str, text: str) -> Path:
    """A copy of the package with ``text`` appended to ``module``'s file."""
    root = tmp_path / "fbagen"
    shutil.copytree(PKG, root, ignore=shutil.ignore_patterns("__pycache__"))
    path = root.joinpath(*module.split(".")[1:]).with_suffix(".py")
    with path.open("a", encoding="utf-8") as f:
        f.write(f"\n\n{text}\n")
    return root


def test_the_reader_sees_a_planted_bare_dict(tmp_path):
    root = _planted(tmp_path, "fbagen.design.run",
                    "class Planted:\n    def figures(self) -> dict:\n        return {}")
    assert untyped_results(root) == ["fbagen.design.run.figures returns a bare dict"]


def test_the_reader_sees_an_untyped_record_cross_a_stage(tmp_path):
    root = _planted(tmp_path, "fbagen.fixed.summary",
                    "def planted() -> dict[str, Any]:\n    return {}")
    flow = root / "flow" / "rows.py"
    flow.write_text(flow.read_text() + "\nfrom ..fixed.summary import planted  # noqa\n")
    assert untyped_results(root) == [
        "fbagen.flow.rows (flow) imports fbagen.fixed.summary.planted -> dict[str, Any] "
        "(fixed point)"]


def test_a_document_may_cross_a_stage(tmp_path):
    root = _planted(tmp_path, "fbagen.fixed.summary",
                    "def planted() -> Document:\n    return {}")
    flow = root / "flow" / "rows.py"
    flow.write_text(flow.read_text() + "\nfrom ..fixed.summary import planted  # noqa\n")
    assert untyped_results(root) == []


# -------------------------------------------------------------------- the serialiser

class Colour(enum.Enum):
    RED = "red"


@dataclasses.dataclass(frozen=True)
class Inner(Record):
    n: int
    x: float


@dataclasses.dataclass(frozen=True, eq=False)
class Outer(Record):
    name: str
    colour: Colour
    inner: Inner
    rows: tuple[Inner, ...]
    by: dict[Colour, float]
    array: np.ndarray
    only_sines: float | None = omitted_if_none()
    files: dict[str, bytes] = not_in_json(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class Renamed(Record):
    tiles: int

    def as_json(self) -> dict:
        return {"DSP48E1": self.tiles}


def test_jsonable_is_the_document():
    o = Outer("a", Colour.RED, Inner(np.int64(3), np.float64(0.5)), (Inner(1, float("nan")),),
              {Colour.RED: 2.0}, np.array([[1, 2]]), files={"f": b"x"})
    assert o.as_json() == {"name": "a", "colour": "red", "inner": {"n": 3, "x": 0.5},
                           "rows": [{"n": 1, "x": None}], "by": {"red": 2.0},
                           "array": [[1, 2]]}
    assert type(o.as_json()["inner"]["n"]) is int
    with_sine = dataclasses.replace(o, only_sines=-20.0)
    assert with_sine.as_json()["only_sines"] == -20.0


def test_jsonable_keeps_non_finite_values_when_asked():
    assert jsonable([float("inf"), Inner(1, float("nan"))], finite=False)[0] == float("inf")


def test_a_result_with_its_own_json_form_is_serialised_by_it():
    assert jsonable({"cost": Renamed(4)}) == {"cost": {"DSP48E1": 4}}


@pytest.mark.parametrize("value", [complex(1, -2), Path("a/b")])
def test_jsonable_writes_complex_and_paths(value):
    assert jsonable(value) in ([1.0, -2.0], "a/b")


# -------------------------------------------------------------------- sizes

#: Issue 27: files of a few hundred lines, short functions.
MAX_FILE_LINES, MAX_FUNCTION_LINES = 500, 80


def oversized(pkg: Path = PKG) -> list[str]:
    """Every module over :data:`MAX_FILE_LINES` and def over :data:`MAX_FUNCTION_LINES`."""
    out = []
    for m, path in sorted(_modules(pkg).items()):
        text = path.read_text(encoding="utf-8")
        if text.count("\n") > MAX_FILE_LINES:
            out.append(f"{m}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    out.append(f"{m}.{node.name}: {n} lines")
    return out


def test_files_and_functions_are_short():
    assert oversized() == []


def test_the_size_check_sees_a_long_function(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    root = _planted(tmp_path, "fbagen.design.run", f"def planted():\n{body}")
    assert oversized(root) == [f"fbagen.design.run.planted: {MAX_FUNCTION_LINES + 1} lines"]
