"""The "before" side of a before/after benchmark: a git revision's tree, extracted."""

from __future__ import annotations

import io
import subprocess
import tarfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def extract(rev: str, dest: Path) -> None:
    """The tree of ``rev`` (the package and what it reads) under ``dest``, by ``git archive``."""
    data = subprocess.run(["git", "archive", rev, "fbagen", "pyproject.toml", "hdl_templates",
                           "boards", "sim", "examples"], cwd=ROOT, capture_output=True,
                          check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tf:
        tf.extractall(dest, filter="data")
