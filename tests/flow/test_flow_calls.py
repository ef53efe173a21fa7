"""One build derives each thing once: the truth plant, the loops, the schedules, the board.

One :func:`fbagen.flow.build_files` of ``examples/hardware.toml`` (no synthesis,
in this process: ``workers=0``, no cache) with every name that binds
``truth_plant``, ``make_loop``, ``schedule`` or ``load_board`` in a loaded
``fbagen`` module wrapped by a counter (issue 27: the loop object made once).

The truth plant of the design's own plant is made once (:func:`loop_setup`) and
carried; every other :func:`truth_plant` is of another plant: the plant margins'
perturbed plants (:mod:`fbagen.design.margins`). A loop at another delay is
:meth:`TruthPlant.with_delay` of the design's.
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

import pytest

import fbagen.flow  # noqa: F401  (every module of the build loaded before the wrapping)
from fbagen.boards import load_board
from fbagen.config import load_config
from fbagen.design.synthesis import make_loop
from fbagen.flow import BuildOptions, build_files
from fbagen.flow.cache import StageCache
from fbagen.hdl.schedule import schedule
from fbagen.model.truth import truth_plant

ROOT = Path(__file__).resolve().parents[2]
HARDWARE = ROOT / "examples" / "hardware.toml"

#: The functions counted.
COUNTED = {"truth_plant": truth_plant, "make_loop": make_loop, "schedule": schedule,
           "load_board": load_board}


def _wrap(monkeypatch, calls: Counter, keys: list, plants: list) -> int:
    """Every attribute of a loaded ``fbagen`` module bound to a counted function, wrapped.

    Returns how many attributes were wrapped. ``plants`` gets ``(module, plant)``
    of every truth plant, the module being the one whose name was called. ``keys`` gets the ``(datapath,
    architecture, lanes, runtime)`` of every schedule: the supervisor's row
    schedules another datapath (the design's without the supervisor).
    """
    wrapped = 0
    for mod in [m for name, m in sys.modules.items()
                if m is not None and (name == "fbagen" or name.startswith("fbagen."))]:
        for attr, fn in COUNTED.items():
            if getattr(mod, attr, None) is not fn:
                continue

            def counting(*args, _fn=fn, _name=attr, _mod=mod.__name__, **kwargs):
                calls[_name] += 1
                if _name == "truth_plant":
                    plants.append((_mod, args[0] if args else kwargs["plant"]))
                if _name == "schedule":
                    arch = args[1] if len(args) > 1 else kwargs["architecture"]
                    lanes = args[2] if len(args) > 2 else kwargs.get("lanes", 1)
                    keys.append((args[0], arch, lanes, bool(kwargs.get("runtime", False))))
                return _fn(*args, **kwargs)

            monkeypatch.setattr(mod, attr, counting)
            wrapped += 1
    return wrapped


@pytest.fixture(scope="module")
def counts():
    """The calls of one build: ``(Counter by name, schedule keys, truth plants, cfg, summary)``."""
    mp = pytest.MonkeyPatch()
    calls, keys, plants = Counter(), [], []
    try:
        assert _wrap(mp, calls, keys, plants) >= len(COUNTED)
        cfg = load_config(HARDWARE)
        _, summary = build_files(cfg, BuildOptions(synth=False, samples=40, top_samples=2,
                                                   workers=0), cache=StageCache(None))
    finally:
        mp.undo()
    return calls, keys, plants, cfg, summary


def test_the_build_ran_every_stage(counts):
    summary = counts[-1]
    assert summary.refused == ()
    assert summary.verdict.bit_exact is True


def test_the_truth_plant_is_made_at_most_twice(counts):
    calls, _, plants, cfg, _ = counts
    own = Counter(m for m, p in plants if p is cfg.plant)
    assert 1 <= sum(own.values()) <= 2, own


def test_every_other_truth_plant_is_a_perturbed_plant_of_the_margins(counts):
    _, _, plants, cfg, _ = counts
    others = Counter(m for m, p in plants if p is not cfg.plant)
    assert set(others) <= {"fbagen.design.margins"}, others


def test_the_loops_of_the_float_stage_are_carried(counts):
    calls = counts[0]
    assert calls["make_loop"] <= 3, calls


def test_each_architecture_is_scheduled_once(counts):
    calls, keys = counts[:2]
    assert keys, "no schedule was counted"
    assert calls["schedule"] == len(keys)
    # the datapaths by identity (the same object: the same core); the list keeps them alive
    distinct = Counter((id(dp), arch, lanes, rt) for dp, arch, lanes, rt in keys)
    repeated = {k[1:]: n for k, n in distinct.items() if n > 1}
    assert not repeated, repeated
    assert len(distinct) == calls["schedule"]


def test_the_board_is_loaded_once(counts):
    calls = counts[0]
    assert calls["load_board"] == 1, calls
