"""Issue 28, round 2: ``--version``; every check the inputs allow before the first stage; the
messages that were wrong or missing (the Verilator build note, the observer gain, what
"bit-exact" rests on)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

import fbagen
from fbagen.cli import cached
from fbagen.cli.app import main
from fbagen.cli.parser import build_parser

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper.toml"
HARDWARE = ROOT / "examples" / "hardware.toml"


def fbagen_cli(*args: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "FBAGEN_TRACEBACK"}
    env["MPLBACKEND"] = "Agg"
    return subprocess.run([sys.executable, "-m", "fbagen.cli", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300, env=env)


def test_version():
    proc = fbagen_cli("--version")
    assert (proc.returncode, proc.stdout, proc.stderr) == (0, f"fbagen {fbagen.__version__}\n",
                                                           "")


# ----------------------------------------------------------------- checks before any stage

@pytest.fixture
def no_design(monkeypatch):
    """Every stage that designs fails the test: a refusal must come before them."""
    def expensive(*a, **k):
        raise AssertionError("the design ran before the inputs were checked")
    # The commands design and quantise through the stage cache's one product function.
    monkeypatch.setattr(cached, "_product", expensive)
    monkeypatch.setattr(cached, "design_controller", expensive)
    monkeypatch.setattr(cached, "fixed_design", expensive)


MISSING = "/nonexistent/dir"

EARLY = [
    (("simulate", HARDWARE, "--scenario", "nosuch"),
     'scenario "nosuch" is not in the design file: the name must be one of square_0g5, '
     "square_2g5, sine_25hz, sine_200hz, sine_500hz, chirp, noise"),
    (("simulate", HARDWARE, "--scenario", "chirp", "--plot", f"{MISSING}/run.png"),
     f"simulate: --plot '{MISSING}/run.png': '{MISSING}' is not a directory fbagen can write "
     f"in"),
    (("simulate", HARDWARE, "--scenario", "chirp", "--plot", "run.pdf"),
     "--plot must be a path ending in .png, not 'run.pdf'"),
    (("compare", HARDWARE, "--scenario", "nosuch"),
     'scenario "nosuch" is not in the design file: the name must be one of square_0g5, '
     "square_2g5, sine_25hz, sine_200hz, sine_500hz, chirp, noise"),
    (("compare", HARDWARE, "--plot", f"{MISSING}/c.png"),
     f"compare: --plot '{MISSING}/c.png': '{MISSING}' is not a directory fbagen can write in"),
    (("noise", HARDWARE, "--plot", f"{MISSING}/n.png"),
     f"noise: --plot '{MISSING}/n.png': '{MISSING}' is not a directory fbagen can write in"),
    (("overload", HARDWARE, "--cosim", "none", "--plot", f"{MISSING}/o.png"),
     f"overload: --plot '{MISSING}/o.png': '{MISSING}' is not a directory fbagen can write in"),
    (("cosim", HARDWARE, "--scenario", "nosuch"),
     'scenario "nosuch" is not in the design file: the name must be one of square_0g5, '
     "square_2g5, sine_25hz, sine_200hz, sine_500hz, chirp, noise"),
    (("cosim", HARDWARE, "--wave", f"{MISSING}/w.vcd"),
     f"cosim: --wave '{MISSING}/w.vcd': '{MISSING}' is not a directory fbagen can write in"),
    (("cosim", HARDWARE, "--wave", "w.fst"),
     "the amaranth backend writes VCD (its simulator's writer), not FST: pass --wave w.vcd, "
     "or use --backend verilator or icarus for FST"),
    (("cosim", HARDWARE, "--retune-at", "5"), "cosim: --retune-at needs --retune NEW.toml"),
    (("cosim", HARDWARE, "--uart-capture", "x.bin"),
     "cosim: --uart-capture needs --top (the telemetry UART is the top level's)"),
    (("cosim", HARDWARE, "--top", "--retune", PAPER, "--retune-at", "5"),
     f"cosim: --retune needs a runtime-coefficient design (hdl.coefficients = \"runtime\" in "
     f"{HARDWARE}), not 'constant'"),
    (("cosim", ROOT / "examples" / "runtime.toml", "--top", "--retune", "nosuch.toml",
      "--retune-at", "5"),
     "cannot read design file 'nosuch.toml': No such file or directory"),
    (("cosim", HARDWARE, "--duration", "inf"),
     "--duration must be a finite positive number of seconds, not inf"),
    (("generate", HARDWARE, "--board", "nosuch", "-o", "/tmp/fbagen-never-written"),
     None),       # the board's own message; checked only to come before the design
]


@pytest.mark.parametrize("args, message", EARLY, ids=[" ".join(map(str, a[:1] + a[2:]))[:50]
                                                      for a, _ in EARLY])
def test_what_the_inputs_refuse_is_refused_before_any_stage(no_design, capsys, args, message):
    assert main([str(a) for a in args]) == 2
    out, err = capsys.readouterr()
    lines = err.splitlines()
    assert out == "" and len(lines) == 1 and lines[0].startswith("fbagen: error: "), err
    if message is not None:
        assert lines[0] == f"fbagen: error: {message}"


def test_figures_refuses_an_output_under_a_file_before_the_design(no_design, capsys,
                                                                  tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert main(["figures", str(PAPER), "-o", str(blocker / "figs")]) == 2
    assert capsys.readouterr().err == (f"fbagen: error: output directory "
                                       f"{str(blocker / 'figs')!r} cannot be made: "
                                       f"{str(blocker)!r} is a file\n")


def test_figures_may_write_into_an_existing_directory_of_its_own(tmp_path):
    from fbagen.export.atomic import check_output_dir
    (tmp_path / "fig3_bode.png").write_bytes(b"")
    check_output_dir(tmp_path, replaced=False)        # no manifest needed: not replaced


def test_an_output_file_that_is_a_directory_is_refused(tmp_path):
    from fbagen.errors import FbagenError
    from fbagen.export.atomic import check_output_file
    with pytest.raises(FbagenError) as e:
        check_output_file(tmp_path, "cosim: --wave")
    assert str(e.value) == f"cosim: --wave {str(tmp_path)!r} is a directory; pass a file path"
    check_output_file(tmp_path / "w.vcd", "cosim: --wave")


# ----------------------------------------------------------------- the Verilator build note

@pytest.mark.parametrize("built", [True, False])
def test_cosim_says_a_verilator_build_only_when_one_happens(monkeypatch, capsys, built):
    import fbagen.cli.commands as commands
    real = commands.cosimulate

    def on_amaranth(cfg, fd, sc, *, backend, **kw):
        return real(cfg, fd, sc, backend=commands.Backend.AMARANTH, **kw)
    monkeypatch.setattr(commands, "get_backend", lambda backend: None)
    monkeypatch.setattr(commands, "cosimulate", on_amaranth)
    monkeypatch.setattr(commands, "will_build", lambda *a, **k: not built)
    assert main(["cosim", str(HARDWARE), "--backend", "verilator", "--samples", "4"]) == 0
    err = capsys.readouterr().err
    assert ("Verilator build" in err) is (not built), err


# ----------------------------------------------------------------- design: what it shows

def test_design_prints_the_observer_gain(capsys):
    assert main(["design", str(HARDWARE)]) == 0
    out = capsys.readouterr().out.splitlines()
    i = out.index("observer gain (kalman, on the innovation of the measured X):")
    assert [ln.split()[0] for ln in out[i + 1:i + 4]] == ["X", "dX", "mu1"]
    assert float(out[i + 1].split()[1]) == pytest.approx(0.9776188, rel=1e-6)
    assert out[i + 4].startswith("spectral radius: ")


# ----------------------------------------------------------------- build: "bit-exact" rests on

def test_the_verdict_says_what_bit_exact_rests_on():
    from fbagen.flow import BuildOptions
    from fbagen.flow.stages import CosimRun
    from fbagen.flow.summary import bit_exact_basis
    from fbagen.config import load_config
    cfg = load_config(HARDWARE)

    def run(level, backend, samples):
        return CosimRun(level=level, backend=backend, samples=samples, bit_exact=True,
                        passed=True, scenario="budget", architecture="parallel", lanes=1,
                        figures={})

    runs = [run("core", "amaranth", 2000), run("top", "amaranth", 20)]
    assert bit_exact_basis(cfg, BuildOptions(), runs) == \
        "core 2000 samples, pins 20 samples = 0.2 ms"
    runs.append(run("top", "verilator", 20000))
    assert bit_exact_basis(cfg, BuildOptions(verilator_pins=20000), runs) == \
        "core 2000 samples, pins 20 samples = 0.2 ms, pins in verilator 20000 samples = 200 ms"
    assert bit_exact_basis(cfg, BuildOptions(), None) is None


@pytest.mark.parametrize("argv, installed, pins", [
    ([], True, 20000), ([], False, 0), (["--backend", "amaranth"], True, 0),
    (["--backend", "verilator"], True, 0)])
def test_build_runs_the_pins_in_verilator_when_it_is_there(monkeypatch, tmp_path, argv,
                                                           installed, pins):
    import fbagen.cli.commands as commands
    seen = {}

    class Stop(Exception):
        pass

    def build(config, out, opts, *rest):
        seen["opts"] = opts
        raise Stop
    monkeypatch.setattr(commands, "build", build)
    monkeypatch.setattr(commands, "verilator_command",
                        lambda: (["verilator"], {}) if installed else None)
    args = build_parser().parse_args(["build", str(HARDWARE), "-o", str(tmp_path / "b"), *argv])
    with pytest.raises(Stop):
        commands.cmd_build(args)
    assert seen["opts"].verilator_pins == pins


@pytest.mark.parametrize("argv, message", [
    (("send", "/nonexistent/tune", "--port", "loop://", "--timeout", "inf"),
     "send: --timeout must be a finite positive number of seconds, not inf"),
    (("send", "/nonexistent/tune", "--port", "loop://", "--timeout", "0"),
     "send: --timeout must be a finite positive number of seconds, not 0.0"),
    (("noise", HARDWARE, "--mu-steps", "0.01,inf"),
     "--mu-steps must be a comma-separated list of finite positive numbers, not '0.01,inf'"),
])
def test_a_flag_that_must_be_finite_says_so_before_any_work(argv, message, capsys):
    assert main([str(a) for a in argv]) == 2
    assert capsys.readouterr().err == f"fbagen: error: {message}\n"
