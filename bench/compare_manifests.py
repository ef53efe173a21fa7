"""Do two revisions build the same bytes? ``fbagen build`` of the examples at each, manifests compared.

A refactor must not change an output (issue 27). This builds
``examples/hardware.toml`` and ``examples/runtime.toml`` (``--no-synth
--backend amaranth``: no tool's version enters the bytes) with the tree of
each revision, extracted by ``git archive``, the stage cache off, in one run,
and prints which files differ.

    python bench/compare_manifests.py BEFORE [AFTER]   (AFTER: the working tree)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from revision import ROOT, extract  # noqa: E402  (bench/, the script's own directory)

EXAMPLES = ("hardware", "runtime")


def build(tree: Path, example: str, out: Path) -> dict:
    """The manifest of ``fbagen build examples/<example>.toml`` with the fbagen of ``tree``."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "FBAGEN_CACHE")}
    env.update(PYTHONPATH=str(tree), FBAGEN_NO_CACHE="1", OPENBLAS_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-m", "fbagen.cli", "build",
                        f"examples/{example}.toml", "-o", str(out), "--no-synth",
                        "--backend", "amaranth"], cwd=tree, env=env, capture_output=True,
                       text=True)
    if p.returncode != 0:
        raise SystemExit(f"{tree}: build of {example} failed ({p.returncode}): "
                         f"{p.stderr[-2000:]}")
    return json.loads((out / "manifest.json").read_text())["files"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("before")
    ap.add_argument("after", nargs="?", help="a revision (default: the working tree)")
    args = ap.parse_args()
    same = True
    with tempfile.TemporaryDirectory(prefix="fbagen-manifests-") as d:
        trees = {}
        for side, rev in (("before", args.before), ("after", args.after)):
            if rev is None:
                trees[side] = ROOT
            else:
                trees[side] = Path(d, side)
                extract(rev, trees[side])
        for ex in EXAMPLES:
            a, b = (build(trees[s], ex, Path(d, f"{s}-{ex}")) for s in ("before", "after"))
            diff = sorted(f for f in set(a) | set(b) if a.get(f) != b.get(f))
            same &= not diff
            print(f"examples/{ex}.toml: {len(a)} files, "
                  + ("byte-identical" if not diff else f"differ: {', '.join(diff)}"),
                  flush=True)
    sys.exit(0 if same else 1)


if __name__ == "__main__":
    main()
