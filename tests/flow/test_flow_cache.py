"""The stage cache (:mod:`fbagen.flow.cache`): hits skip the stages, misses are exact.

The suite runs with the cache off (``FBAGEN_NO_CACHE`` in ``tests/conftest.py``);
these tests turn it on in a folder of their own.
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import pytest

from fbagen import flow as B
from fbagen.flow import cache as C
from fbagen.flow import orchestrate
from fbagen.cli import cached
from fbagen.cli.app import main
from fbagen.config import load_config

ROOT = Path(__file__).resolve().parents[2]
HARDWARE = ROOT / "examples" / "hardware.toml"


@pytest.fixture
def cache_dir(tmp_path, monkeypatch) -> Path:
    d = tmp_path / "cache"
    monkeypatch.setenv("FBAGEN_CACHE", str(d))
    monkeypatch.delenv(cached.NO_CACHE_ENV, raising=False)
    return d


def _redone(*args, **kwargs):
    raise AssertionError("the stage ran again")


# -- the store ------------------------------------------------------------------------------

def test_the_digest_covers_the_sources_templates_boards_and_harnesses():
    names = {p.name for p in C._files()}
    assert {"cache.py", "bittrue.py", "report.html.j2", "arty_a7_35.toml", "fbagen_plant.h"} <= names


def test_an_entry_round_trips_and_a_damaged_one_is_a_miss(tmp_path):
    store = C.StageCache(tmp_path)
    assert store.get("stage", "k") == (False, None)
    store.put("stage", "k", {"a": [1, 2]})
    assert store.get("stage", "k") == (True, {"a": [1, 2]})
    path = store.folder / "stage" / "k.pkl"
    path.write_bytes(b"not a pickle")
    assert store.get("stage", "k") == (False, None)
    assert not path.exists()


def test_the_key_is_the_content_not_the_folder(tmp_path):
    copy = tmp_path / "hardware.toml"
    copy.write_text(HARDWARE.read_text())
    store = C.StageCache(tmp_path)
    a, b = load_config(HARDWARE), load_config(copy)
    assert a.base_dir != b.base_dir
    assert store.key("design", a) == store.key("design", b)
    copy.write_text(HARDWARE.read_text().replace("name = \"square_0g5\"", "name = \"sq\""))
    assert store.key("design", a) != store.key("design", load_config(copy))


def test_another_version_or_source_never_hits(tmp_path, monkeypatch):
    store = C.StageCache(tmp_path)
    store.put("stage", "k", 1)
    assert store.get("stage", "k") == (True, 1)
    monkeypatch.setattr(C, "__version__", "0.0.0-other")
    assert store.get("stage", "k") == (False, None)
    monkeypatch.undo()
    monkeypatch.setattr(C, "code_digest", lambda: "0" * 16)
    assert store.get("stage", "k") == (False, None)


def test_off_is_off(tmp_path, monkeypatch):
    monkeypatch.setenv("FBAGEN_CACHE", "off")
    store = C.StageCache.default()
    assert not store.enabled and store.folder is None
    store.put("stage", "k", 1)
    assert store.get("stage", "k") == (False, None)
    assert store.run("stage", lambda: 2).value == 2


def test_unused_folders_of_other_code_are_pruned(tmp_path):
    store = C.StageCache(tmp_path)
    old = store.folder.parent / "0.0.0-0000000000000000"
    old.mkdir(parents=True)
    (old / "x.pkl").write_bytes(pickle.dumps(1))
    store.put("stage", "k", 1)
    assert old.exists()                               # used recently: kept
    ancient = 1e9                                     # 2001
    os.utime(old, (ancient, ancient))
    store.put("stage", "k", 1)
    assert not old.exists() and store.folder.exists()


# -- the commands ---------------------------------------------------------------------------

@pytest.fixture
def quantised_once(cache_dir, capsys):
    """`fbagen quantize` once: the design and its quantisation in the cache."""
    assert main(["quantize", str(HARDWARE)]) == 0
    out = capsys.readouterr()
    assert "design: from the cache" not in out.err
    return out.out


@pytest.mark.parametrize("argv", [
    ["quantize", str(HARDWARE)],
    ["simulate", str(HARDWARE), "--scenario", "square_0g5"],
    ["generate", str(HARDWARE), "--core-only", "--no-synth", "-o", "{tmp}/core"],
], ids=["quantize", "simulate", "generate"])
def test_a_second_command_skips_the_design_and_the_quantisation(quantised_once, argv, tmp_path,
                                                                monkeypatch, capsys):
    monkeypatch.setattr(cached, "design_controller", _redone)
    monkeypatch.setattr(cached, "fixed_design", _redone)
    argv = [a.format(tmp=tmp_path) for a in argv]
    assert main(argv) == 0
    out = capsys.readouterr()
    assert "design: from the cache (--no-cache to redo it)" in out.err
    if argv[0] == "quantize":
        assert out.out == quantised_once                      # the same output, byte for byte
        assert "quantise: from the cache" in out.err


@pytest.mark.parametrize("how", ["flag", "env", "changed file"])
def test_no_cache_or_a_changed_file_redoes_the_stages(quantised_once, how, tmp_path,
                                                      monkeypatch, capsys):
    monkeypatch.setattr(cached, "design_controller", _redone)
    config = HARDWARE
    argv = ["quantize", str(config)]
    if how == "flag":
        argv.append("--no-cache")
    elif how == "env":
        monkeypatch.setenv(cached.NO_CACHE_ENV, "1")
    else:
        config = tmp_path / "hardware.toml"
        config.write_text(HARDWARE.read_text().replace("noise_rms_lsb = 1.5",
                                                       "noise_rms_lsb = 1.25"))
        assert config.read_text() != HARDWARE.read_text()
        argv = ["quantize", str(config)]
    assert main(argv) == 1                                    # the stand-in ran: redone
    assert "AssertionError: the stage ran again" in capsys.readouterr().err


# -- the build ------------------------------------------------------------------------------

def test_a_build_from_the_cache_is_byte_identical_and_runs_no_stage(tmp_path, monkeypatch):
    """Cold (every stage runs, the products stored) and warm (every stage from the cache,
    each stage function replaced by one that fails): the same files, byte for byte."""
    store = C.StageCache(tmp_path / "cache")
    cfg = load_config(HARDWARE)
    opts = B.BuildOptions(synth=False, samples=40, top_samples=2)
    cold, _ = B.build_files(cfg, opts, cache=store)
    for name in ("float_stage", "paper_stage", "fixed_stage", "compare_stage", "spec_stage",
                 "hardware_stage", "generate_stage", "cosim_stage", "architecture_stage",
                 "filled_architectures", "_all_plots"):
        monkeypatch.setattr(orchestrate, name, _redone)
    lines = []
    warm, _ = B.build_files(cfg, opts, log=lines.append, cache=store)
    assert sorted(warm) == sorted(cold)
    for name in cold:
        assert warm[name] == cold[name], name
    assert "cosim: from the cache" in lines and "compare: from the cache" in lines
    # Another sample count is another co-simulation; the rest still comes from the cache.
    with pytest.raises(AssertionError, match="the stage ran again"):
        B.build_files(cfg, B.BuildOptions(synth=False, samples=41, top_samples=2),
                      cache=store)
