"""The build's second process (:mod:`fbagen.flow.offload`): the same products, the same errors."""

from __future__ import annotations

import multiprocessing
import os
from pathlib import Path

import numpy as np
import pytest

from fbagen.flow import offload as O
from fbagen.flow.cache import StageCache
from fbagen.flow.stages import fixed_stage, float_stage, paper_stage
from fbagen.config import load_config
from fbagen.errors import DesignError

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def paper():
    cfg = load_config(ROOT / "examples" / "paper.toml")
    return cfg, float_stage(cfg).design


def test_the_workers_products_are_the_in_line_ones_bit_for_bit(paper, tmp_path):
    cfg, design = paper
    lines, times = [], {}
    with O.Offload(StageCache(None), lines.append, times, workers=1) as off:
        remote = off.stage("paper scenarios", paper_stage, cfg, design).result()
    assert lines[0] == "paper scenarios ... (in a second process)"
    assert lines[1].startswith("paper scenarios: done (") and times["paper scenarios"] > 0
    local = paper_stage(cfg, design)
    assert [r.name for r in remote] == [r.name for r in local]
    for a, b in zip(remote, local):
        for field in ("t", "f", "measured", "x"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
        assert a.stats == b.stats


@pytest.mark.parametrize("workers", [0, 1])
def test_a_refusal_in_the_worker_is_the_refusal(paper, workers):
    cfg, design = paper                            # the full-state design: no quantisation
    with pytest.raises(DesignError) as direct:
        fixed_stage(cfg, design)
    with O.Offload(StageCache(None), lambda m: None, {}, workers=workers) as off:
        pending = off.stage("quantise", fixed_stage, cfg, design)
        with pytest.raises(DesignError) as e:
            pending.result()
    assert str(e.value) == str(direct.value)


def test_a_stand_in_that_cannot_be_sent_runs_in_line_and_is_stored(tmp_path):
    store = StageCache(tmp_path)
    lines = []
    with O.Offload(store, lines.append, {}, workers=1) as off:
        assert off.stage("sum", lambda a, b: a + b, 2, 3).result() == 5
    assert lines[0] == "sum ..."
    with O.Offload(store, lines.append, {}, workers=1) as off:
        assert off.stage("sum", lambda a, b: 0, 2, 3).result() == 5     # from the cache
    assert lines[-1] == "sum: from the cache"


def test_workers_must_be_0_or_1():
    with pytest.raises(ValueError, match="workers must be 0 or 1, not 2"):
        O.Offload(StageCache(None), lambda m: None, {}, workers=2)


def _die_or_add(a, b):
    """In the worker: the process dies mid-stage (killed, out of memory); in line: a + b."""
    if multiprocessing.parent_process() is not None:
        os._exit(3)
    return a + b


def test_a_dead_worker_is_replaced_by_a_run_in_line():
    lines = []
    with O.Offload(StageCache(None), lines.append, {}, workers=1) as off:
        pending = off.stage("sum", _die_or_add, 2, 3)
        assert pending.result() == 5
    assert "sum: the second process died; running it in this one" in lines


def test_a_worker_that_cannot_start_leaves_the_stages_in_line(monkeypatch):
    """A forkserver socket path too long for AF_UNIX (a long TMPDIR) is not a failed build."""
    lines = []

    def refuse(self):
        raise OSError("AF_UNIX path too long")
    monkeypatch.setattr(O.Offload, "_worker", refuse)
    with O.Offload(StageCache(None), lines.append, {}, workers=1) as off:
        assert off.stage("sum", _die_or_add, 2, 3).result() == 5
        assert off.stage("again", _die_or_add, 1, 1).result() == 2
    assert lines[:2] == ["sum: no second process (AF_UNIX path too long); the numeric stages "
                         "run in this one", "sum ..."]
    assert "again ..." in lines and off.workers == 0
