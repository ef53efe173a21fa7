"""fbagen/progress.py: stage lines, the done line's seconds, the count's throttling off a
tty; and the stages that take its callback (the commands' lines: test_cli_progress.py)."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from fbagen.config import load_config
from fbagen.design.synthesis import design_controller
from fbagen.fixed.pipeline import fixed_design
from fbagen.fixed.comparison import noise_floor_check
from fbagen.fixed.summary import coefficient_sensitivity
from fbagen.model.truth import truth_plant
from fbagen.progress import (ProgressPrinter, done_line, is_progress_line, stage, start_line,
                             steps)

HARDWARE = Path(__file__).resolve().parents[1] / "examples" / "hardware.toml"


class Clock:
    """A clock the test moves by hand."""

    def __init__(self):
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def printer(stream=None, **kw):
    clock = Clock()
    return ProgressPrinter("compare", io.StringIO() if stream is None else stream,
                           clock=clock, **kw), clock


def test_a_stage_is_a_start_and_a_done_line_with_its_seconds():
    p, clock = printer()
    with stage(p, "quantise"):
        clock.t += 4.26
    assert p.stream.getvalue().splitlines() == ["fbagen: compare: quantise ...",
                                                "fbagen: compare: quantise: done (4.3 s)"]
    assert p.times == {"quantise": pytest.approx(4.26)}


def test_the_line_formats_are_the_builds():
    assert start_line("design") == "design ..."
    assert done_line("design", 3.94) == "design: done (3.9 s)"


def test_an_exception_skips_the_done_line():
    p, _ = printer()
    with pytest.raises(ValueError):
        with stage(p, "design"):
            raise ValueError("refused")
    assert p.stream.getvalue().splitlines() == ["fbagen: compare: design ..."]


def test_off_a_tty_a_count_line_comes_at_most_every_interval():
    p, clock = printer(interval_s=5.0, width=10)
    for _ in steps(p, "runs", range(10)):
        clock.t += 2.0                   # each unit takes 2 s: a line every third unit
    lines = p.stream.getvalue().splitlines()
    assert lines == ["fbagen: compare: runs ...",
                     "fbagen: compare: runs [###.......] 3/10, 6.0 s",
                     "fbagen: compare: runs [######....] 6/10, 12.0 s",
                     "fbagen: compare: runs [#########.] 9/10, 18.0 s",
                     "fbagen: compare: runs: done (20.0 s)"]


def test_a_fast_loop_off_a_tty_is_two_lines():
    p, clock = printer()
    for _ in steps(p, "runs", range(1000)):
        clock.t += 0.001
    assert [ln.split(" ...")[0].split(": done")[0] for ln in
            p.stream.getvalue().splitlines()] == ["fbagen: compare: runs"] * 2


def test_on_a_tty_the_bar_is_redrawn_in_place_and_cleared_by_the_next_line():
    p, clock = printer(Tty(), width=4)
    p("cases", 0, 4)
    clock.t += 1.0
    p("cases", 2, 4, "1 failed")
    clock.t += 0.01                      # within the redraw interval: not drawn
    p("cases", 3, 4, "1 failed")
    clock.t += 1.0
    p("cases", 4, 4, "1 failed")
    assert p.stream.getvalue() == (
        "fbagen: compare: cases ...\n"
        "\rfbagen: compare: cases [##..] 2/4, 1 failed, 1.0 s\x1b[K"
        "\r\x1b[Kfbagen: compare: cases: done (2.0 s), 1 failed\n")


def test_the_stream_is_stderr_at_each_write(capsys):
    p = ProgressPrinter("figures")
    p.log("a note")
    with stage(p, "design"):
        pass
    out, err = capsys.readouterr()
    assert out == ""
    assert err.splitlines()[0] == "fbagen: figures: a note"
    assert err.splitlines()[1:] == ["fbagen: figures: design ...",
                                    err.splitlines()[2]]
    assert err.splitlines()[2].startswith("fbagen: figures: design: done (")


def test_no_callback_is_silent():
    with stage(None, "design"):
        pass
    assert list(steps(None, "runs", iter("abc"))) == ["a", "b", "c"]


@pytest.mark.parametrize("kw, message", [
    ({"command": ""}, "command must be a non-empty string, not ''"),
    ({"interval_s": -1}, "interval_s must be a non-negative number, not -1"),
    ({"width": 0}, "width must be a positive integer, not 0"),
])
def test_bad_arguments_are_refused(kw, message):
    with pytest.raises(ValueError, match=message):
        ProgressPrinter(**{"command": "x", **kw})


@pytest.mark.parametrize("line, progress", [
    ("fbagen: compare: design ...", True),
    ("fbagen: compare: design: done (6.1 s)", True),
    ("fbagen: sweep: cases: done (12.0 s), 1 failed, 0 refused", True),
    ("fbagen: compare: runs [###.......] 3/10, 6.0 s", True),
    ("fbagen: sweep: cases [##..] 2/4, 1 failed, 0 refused, 1.0 s", True),
    ("fbagen: build: design ...", True),
    ("fbagen: error: observer.mode must be ...", False),
    ("fbagen: warning: the loop is UNSTABLE if ...", False),
    ("fbagen: compare: a note", False),
    ("fbagen: co-simulation of the core ...", False),
])
def test_progress_lines_are_told_from_the_rest(line, progress):
    assert is_progress_line(line) is progress


def test_every_line_the_printer_prints_is_a_progress_line():
    p, clock = printer(interval_s=0.0)
    for _ in steps(p, "runs", range(3)):
        clock.t += 1.0
    with stage(p, "design"):
        pass
    assert all(is_progress_line(ln) for ln in p.stream.getvalue().splitlines())


# ----------------------------------------------------------------- the stages' callbacks

def recorder():
    calls = []
    return calls, lambda what, done, total: calls.append((what, done, total))


@pytest.fixture(scope="module")
def hardware():
    """examples/hardware.toml designed and quantised once: ``(cfg, design, fd, err)``."""
    cfg = load_config(HARDWARE)
    design = design_controller(cfg)
    return (cfg, design, *fixed_design(cfg, design))


@pytest.mark.filterwarnings("ignore:nperseg")      # a short record: one Welch segment
def test_the_noise_floor_runs_are_counted(hardware):
    cfg, _, fd, _ = hardware
    calls, progress = recorder()
    noise_floor_check(cfg, fd, samples=4096, progress=progress)
    what = "noise-floor runs (4096 samples at zero input)"
    assert calls == [(what, 0, 3), (what, 1, 3), (what, 2, 3), (what, 3, 3)]


def test_the_coefficient_widths_are_counted(hardware):
    cfg, _, fd, _ = hardware
    calls, progress = recorder()
    coefficient_sensitivity(fd, truth_plant(cfg.plant, cfg.delay_s, cfg.t0), widths=(12, 16),
                            progress=progress)
    what = "coefficient sensitivity (widths)"
    assert calls == [(what, 0, 2), (what, 1, 2), (what, 2, 2)]
