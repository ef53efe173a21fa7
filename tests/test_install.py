"""The installed package carries its templates, board files and harness sources.

CI installs fbagen with a non-editable ``pip install '.[test]'``; this test
imports that installed copy in isolated mode from a directory outside the
repository, so a file that is not in the wheel is missed here, not on a
user's machine. An editable install (a laptop) skips: there the repository's
own folders are used.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

_WHERE = ("from fbagen.resources import data_dir; "
          "print(data_dir('boards')); print(data_dir('hdl_templates')); "
          "print(data_dir('sim'))")


def _isolated(args, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "FBAGEN_TRACEBACK")}
    return subprocess.run([sys.executable, "-I", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, env=env)


def _data_dirs(tmp_path: Path) -> list[Path]:
    p = _isolated(["-c", _WHERE], tmp_path)
    assert p.returncode == 0, p.stderr
    return [Path(line) for line in p.stdout.split()]


def test_the_installed_package_has_its_data(tmp_path):
    dirs = _data_dirs(tmp_path)
    if not all("_data" in d.parts for d in dirs):
        if os.environ.get("CI"):
            pytest.fail(f"CI must test a non-editable install, but the data comes from {dirs}")
        pytest.skip("fbagen is installed editable here: the repository's folders are used")
    boards, templates, sim = dirs
    assert {p.name for p in boards.glob("*.toml")} >= {"arty_a7_35.toml", "nexys_a7_100t.toml"}
    assert {p.name for p in templates.glob("*.j2")} >= {
        "board_readme.md.j2", "vivado_core.tcl.j2", "vector_tb.v.j2", "top_tb.v.j2",
        "verilator_core.cpp.j2", "verilator_top.cpp.j2", "report.html.j2", "fbagen_bfm.h.j2"}
    assert {p.name for p in sim.glob("*.h")} >= {"fbagen_plant.h", "fbagen_io.h",
                                                 "fbagen_cycle_plant.h"}


def test_the_installed_package_builds_the_paper_design(tmp_path):
    """``fbagen build examples/paper.toml -o out`` with the installed copy, outside the repo."""
    if not all("_data" in d.parts for d in _data_dirs(tmp_path)):
        if os.environ.get("CI"):
            pytest.fail("CI must test a non-editable install")
        pytest.skip("fbagen is installed editable here: the repository's folders are used")
    p = _isolated(["-m", "fbagen.cli", "build", str(ROOT / "examples" / "paper.toml"), "-o",
                   "out"], tmp_path)
    assert p.returncode == 0, p.stderr
    out = tmp_path / "out"
    assert (out / "report.html").is_file() and (out / "summary.json").is_file()
    files = json.loads((out / "manifest.json").read_text())["files"]
    assert "report.html" in files and "summary.json" in files
