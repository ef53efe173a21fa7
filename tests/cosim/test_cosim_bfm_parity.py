"""Every converter check x every backend: the same violation gives the same message.

The checks are one table (fbagen/hdl/checks.py): the Python models run it,
the C++ header (hdl_templates/fbagen_bfm.h.j2, the Verilator harness's) and
the Verilog models (hdl_templates/converter_models.v.j2, the Icarus and xsim
testbench's) are rendered from it. Each script of tests/cosim/bfm_scripts.py
breaks one check once; the three model sets are driven with it directly (the
C++ one from a small g++ driver, the Verilog one from a clock-less Icarus
driver), so the whole table costs one compile per language.
"""

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from fbagen.cosim.bfm import Ad4003Model, Ad5791Model, ProtocolError
from fbagen.resources import render
from fbagen.cosim.backends.verilator_top_source import BFM_HEADER, _adc_part, _dac_part, bfm_header
from fbagen.hdl.checks import FORMAT_CHECKS, TIMING_CHECKS, template_context, timing_check

from bfm_scripts import ADC, CLOCK, DAC, SCRIPTS, script_text

HERE = Path(__file__).parent
CI = bool(os.environ.get("CI"))
needs_gxx = pytest.mark.skipif(not CI and shutil.which("g++") is None, reason="g++ is missing")
needs_iverilog = pytest.mark.skipif(not CI and shutil.which("iverilog") is None,
                                    reason="iverilog is not installed (apt-get install iverilog)")
NAMES = list(SCRIPTS)


def python_results() -> dict:
    out = {}
    for name, (kind, pins) in SCRIPTS.items():
        model = Ad4003Model(ADC, CLOCK) if kind == "adc" else Ad5791Model(DAC, CLOCK)
        try:
            for p in pins:
                model.step(*p)
            out[name] = "OK"
        except ProtocolError as exc:
            out[name] = str(exc)
    return out


@pytest.fixture(scope="module")
def py():
    return python_results()


@pytest.fixture(scope="module")
def cpp(tmp_path_factory):
    if shutil.which("g++") is None and not os.environ.get("CI"):
        pytest.skip("g++ is not installed (CI installs it: apt-get install g++)")
    d = tmp_path_factory.mktemp("bfm-cpp")
    (d / BFM_HEADER).write_text(bfm_header())
    (d / "parts.h").write_text(f"const fbagen::Ad4003Part kAdc = {_adc_part(ADC, CLOCK)};\n"
                               f"const fbagen::Ad5791Part kDac = {_dac_part(DAC, CLOCK)};\n"
                               f"constexpr double kClockHz = {CLOCK!r};\n")
    build = subprocess.run(["g++", "-std=c++17", "-O1", "-Wall", "-Wextra", "-Werror", "-I", str(d),
                            "-o", str(d / "driver"), str(HERE / "bfm_driver.cpp")],
                           capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stderr
    run = subprocess.run([str(d / "driver")], input=script_text(), capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    out = {}
    for ln in run.stdout.splitlines():
        _, name, msg = ln.split(" ", 2)
        out[name] = msg
    return out


def _verilog_script() -> list[str]:
    words = []
    for k, (kind, pins) in enumerate(SCRIPTS.values()):
        words.append(f"{0x200 | k:03x}")
        for p in pins:
            v = 0
            for bit in p:
                v = (v << 1) | bit
            words.append(f"{(0x000 if kind == 'adc' else 0x100) | v:03x}")
        words.append("300")
    return words


@pytest.fixture(scope="module")
def verilog(tmp_path_factory):
    if shutil.which("iverilog") is None and not os.environ.get("CI"):
        pytest.skip("iverilog is not installed (CI installs it: apt-get install iverilog)")
    d = tmp_path_factory.mktemp("bfm-verilog")
    words = _verilog_script()
    (d / "script.hex").write_text("\n".join(words) + "\n")
    ctx = template_context(CLOCK, ADC, DAC)
    tb = render("bfm_parity_tb.v.j2", script_file="script.hex", script_words=len(words),
                         clock_hz=repr(CLOCK), adc_bits=ADC.bits, fields={"adc": (ADC.bits - 1, 0)},
                         adc_part=ADC.name, dac_part=DAC.name, limits=ctx["limits"],
                         checks=ctx["check_by_key"], formats=ctx["format_by_key"])
    (d / "tb.v").write_text(tb)
    comp = subprocess.run(["iverilog", "-g2005", "-o", "tb.vvp", "tb.v"], cwd=d,
                          capture_output=True, text=True, timeout=300)
    assert comp.returncode == 0, comp.stderr + comp.stdout
    run = subprocess.run(["vvp", "-n", "tb.vvp"], cwd=d, capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    out, name, msg = {}, None, None
    for ln in run.stdout.splitlines():
        if ln.startswith("S "):
            name, msg = NAMES[int(ln[2:])], "OK"
        elif ln.startswith("PROTOCOL ") and msg == "OK":
            msg = ln[len("PROTOCOL "):]
        elif ln == "E":
            out[name] = msg
    return out


def test_every_check_of_the_table_has_a_script():
    keys = {c.key for c in TIMING_CHECKS} | {f.key for f in FORMAT_CHECKS}
    assert keys == {n for n in SCRIPTS if not n.startswith("ok_")}


@pytest.mark.parametrize("name", NAMES)
def test_each_script_breaks_its_own_check_in_python(py, name):
    msg = py[name]
    if name.startswith("ok_"):
        assert msg == "OK"
    elif name in {c.key for c in TIMING_CHECKS}:
        c = timing_check(name)
        head, tail = c.what.split("{}")
        limit = getattr(ADC if c.part == "AD4003" else DAC, c.limit)
        assert re.fullmatch(rf"{c.part} {c.symbol} violated: {re.escape(head)}[0-9.]+ ns"
                            rf"{re.escape(tail)}, needs >= {limit:g} ns", msg), msg
    else:
        text = next(f for f in FORMAT_CHECKS if f.key == name).constant(
            ADC if name.startswith("adc") else DAC)
        assert re.fullmatch(re.sub(r"\\{\w+\\}", "[0-9]+", re.escape(text)), msg), msg


@needs_gxx
@pytest.mark.parametrize("name", NAMES)
def test_the_cpp_models_give_the_same_message(py, cpp, name):
    assert cpp[name] == py[name]


@needs_iverilog
@pytest.mark.parametrize("name", NAMES)
def test_the_verilog_models_give_the_same_message(py, verilog, name):
    assert verilog[name] == py[name]
