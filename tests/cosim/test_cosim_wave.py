"""Waveforms of a co-simulation (fbagen.cosim.wave): ``fbagen cosim --wave``, and ``build``'s.

Short runs (tens of core samples): the waveform holds the emitted Verilog's names,
the window is cut around the first mismatch, and a failing build level writes its
waveform into the output directory.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fbagen.flow.stages import cosim_stage
from fbagen.cosim.front import Backend, cosimulate, cosimulate_top
from fbagen.cosim.wave import (CORE_MARKER, TOP_MARKER, WaveRequest, sample_window, trim_vcd,
                               vcd_rises, vcd_signals, wave_request)
from fbagen.errors import DesignError, FbagenError
from fbagen.export.lint import verilator_command
from fbagen.fixed.datapath import Dot
from fbagen.fixed.pipeline import budget_scenario
from fbagen.hdl.core import ControllerCore
from fbagen.hdl.hardware import build_hardware

CI = bool(os.environ.get("CI"))
needs_icarus = pytest.mark.skipif(shutil.which("iverilog") is None and not CI,
                                  reason="Icarus Verilog is not installed (apt-get install "
                                  "iverilog)")
needs_verilator = pytest.mark.skipif(verilator_command() is None and not CI,
                                     reason="verilator is not installed (pip install verilator)")
N = 30
HARDWARE = Path(__file__).resolve().parents[2] / "examples" / "hardware.toml"


def _names(path) -> set[str]:
    return set(vcd_signals(path.read_text().splitlines())[1])


def _marker_rises(path) -> list[int]:
    lines = path.read_text().splitlines()
    body, ids = vcd_signals(lines)
    return vcd_rises(lines, body, set(ids[CORE_MARKER]))


def _wrong_core(fd) -> ControllerCore:
    """A core whose first ``du`` coefficient is one LSB off: it fails at some sample."""
    dp = fd.datapath
    k = next(i for i, op in enumerate(dp.ops) if isinstance(op, Dot) and op.dst == "du")
    op = dp.ops[k]
    wrong = dataclasses.replace(op, coefs=(op.coefs[0] + 1,) + op.coefs[1:])
    return ControllerCore(datapath=dataclasses.replace(dp, ops=dp.ops[:k] + (wrong,)
                                                       + dp.ops[k + 1:]))


@pytest.mark.parametrize("path,window,message", [
    ("w.gtkw", None, "--wave must be a path ending in .vcd or .fst, not 'w.gtkw'"),
    ("w.vcd", "0", "--wave-window must be a positive integer or \"all\", not '0'"),
    ("w.vcd", "some", "--wave-window must be a positive integer or \"all\", not 'some'"),
])
def test_a_bad_wave_option_is_one_line(path, window, message):
    with pytest.raises(FbagenError) as exc:
        wave_request(path, window)
    assert str(exc.value) == message


def test_the_window_is_centred_on_the_first_mismatch():
    assert sample_window(None, 200, 20) == (0, 20)
    assert sample_window(100, 200, 20) == (90, 110)
    assert sample_window(3, 200, 20) == (0, 20)
    assert sample_window(199, 200, 20) == (180, 200)
    assert sample_window(50, 200, None) == (0, 200)
    assert wave_request("a.VCD", "all").window is None


def test_a_vcd_is_cut_with_every_value_at_the_cut(tmp_path):
    src = tmp_path / "a.vcd"
    src.write_text("$timescale 1 ns $end\n$scope module t $end\n$var wire 1 ! adc_valid $end\n"
                   "$var wire 4 \" dac_data $end\n$upscope $end\n$enddefinitions $end\n"
                   "#0\n$dumpvars\n0!\nb0 \"\n$end\n#10\n1!\n#20\n0!\nb11 \"\n#30\n1!\n"
                   "#40\n0!\nb101 \"\n#50\n1!\n#60\n0!\n")
    dst = tmp_path / "b.vcd"
    assert trim_vcd(src, dst, "adc_valid", 1, 2) == (30, 50)
    body = dst.read_text().split("$enddefinitions $end\n")[1]
    assert body.split() == ["#30", "$dumpvars", "1!", "b11", '"', "$end", "#40", "0!",
                            "b101", '"', "#50"]


def test_amaranth_writes_the_window_around_the_first_mismatch(hardware, tmp_path):
    cfg, fd = hardware
    sc = budget_scenario(cfg)
    core = _wrong_core(fd)
    whole = cosimulate(cfg, fd, sc, samples=N, core=core,
                       wave=WaveRequest(tmp_path / "all.vcd", None))
    m = whole.comparison.first.sample
    assert not whole.bit_exact and 3 <= m < N - 3
    rises = _marker_rises(whole.wave)
    assert len(rises) == N
    res = cosimulate(cfg, fd, sc, samples=N, core=core, wave=WaveRequest(tmp_path / "w.vcd", 6))
    assert res.wave == tmp_path / "w.vcd" and "dac_data" in _names(res.wave)
    assert _marker_rises(res.wave) == rises[m - 3:m + 3]
    assert res.as_json()["wave"] == str(tmp_path / "w.vcd")


def test_amaranth_refuses_fst_in_one_line(hardware, tmp_path):
    cfg, fd = hardware
    with pytest.raises(DesignError, match="the amaranth backend writes VCD"):
        cosimulate(cfg, fd, budget_scenario(cfg), samples=N,
                   wave=WaveRequest(tmp_path / "w.fst"))


@pytest.mark.parametrize("backend,suffix", [
    pytest.param(Backend.ICARUS, "vcd", marks=needs_icarus),
    pytest.param(Backend.ICARUS, "fst", marks=needs_icarus),
    pytest.param(Backend.VERILATOR, "vcd", marks=needs_verilator)])
def test_the_simulators_write_their_own_waveform(hardware, tmp_path, backend, suffix):
    cfg, fd = hardware
    res = cosimulate(cfg, fd, budget_scenario(cfg), samples=N, backend=backend,
                     wave=WaveRequest(tmp_path / f"w.{suffix}", 10))
    assert res.bit_exact
    data = res.wave.read_bytes()
    if suffix == "fst":
        assert data[:1] == b"\x00" and len(data) > 100      # FST's header block
        return
    assert {"adc_data", "adc_valid", "dac_data", "status"} <= _names(res.wave)
    assert len(_marker_rises(res.wave)) == 10


def test_a_failing_build_level_writes_its_waveform(hardware):
    cfg, fd = hardware
    hw = build_hardware(cfg, fd)
    wrong = dataclasses.replace(hw, core=_wrong_core(fd))
    out = cosim_stage(cfg, fd, wrong, Backend.AMARANTH, N, 1)
    core, top = out.runs
    assert not core.passed and core.wave == "cosim_core.vcd"
    assert top.passed and top.wave is None and "wave" not in top.as_json()
    assert list(out.wave_files) == ["cosim_core.vcd"] and "wave_files" not in out.as_json()
    lines = out.wave_files["cosim_core.vcd"].decode().splitlines()
    assert "dac_data" in vcd_signals(lines)[1]


@needs_icarus
def test_the_pins_waveform_is_cut_at_the_cnv_edges(hardware, tmp_path):
    cfg, fd = hardware
    res = cosimulate_top(cfg, fd, budget_scenario(cfg), samples=4, backend=Backend.ICARUS,
                         wave=WaveRequest(tmp_path / "top.vcd", 2))
    assert res.bit_exact
    lines = res.wave.read_text().splitlines()
    body, ids = vcd_signals(lines)
    assert {"adc_cnv", "dac_sdin", "dac_data"} <= set(ids)
    assert len(vcd_rises(lines, body, set(ids[TOP_MARKER]))) == 2


@pytest.mark.parametrize("args, message", [
    (("--wave", "w.txt"), "--wave must be a path ending in .vcd or .fst, not 'w.txt'"),
    (("--wave", "w.vcd", "--wave-window", "-2"),
     "--wave-window must be a positive integer or \"all\", not '-2'"),
    (("--wave-window", "5"), "cosim: --wave-window needs --wave FILE.vcd|FILE.fst"),
])
def test_the_cosim_wave_options_are_checked_before_any_work(args, message):
    proc = subprocess.run([sys.executable, "-m", "fbagen.cli", "cosim", str(HARDWARE),
                           "--samples", "10", *args], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [f"fbagen: error: {message}"]
