"""Fuzzing the design space: valid design files whose values make the design infeasible.

:mod:`tests.test_fuzz_config` fuzzes the syntax (a file that does not load);
this one starts from ``examples/hardware.toml`` and changes one or two values
to something well-formed but hostile: horizons that do not reach past the
delay, tiny or huge weights, delays that miss the hardware latency, converter
full scales that break the overflow proof, word lengths too short for the
criteria, observer poles at the unit circle, clocks and rates with a
non-integer period, SPI and UART rates the parts cannot run. Every such file
must either give a design (``fbagen quantize`` and ``fbagen generate
--core-only|--board --no-synth`` succeed, the overflow proved) or be refused
with a :class:`~fbagen.errors.FbagenError` whose message is one printable
line naming a design-file key to change; never another exception.

Most cases run through the library (the stages the commands run, without
writing Verilog); a few through the CLI, which must exit with 2 and print one
``fbagen: error:`` line. The runs are derandomised, so CI sees the same cases
every time; ``FBAGEN_FUZZ_EXAMPLES=N`` runs N random ones to hunt for new bugs.
"""

from __future__ import annotations

import contextlib
import copy
import io
import os
import re
import tempfile
import time
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, note, settings
from hypothesis import strategies as st

from fbagen.cli import main
from fbagen.config import load_config
from fbagen.design.synthesis import design_controller, loop_setup
from fbagen.errors import FbagenError
from fbagen.fixed.design import quantize_design
from fbagen.fixed.pipeline import fixed_design
from fbagen.hdl.hardware import build_core, build_top
from test_fuzz_config import BASES, one_printable_line, toml_dumps

ROOT = Path(__file__).resolve().parents[1]

#: The hardware example with the Riccati recursion: the batch gain to 1e-9 (the gains
#: test), in milliseconds instead of seconds.
BASE = copy.deepcopy(BASES["hardware"])
BASE["mpc"]["method"] = "riccati"

#: Hostile values per key. Values that take long to refuse (a 100-sample delay, a
#: 1e-9 LSB budget: tens of seconds each) are left out; the exploration runs showed
#: them refused with the key named.
VALUES: dict[tuple[str, str], list] = {
    ("mpc", "horizon"): [1, 2, 3, 4, 5, 10, 11, 14, 19],
    ("mpc", "r"): [1e-30, 1e-9, 1e3, 1e12, 1e30],
    ("mpc", "q_state"): [[0.0, 0.0, 0.0], [2e-3, 0.0, 5e-5], [2e21, 0.0, 5e19],
                         [0.0, 0.0, 5e7], [2e9, 1e9, 5e7]],
    ("mpc", "q_buffer"): [0.0, 1e-9, 1e9],
    ("plant", "delay_s"): [1e-5, 9.5e-5, 1.01e-4, 1.1e-4, 2e-4],
    ("plant", "delay_samples"): [0.5, 9.25, 10.5, 10.999],
    ("hdl", "analog_delay_s"): [0.0, 9.7e-5, 9.8e-5, 1e-3],
    ("adc", "full_scale"): [0.01, 1.0, 25.0, 1e6, 1e12],
    ("dac", "full_scale"): [0.01, 1.0, 10.0, 1e12],
    ("adc", "bits"): [2, 8, 12, 24, 32],
    ("dac", "bits"): [2, 4, 21, 24, 32],
    ("adc", "noise_rms_lsb"): [1e4, 1e8],
    ("fixed", "coef_bits"): [4, 30, 32],
    ("fixed", "frac_bits"): [0, 48],
    ("fixed", "max_frac_bits"): [0, 2],
    ("fixed", "max_coef_bits"): [18, 19],
    ("fixed", "noise_ratio_db"): [-400.0, -200.0],
    ("fixed", "bandwidth_tol_pct"): [1e-9],
    ("fixed", "pole_tol"): [1e-12],
    ("fixed", "input_full_scale"): [10.0, 1e9],
    ("fixed", "adc_noise_sigmas"): [1e6],
    ("observer", "mu_step_std"): [1e-12, 1e-6, 1e6],
    ("observer", "measurement_std"): [1e-12, 1e3],
    ("observer", "poles"): [[0.5, 0.5, 0.5], [0.999, 0.998, 0.997], [0.9, 0.8, 0.7],
                            [0.99, 0.5, -0.9], [1.5, 0.5, 0.5]],
    ("model", "hold"): ["ramp"],
    ("sampling", "rate_hz"): [99999.0, 33333.3, 1e3],
    ("hdl", "clock_hz"): [99.9e6, 10e6, 200e6, 100.5e6, 1e9],
    ("hdl", "adc_sck_hz"): [1e3, 1e6, 50e6],
    ("hdl", "dac_sclk_hz"): [1e5, 50e6],
    ("hdl", "telemetry_baud"): [115200.0, 3e6],
    ("hdl", "lanes"): [1, 3],
}

#: Every key a refusal may name (the schema's dotted keys); a scenario key is
#: ``scenario.<name>.<key>``.
KEYS = sorted({f"{t}.{k}" for t, table in BASE.items() if isinstance(table, dict)
               for k in table} | {".".join(k) for k in VALUES}
              | {"plant.delay_samples", "observer.poles", "observer.velocity_std",
                 "observer.measurement_std", "fixed.frac_bits", "fixed.max_frac_bits",
                 "fixed.max_coef_bits", "hdl.lanes", "hdl.architecture"})
_SCENARIO_KEY = re.compile(r"(?<![\w.])scenario\.\w+\.\w+")

EXPLORE = int(os.environ.get("FBAGEN_FUZZ_EXAMPLES", "0"))
EXAMPLES = EXPLORE or 30


def _mutate(doc: dict, key: tuple[str, str], value) -> None:
    table, name = key
    if key == ("observer", "poles"):
        doc["observer"] = {"mode": "poles", "poles": value}
    elif key == ("plant", "delay_samples"):
        doc["plant"].pop("delay_s", None)
        doc["plant"]["delay_samples"] = value
    elif key == ("hdl", "lanes"):
        doc["hdl"].update(architecture="serial", lanes=value)
    elif key == ("fixed", "frac_bits"):
        doc["fixed"]["frac_bits"] = {g: value for g in ("xhat", "vhat", "muhat", "u")}
    else:
        doc[table][name] = value


def design_file(edits: dict, tmp: Path) -> Path:
    doc = copy.deepcopy(BASE)
    for key, value in edits.items():
        _mutate(doc, key, value)
    path = tmp / "design.toml"
    path.write_text(toml_dumps(doc), encoding="utf-8")
    return path


def names_a_key(msg: str) -> bool:
    return bool(_SCENARIO_KEY.search(msg)) or any(
        re.search(r"(?<![\w.])" + re.escape(k) + r"(?![\w])", msg) for k in KEYS)


def run_stages(path: Path) -> str | None:
    """What ``quantize`` and ``generate --core-only|--board --no-synth`` run, without
    writing Verilog: ``None`` for a design, else the refusal (any other exception escapes)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)   # as the CLI does
            cfg = load_config(path)
            fd, _ = fixed_design(cfg, design_controller(cfg))
            assert fd.overflow_proved
            build_core(cfg, fd)
            top, _ = build_top(cfg, fd)
            top.discard()
    except FbagenError as exc:
        return str(exc)
    return None


def check_refusal(msg: str | None) -> None:
    if msg is None:
        return
    assert one_printable_line(msg), repr(msg)
    assert names_a_key(msg), msg


COUNTS = {"refused": 0, "designed": 0}


@st.composite
def hostile(draw):
    keys = draw(st.lists(st.sampled_from(sorted(VALUES)), min_size=1, max_size=2,
                         unique=True))
    return {k: draw(st.sampled_from(VALUES[k])) for k in keys}


def test_fuzz_the_design_space():
    """Every hostile design file gives a design or a one-line refusal naming a key."""
    COUNTS.update(refused=0, designed=0)
    t = time.perf_counter()

    @settings(max_examples=EXAMPLES, deadline=None, derandomize=not EXPLORE, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(hostile())
    def fuzz(edits):
        note(repr(edits))
        with tempfile.TemporaryDirectory() as tmp:
            msg = run_stages(design_file(edits, Path(tmp)))
        check_refusal(msg)
        COUNTS["refused" if msg else "designed"] += 1

    fuzz()
    print(f"design space: {COUNTS['refused']} refused, {COUNTS['designed']} designed, "
          f"in {time.perf_counter() - t:.1f} s")
    assert COUNTS["refused"] >= EXAMPLES // 2     # hostile values: most are refused


def test_a_dac_wider_than_the_frame_is_refused(tmp_path):
    """``dac.bits = 24`` with the board: one line naming ``dac.bits`` (it raised a bare
    ``ValueError: bits must be an integer from 2 to 20``)."""
    msg = run_stages(design_file({("dac", "bits"): 24}, tmp_path))
    assert msg == "dac.bits must be at most 20 for the AD5791 that the top level drives, not 24"


# ---------------------------------------------------------------- what the fuzzer found

#: The paper's weights and ADC range (the hardware example before its robust retune, where
#: the fuzzer found these refusals; the retuned example's smaller gains design them or
#: refuse them for a different reason).
PAPER_WEIGHTS = {("mpc", "q_state"): [2.0e9, 0.0, 5.0e7], ("adc", "full_scale"): 50.0}


@pytest.mark.parametrize("edits, message", [
    # A horizon that does not reach past the delay gives a zero gain: KeyError: 'du'.
    ({("mpc", "horizon"): 5},
     "mpc.horizon = 5 does not reach past the loop delay (10 samples): no control inside the "
     "horizon changes a weighted state, so the MPC gain is zero, the loop is open and overflow "
     "cannot be proved; raise mpc.horizon above 10 (the paper uses 500)"),
    # Just past it the loop is unstable: "fixed: the fixed-point loop is unstable", no key.
    ({**PAPER_WEIGHTS, ("mpc", "horizon"): 11},
     "mpc: the closed loop is unstable (spectral radius 1.00936 with full-state feedback "
     "against the ZOH truth plant): overflow cannot be proved; raise mpc.horizon (now 11, the "
     "loop delay is 10 samples) or change mpc.q_state or mpc.r (fbagen design shows the loop)"),
    ({**PAPER_WEIGHTS, ("mpc", "r"): 1e30},
     "mpc: the closed loop is unstable (spectral radius 1 with full-state feedback against the "
     "ZOH truth plant): overflow cannot be proved; raise mpc.horizon (now 500, the loop delay "
     "is 10 samples) or change mpc.q_state or mpc.r (fbagen design shows the loop)"),
    # The ramp model's Kalman observer against the DAC's ZOH (paper's weights; 1.091).
    ({**PAPER_WEIGHTS, ("model", "hold"): "ramp", ("adc", "full_scale"): 25.0,
      ("adc", "noise_rms_lsb"): 0.0},
     'model.hold = "ramp": the observer loop is unstable (spectral radius 1.09069 against the '
     "ZOH truth plant; with full-state feedback it is 0.92711): the observer predicts a ramping "
     'U but the DAC holds it, and overflow cannot be proved; set model.hold = "zoh"'),
])
def test_refusals_found_by_the_fuzzer(tmp_path, edits, message):
    assert run_stages(design_file(edits, tmp_path)) == message


@pytest.mark.parametrize("edits", [
    # 8-bit starting coefficients made the first (provisional) loop unstable, which was
    # refused; the coefficients are widened from fixed.coef_bits until the loop meets the
    # pole and bandwidth tolerances, so that is the widening's job.
    {("fixed", "coef_bits"): 8},
    # Observer poles at 0.997-0.999: the reading error is above -10 dB already at 1 Hz,
    # and the bandwidth search (a root bracket) raised ValueError.
    {("observer", "poles"): [0.999, 0.998, 0.997]},
], ids=["coef_bits_8", "slow_observer"])
def test_designs_the_fuzzer_found_refused_or_crashing(tmp_path, edits):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        cfg = load_config(design_file(edits, tmp_path))
        quantize_design(design_controller(cfg), loop_setup(cfg),
                        adc_noise_lsb=cfg.adc.noise_rms_lsb, spec=cfg.fixed,
                        band_hz=cfg.analysis.noise_band_hz)


# ---------------------------------------------------------------- through the CLI

def _cli(argv: list[str]) -> tuple[int, str, str]:
    so, se = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        rc = main(argv)
    return rc, so.getvalue(), se.getvalue()


@pytest.mark.parametrize("edits, command", [
    ({("mpc", "horizon"): 3}, "quantize"),
    ({("mpc", "horizon"): 14}, "core"),
    ({**PAPER_WEIGHTS, ("model", "hold"): "ramp"}, "quantize"),
    ({("dac", "full_scale"): 1.0}, "core"),
    ({("mpc", "q_state"): [2e9, 1e9, 5e7], ("hdl", "clock_hz"): 99.9e6}, "board"),
])
def test_the_cli_refuses_in_one_line(tmp_path, edits, command):
    path, out = design_file(edits, tmp_path), tmp_path / "out"
    argv = {"quantize": ["quantize", str(path)],
            "core": ["generate", str(path), "--core-only", "-o", str(out), "--no-synth"],
            "board": ["generate", str(path), "--board", "arty_a7_35", "-o", str(out),
                      "--no-synth"]}[command]
    rc, stdout, stderr = _cli(argv)
    assert (rc, stdout) == (2, ""), stderr
    # one error line, after the stage lines of the work that ran before the refusal
    *stages, error = stderr.splitlines()
    assert all(line.startswith(f"fbagen: {argv[0]}: ") for line in stages), stderr
    assert error.startswith("fbagen: error: ") and stderr.endswith("\n"), stderr
    assert names_a_key(error) and error[len("fbagen: error: "):] == run_stages(path)
    assert not out.exists()
