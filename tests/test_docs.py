"""The README and docs/ against the tool: every transcript is real, every link resolves.

A transcript is a fenced ``console`` block whose first line is ``$ fbagen <command> ...``
and whose other lines are that command's stdout; a line ``...`` stands for any number of
lines, and a quoted line that ends in `` ...`` stands for any line that begins with the
text before it (for a line that also prints a wall time). Each distinct command is run once (``python -m fbagen.cli``, from the repository's
root, with the stage cache off and one BLAS thread) and every block that quotes it must
match its stdout in order: the lines between two ``...`` are consecutive in the output,
and a block that does not begin (end) with ``...`` begins (ends) where the output does.
An output directory (``-o DIR``) is made under the test's temporary directory and its
path is written back as ``DIR`` in the output, so a transcript reads as the user's run.

So a figure the tool prints is quoted in the docs only inside a transcript, and a change
of the tool's output that the docs do not follow fails here, naming the file and line.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = sorted((ROOT / "docs").glob("*.md"))
PAGES = [README, *DOCS]
MAX_README_LINES = 300

_FENCE = re.compile(r"^```console[ \t]*\n(.*?)^```[ \t]*$", re.M | re.S)
# [text](target) and ![alt](target); a target ends at whitespace or ")".
_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
SKIP = "..."


@dataclass(frozen=True)
class Transcript:
    """One ``console`` block: where it is, its command line and the stdout lines it quotes."""

    page: Path
    line: int            # 1-based line of the ``$ fbagen`` line
    command: str         # the command line after "$ "
    quoted: tuple[str, ...]

    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def transcripts(page: Path) -> list[Transcript]:
    """Every transcript block of ``page`` (a ``console`` block not led by ``$ fbagen`` is not one)."""
    text = page.read_text(encoding="utf-8")
    found = []
    for m in _FENCE.finditer(text):
        lines = m.group(1).splitlines()
        if not lines or not lines[0].startswith("$ fbagen "):
            continue
        line = text.count("\n", 0, m.start(1)) + 1
        found.append(Transcript(page, line, lines[0][2:].strip(),
                                tuple(s.rstrip() for s in lines[1:])))
    return found


def same(quoted: str, actual: str) -> bool:
    """One quoted line against one output line: equal, or a prefix ending in `` ...``."""
    if quoted.endswith(" " + SKIP):
        return actual.startswith(quoted[:-len(SKIP)].rstrip())
    return quoted == actual


def _at(seg: list[str], actual: list[str], s: int) -> bool:
    return 0 <= s and s + len(seg) <= len(actual) and all(
        same(q, a) for q, a in zip(seg, actual[s:s + len(seg)]))


def mismatch(quoted: tuple[str, ...], actual: list[str]) -> str | None:
    """``None`` if ``quoted`` (with ``...`` lines) matches ``actual``; else what went wrong."""
    segments: list[list[str]] = [[]]
    for q in quoted:
        if q == SKIP:
            segments.append([])
        else:
            segments[-1].append(q)
    anchored_start = not quoted or quoted[0] != SKIP
    anchored_end = not quoted or quoted[-1] != SKIP
    pos = 0
    for i, seg in enumerate(segments):
        if not seg:
            continue
        first, last = i == 0 and anchored_start, i == len(segments) - 1 and anchored_end
        if first:
            starts = [0]
        elif last:
            starts = [len(actual) - len(seg)]
        else:
            starts = range(pos, len(actual) - len(seg) + 1)
        hit = next((s for s in starts if s >= pos and _at(seg, actual, s)), None)
        if hit is None:
            # Name the first quoted line of the segment the output lacks from here on.
            rest = actual[pos:]
            missing = next((q for q in seg if not any(same(q, a) for a in rest)), seg[0])
            return (f"quoted line not found in the output (in order) from output line "
                    f"{pos + 1}: {missing!r}")
        pos = hit + len(seg)
        if last and pos != len(actual):
            return f"the output goes on after the last quoted line: {actual[pos]!r}"
    return None


def run_fbagen(command: str, tmp: Path) -> tuple[int, list[str], str]:
    """Run ``fbagen ...`` as a user would from the repository's root; ``-o DIR`` goes to ``tmp``."""
    argv = shlex.split(command)
    assert argv[0] == "fbagen", command
    argv = argv[1:]
    back = {}
    for i, a in enumerate(argv[:-1]):
        if a in ("-o", "--output"):
            real = tmp / argv[i + 1]
            back[str(real)] = argv[i + 1]
            argv[i + 1] = str(real)
    env = {**os.environ, "FBAGEN_NO_CACHE": "1", "OPENBLAS_NUM_THREADS": "1"}
    env.pop("FBAGEN_TRACEBACK", None)
    p = subprocess.run([sys.executable, "-m", "fbagen.cli", *argv], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=600)
    out = p.stdout
    for real, shown in back.items():
        out = out.replace(real, shown)
    return p.returncode, [s.rstrip() for s in out.splitlines()], p.stderr


ALL = [t for page in PAGES for t in transcripts(page)]
COMMANDS = sorted({t.command for t in ALL})
_RUNS: dict[str, tuple[int, list[str], str]] = {}


@pytest.fixture(scope="module")
def runs(request, tmp_path_factory):
    """The selected transcripts' commands, each run once; two at a time in one process.

    Under pytest-xdist each worker runs only the commands of its own tests (one each);
    in one process the selected commands run two at a time, the build first (it takes
    longest).
    """
    selected = {item.callspec.params["command"] for item in request.session.items
                if item.module is request.module and getattr(item, "callspec", None)
                and "command" in item.callspec.params}     # another file's "command" is not
    if os.environ.get("PYTEST_XDIST_WORKER") is None and len(selected) > 1:
        from concurrent.futures import ThreadPoolExecutor
        order = sorted(selected, key=lambda c: not c.startswith("fbagen build"))
        with ThreadPoolExecutor(max_workers=2) as pool:
            done = pool.map(lambda c: run_fbagen(c, tmp_path_factory.mktemp("run")), order)
            _RUNS.update(zip(order, done))
    return _RUNS


def test_there_are_transcripts():
    assert any(t.page == README for t in ALL), "the README quotes no tool output"
    assert len(COMMANDS) >= 3, COMMANDS


@pytest.mark.parametrize("command", COMMANDS)
def test_transcript(command, runs, tmp_path):
    if command not in runs:
        runs[command] = run_fbagen(command, tmp_path)
    rc, actual, err = runs[command]
    assert rc == 0, f"`{command}` exited {rc}:\n{err[-2000:]}"
    failures = [f"{t.where()}: {why}" for t in ALL if t.command == command
                for why in [mismatch(t.quoted, actual)] if why]
    assert not failures, "\n".join(failures) + "\n--- the real stdout:\n" + "\n".join(actual)


def test_matcher_can_fail():
    out = ["a", "b", "c", "d"]
    assert mismatch(("a", "b", "c", "d"), out) is None
    assert mismatch(("a", SKIP, "d"), out) is None
    assert mismatch((SKIP, "b", "c", SKIP), out) is None
    assert mismatch((SKIP, "d"), out) is None
    assert mismatch(("a", SKIP, "c", SKIP), out) is None
    assert mismatch(("a", "c", SKIP), out)             # not consecutive
    assert mismatch(("b", SKIP), out)                  # not the first line
    assert mismatch((SKIP, "c"), out)                  # not the last line
    assert mismatch((SKIP, "c", "b", SKIP), out)       # out of order
    assert mismatch((SKIP, "d", SKIP, "a", SKIP), out)  # out of order
    assert mismatch(("a", "b", "c", "d", "e"), out)    # more than was printed
    assert mismatch((SKIP, "x", SKIP), out)
    assert mismatch((SKIP, "c ...", SKIP), ["a", "c took 3 s", "d"]) is None
    assert mismatch((SKIP, "c ...", SKIP), ["a", "cx", "d"]) is None
    assert mismatch((SKIP, "c x ...", SKIP), ["a", "c y", "d"])


def test_readme_is_short():
    n = len(README.read_text(encoding="utf-8").splitlines())
    assert n < MAX_README_LINES, f"README.md has {n} lines; keep it under {MAX_README_LINES}"


def test_readme_keeps_the_ci_command():
    """``.ci/run`` runs the README's test command: both must say the same, byte for byte."""
    cmd = ("python3 -m venv .venv && . .venv/bin/activate && pip install '.[test]' && "
           "python -m pytest -q -n auto")
    assert cmd in README.read_text(encoding="utf-8")
    assert "&& python -m pytest -q -n auto\n" in (ROOT / ".ci" / "run").read_text(encoding="utf-8")


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    text = page.read_text(encoding="utf-8")
    # Links inside code blocks and inline code are not links.
    text = re.sub(r"^```.*?^```", "", text, flags=re.M | re.S)
    text = re.sub(r"`[^`\n]*`", "", text)
    broken = []
    for m in _LINK.finditer(text):
        target = m.group(1)
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I) or target.startswith("#"):
            continue
        path, _, anchor = target.partition("#")
        dest = page.parent / path if path else page
        if not dest.exists():
            broken.append(target)
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            broken.append(target)
    assert not broken, f"{page.relative_to(ROOT)}: links to missing files or headings: {broken}"


def anchors(page: Path) -> set[str]:
    """The heading anchors of a Markdown page, as GitHub makes them."""
    text = re.sub(r"^```.*?^```", "", page.read_text(encoding="utf-8"), flags=re.M | re.S)
    found = set()
    for m in re.finditer(r"^#{1,6}[ \t]+(.+?)[ \t]*#*[ \t]*$", text, re.M):
        slug = re.sub(r"[^\w\- ]", "", m.group(1).strip().lower()).replace(" ", "-")
        found.add(slug)
    return found
