"""Issue 28: the long commands print their stages on stderr (fbagen/progress.py), and stdout
stays their output (one JSON object with ``--json``)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from fbagen.cli import common, design_commands, fixed_commands, main
from fbagen.config import load_config
from fbagen.design.synthesis import design_controller
from fbagen.fixed.pipeline import fixed_design
from fbagen.progress import is_progress_line, stage, steps
from fbagen.records import Record

HARDWARE = Path(__file__).resolve().parents[1] / "examples" / "hardware.toml"


@pytest.fixture(scope="module")
def hardware():
    """examples/hardware.toml designed and quantised once: ``(cfg, design, fd, err)``."""
    cfg = load_config(HARDWARE)
    design = design_controller(cfg)
    return (cfg, design, *fixed_design(cfg, design))



@pytest.fixture
def fast(monkeypatch, hardware):
    """The commands' design and quantisation replaced by ``hardware``'s, as stages still."""
    _, design, fd, err = hardware

    def designed(cfg, progress, *_):
        with stage(progress, "design"):
            return design

    def quantised(cfg, design, progress, *_):
        with stage(progress, "quantise"):
            return fd, err

    monkeypatch.setattr(common, "design_of", designed)
    monkeypatch.setattr(common, "quantise_of", quantised)


def run(capsys, argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert rc == 0, err
    return out, err.splitlines()


def stages(err: list[str], command: str) -> list[str]:
    """The stage names of ``err``'s start lines; every line is a progress line."""
    assert all(is_progress_line(ln) for ln in err), err
    prefix = f"fbagen: {command}: "
    return [ln[len(prefix):-len(" ...")] for ln in err if ln.endswith(" ...")]


def test_quantize_end_to_end_prints_its_stages_and_one_json_object(capsys):
    # The one real command: design, quantisation, the sensitivity loop, the table.
    out, err = run(capsys, ["quantize", HARDWARE, "--json"])
    assert json.loads(out)["name"] and out.count("\n}") == 1 and out.endswith("}\n")
    assert stages(err, "quantize") == ["design", "quantise", "coefficient sensitivity (widths)",
                                       "architectures (cost model)"]
    assert err[-1].startswith("fbagen: quantize: architectures (cost model): done (")


def test_compare_passes_the_printer_to_its_runs(capsys, monkeypatch, fast):
    summary = {"scenario": "budget", "samples": 3}

    @dataclasses.dataclass(frozen=True)
    class Summary(Record):                  # the JSON form is what the command prints
        def as_json(self):
            return summary

    def compare_summary(cfg, fd, sc, progress=None):
        for _ in steps(progress, "noise-floor runs", range(3)):
            pass
        return Summary(), None

    monkeypatch.setattr(fixed_commands, "compare_summary", compare_summary)
    out, err = run(capsys, ["compare", HARDWARE, "--json"])
    assert json.loads(out) == summary
    assert stages(err, "compare") == ["design", "quantise", "noise-floor runs"]
    assert err[-1].startswith("fbagen: compare: noise-floor runs: done (")


def test_figures_passes_the_printer_to_its_runs(capsys, monkeypatch, fast, tmp_path):
    def paper_figures(cfg, design, out, progress=None):
        for _ in steps(progress, "sine runs (Fig. 6)", range(3)):
            pass
        return [out / "fig6_sines.png"]

    monkeypatch.setattr(design_commands, "paper_figures", paper_figures)
    out, err = run(capsys, ["figures", HARDWARE, "-o", tmp_path / "figs"])
    assert out == f"{tmp_path / 'figs' / 'fig6_sines.png'}\n"
    assert stages(err, "figures") == ["design", "sine runs (Fig. 6)"]


def test_simulate_prints_its_stages(capsys, fast):
    out, err = run(capsys, ["simulate", HARDWARE, "--scenario", "sine_500hz", "--json"])
    assert json.loads(out)["scenario"] == "sine_500hz"
    assert stages(err, "simulate") == ["design", "scenario 'sine_500hz'"]


def test_generate_prints_its_stages(capsys, fast, tmp_path):
    out, err = run(capsys, ["generate", HARDWARE, "--core-only", "-o", tmp_path / "g",
                            "--no-synth", "--json"])
    assert json.loads(out)["core"]["module"]
    assert stages(err, "generate") == ["design", "quantise", "the core: emit"]
