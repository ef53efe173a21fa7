"""The Icarus Verilog backend: the emitted core in a generated self-checking testbench.

The core's Verilog (:func:`fbagen.export.verilog.core_verilog`) runs in a
plain Verilog-2005 testbench rendered from ``hdl_templates/vector_tb.v.j2``
(so it also runs in Vivado's xsim). The testbench reads one vector file
(:mod:`fbagen.cosim.vectors`): per sample, the ADC code to drive and the
words the bit-true model expects (DAC code, accel word, status word, and the
``dac_valid`` and ``accel_valid`` cycles, ``core.latency`` and
``core.accel_latency``). It drives and watches the core cycle by cycle
exactly as :class:`~fbagen.cosim.backends.amaranth.AmaranthBackend` does,
compares word for word, prints the first mismatch and writes what it saw to
a results file, which :meth:`IcarusBackend.run` turns into the
:class:`~fbagen.cosim.trace.CoreTrace` the front compares again.

A testbench cannot call Python, so the environment is run first, in Python,
with the bit-true model (:class:`fbagen.fixed.bittrue.BitTrue`) as the
controller: ``env.sample(k)``, the model's step, ``env.settle(k, dac)``.
The ADC codes of that loop are then replayed into the core: for a
:class:`~fbagen.cosim.env.ClosedLoop` these are *vectors replayed from the
bit-true model*, the very codes the closed loop with the core in it produces
as long as the core is bit-exact (a core that differs is reported at its
first differing sample, but the codes after it are the model's loop, not
the core's). A :class:`~fbagen.cosim.env.Replay` is replayed as is.

The files are built in a temporary directory that is removed afterwards;
with the environment variable ``FBAGEN_KEEP_SIM=<dir>`` they are built in
``<dir>`` (created if needed, files overwritten) and kept: ``<module>.v``,
``<tb>.v``, ``vectors.hex``, ``results.hex``, ``sim.vvp``.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from amaranth.hdl import Shape

from ...errors import DesignError
from ...export.lint import lint_sources
from ...export.verilog import core_verilog
from ...fixed.bittrue import BitTrue, pack_status, status_layout
from ...resources import render
from ..check import Vectors
from ..faults import NO_CONTROL, controls_of, expected_cycles
from ..trace import CoreTrace
from ..vectors import Column, Layout, format_vectors, parse_vectors

__all__ = ["Bench", "SimRun", "KEEP_ENV", "TB_MODULE", "make_bench",
           "compile_bench", "simulate_bench", "lint_bench", "render_testbench",
           "bench_layout", "bittrue_loop", "trace_of"]

#: Environment variable naming a directory to build in and keep (default: a temporary one).
KEEP_ENV = "FBAGEN_KEEP_SIM"
#: Module name of the generated testbench.
TB_MODULE = "fbagen_core_tb"
VECTORS_FILE = "vectors.hex"
RESULTS_FILE = "results.hex"
RESET_CYCLES = 2
RESET_COLUMN_BITS = 16     # the widest reset of a sample the testbench drives (cycles)
#: The columns a testbench drives rather than checks.
DRIVEN = ("adc", "valid", "rst_cycles")
TEMPLATE = "vector_tb.v.j2"
_CYCLE_BITS = 32           # the testbench's `integer` cycle counters
_VERDICT = re.compile(r"^(PASS|FAIL) samples=(\d+) mismatches=(\d+)$")


def render_testbench(**variables) -> str:
    """The testbench text; a missing variable raises :class:`jinja2.UndefinedError`."""
    return render(TEMPLATE, **variables)


def bench_layout(core, controls: bool = False) -> Layout:
    """Columns of the vector and results files of ``core``.

    With ``controls``, two driven columns follow: ``valid`` (raise
    ``adc_valid`` for the sample) and ``rst_cycles`` (cycles of ``rst`` high
    just before it), the :class:`~fbagen.cosim.faults.Control` of each sample.
    """
    members = core.signature.members
    w = {name: Shape.cast(members[name].shape).width
         for name in ("adc_data", "dac_data", "accel", "status")}
    cols = (Column("adc", w["adc_data"], True),
            Column("dac", w["dac_data"], True),
            Column("accel", w["accel"], True),
            Column("status", w["status"], False),
            Column("dac_cycle", _CYCLE_BITS, True),
            Column("accel_cycle", _CYCLE_BITS, True))
    if controls:
        cols += (Column("valid", 1, False), Column("rst_cycles", RESET_COLUMN_BITS, False))
    return Layout(cols)


def status_words(core, vec: Vectors) -> list[int]:
    """The status word of every sample, as the core's ``status`` port (:func:`status_layout`)."""
    layout, fields = status_layout(core.datapath), vec.status_fields()
    return [pack_status(layout, **{k: v[i] for k, v in fields.items()}) for i in range(len(vec))]


@dataclass(frozen=True)
class Bench:
    """A generated testbench: its files (name -> text) and the vector layout."""

    core_module: str
    layout: Layout
    samples: int
    files: dict = field(repr=False)

    @property
    def tb_file(self) -> str:
        return f"{TB_MODULE}.v"

    @property
    def core_file(self) -> str:
        return f"{self.core_module}.v"

    def write(self, directory: Path) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        for name, text in self.files.items():
            (directory / name).write_text(text)


#: The testbench register each vector column is compared with (or driven from, ``adc``).
TEMPLATE_REGS = {"adc": "adc_data", "dac": "got_dac", "accel": "got_accel",
                 "status": "got_status", "dac_cycle": "got_dac_cycle",
                 "accel_cycle": "got_accel_cycle", "valid": "drv_valid",
                 "rst_cycles": "drv_rst"}


def template_columns(layout: Layout) -> list[dict]:
    """The vector columns as the testbench templates take them (register, bits, padding)."""
    return [{"name": c.name, "reg": TEMPLATE_REGS[c.name], "pad": 4 * c.digits - c.width,
             "hi": layout.field(c.name)[0], "lo": layout.field(c.name)[1],
             "signed": c.signed} for c in layout.columns]


def make_bench(core, expected: Vectors, *, period_cycles: int, clock_hz: float,
               module: str = "fbagen_core", verilog: str | None = None,
               controls=None) -> Bench:
    """The testbench, the core's Verilog and the vector file for ``expected``.

    ``expected.adc`` is driven; the rest is what the core must output.
    ``verilog`` is the core's text if already emitted (as ``module``).
    ``controls``, one :class:`~fbagen.cosim.faults.Control` per sample, are
    driven too when any differs from :data:`~fbagen.cosim.faults.NO_CONTROL`
    (a reset, a dropped sample: ``expected`` must be the model run under them,
    :func:`bittrue_loop`); a dropped sample then expects no valid (cycle -1).

    Raises
    ------
    DesignError
        If a reset is longer than the testbench's column holds.
    """
    n = len(expected)
    if n < 1:
        raise ValueError("expected must have at least one sample")
    ctl = None if controls is None or all(c == NO_CONTROL for c in controls) else list(controls)
    if ctl is not None and len(ctl) != n:
        raise ValueError(f"controls must have one entry per sample ({n}), not {len(ctl)}")
    layout = bench_layout(core, controls=ctl is not None)
    cols = {"adc": expected.adc, "dac": expected.dac, "accel": expected.accel,
            "status": status_words(core, expected), "dac_cycle": [core.latency] * n,
            "accel_cycle": [core.accel_latency] * n}
    if ctl is not None:
        top = (1 << RESET_COLUMN_BITS) - 1
        bad = next((k for k, c in enumerate(ctl) if c[1] > top), None)
        if bad is not None:
            raise DesignError(f"the icarus testbench resets for at most {top} cycles, not "
                              f"{ctl[bad][1]} (sample {bad})")
        cols["dac_cycle"] = expected_cycles(ctl, core.latency).tolist()
        cols["accel_cycle"] = expected_cycles(ctl, core.accel_latency).tolist()
        cols["valid"] = [int(bool(c[0])) for c in ctl]
        cols["rst_cycles"] = [int(c[1]) for c in ctl]
    columns = template_columns(layout)
    sig = core.signature.members
    tb = render_testbench(
        tb_module=TB_MODULE, core_module=module, samples=n,
        watch=max(1, period_cycles - 1),       # as AmaranthBackend: cycles 1 .. period - 1
        reset_cycles=RESET_CYCLES, half_period_ps=max(1, round(0.5e12 / clock_hz)),
        vectors_file=VECTORS_FILE, results_file=RESULTS_FILE, word_bits=layout.bits,
        widths={"adc": sig["adc_data"].shape.width, "dac": sig["dac_data"].shape.width,
                "accel": sig["accel"].shape.width, "status": sig["status"].shape.width},
        fields={c.name: layout.field(c.name) for c in layout.columns},
        columns=columns, checked=[c for c in columns if c["name"] not in DRIVEN],
        controls=ctl is not None, bus="reg" in sig)
    text = core_verilog(core, module) if verilog is None else verilog
    files = {f"{module}.v": text, f"{TB_MODULE}.v": tb,
             VECTORS_FILE: format_vectors(layout, cols)}
    return Bench(module, layout, n, files)


def require_tool(name: str) -> str:
    exe = shutil.which(name)
    if exe is None:
        raise DesignError(f"icarus backend needs {name} on PATH (Debian: apt-get install "
                          f"iverilog)")
    return exe


def compile_bench(bench: Bench, directory: Path, also: dict[str, str] | None = None) -> float:
    """Write the files and build ``sim.vvp`` with ``iverilog -g2005``; return the seconds.

    ``also`` adds Verilog files (name -> text), each a further root module named as
    the file (the waveform dump of :func:`fbagen.cosim.wave.icarus_dump`).
    """
    exe = require_tool("iverilog")
    bench.write(directory)
    cmd = [exe, "-g2005", "-o", "sim.vvp", "-s", TB_MODULE, bench.tb_file, bench.core_file]
    for name, text in (also or {}).items():
        (directory / name).write_text(text)
        cmd += ["-s", Path(name).stem, name]
    t = time.perf_counter()
    p = subprocess.run(cmd, cwd=directory, check=False, capture_output=True, text=True, timeout=600)
    if p.returncode != 0:
        lines = (p.stderr + p.stdout).strip().splitlines() or ["(no output)"]
        raise DesignError(f"iverilog failed to compile the testbench: {lines[0]}")
    return time.perf_counter() - t


@dataclass(frozen=True)
class SimRun:
    """One ``vvp`` run: the verdict, the words seen and the first mismatch line."""

    passed: bool
    mismatches: int
    got: dict
    verdict: str
    first_mismatch: str | None
    stdout: str
    wall_s: float


def simulate_bench(bench: Bench, directory: Path, vvp_args: tuple[str, ...] = ()) -> SimRun:
    """Run the built testbench with ``vvp`` (and ``vvp_args``) and read its results file.

    Raises
    ------
    DesignError
        If ``vvp`` is missing or fails, or the results file is incomplete
        (for example X or Z on an output).
    """
    exe = require_tool("vvp")
    t = time.perf_counter()
    p = subprocess.run([exe, "-n", "sim.vvp", *vvp_args], cwd=directory, check=False,
                       capture_output=True, text=True, timeout=3600)
    wall = time.perf_counter() - t
    res = directory / RESULTS_FILE
    lines = res.read_text().splitlines() if res.is_file() else []
    m = _VERDICT.match(lines[-1].strip()) if lines else None
    if p.returncode != 0 and not failed_run(p.returncode, m):
        out = (p.stderr + p.stdout).strip().splitlines() or ["(no output)"]
        raise DesignError(f"vvp failed: {out[-1]}")
    if m is None:
        raise DesignError(f"the testbench ended without a verdict in {RESULTS_FILE}")
    try:
        got = parse_vectors(bench.layout, lines[:-1])
    except ValueError as exc:
        raise DesignError(f"unreadable {RESULTS_FILE} (X or Z on an output?): {exc}") from None
    if len(got["adc"]) != bench.samples or int(m.group(2)) != bench.samples:
        raise DesignError(f"{RESULTS_FILE} must have {bench.samples} samples, not "
                          f"{len(got['adc'])}")
    first = next((ln for ln in p.stdout.splitlines() if ln.startswith("MISMATCH ")), None)
    return SimRun(m.group(1) == "PASS", int(m.group(3)), got, m.group(0), first, p.stdout, wall)


def failed_run(returncode: int, verdict) -> bool:
    """Whether a ``vvp`` exit code is the testbench's own ``$fatal`` after a FAIL verdict."""
    return returncode == 1 and verdict is not None and verdict.group(1) == "FAIL"


@contextlib.contextmanager
def build_dir():
    """The build directory: ``$FBAGEN_KEEP_SIM`` (kept), or a temporary one (removed)."""
    keep = os.environ.get(KEEP_ENV)
    if keep:
        d = Path(keep)
        d.mkdir(parents=True, exist_ok=True)
        yield d
    else:
        with tempfile.TemporaryDirectory(prefix="fbagen-icarus-") as d:
            yield Path(d)


def lint_bench(bench: Bench):
    """``verilator --lint-only -Wall --timing`` (Verilog-2005) on the testbench and the core.

    The core's waivers apply to the core's file only; the testbench's own lines
    have none (:func:`fbagen.export.lint.lint_sources`).

    Raises
    ------
    ToolMissing
        If Verilator is not installed.
    """
    files = {bench.tb_file: bench.files[bench.tb_file],
             bench.core_file: bench.files[bench.core_file]}
    return lint_sources(files, TB_MODULE, waived=bench.core_file, extra_args=LINT_ARGS)


#: Verilator options of a testbench lint: timing constructs, plain Verilog-2005.
LINT_ARGS = ("--timing", "--default-language", "1364-2005")


def bittrue_loop(core, env, schedule=()) -> Vectors:
    """Run ``env`` with the bit-true model as the controller; its words per sample.

    ``schedule`` (``((k, values), ...)``) loads a coefficient set before sample
    ``k`` (:meth:`~fbagen.fixed.bittrue.BitTrue.load`), as a runtime core's commit does.

    The environment's controls (:func:`~fbagen.cosim.faults.controls_of`) are
    honoured as :func:`fbagen.cosim.check.bittrue_vectors` does: a reset
    restarts the model fresh before the sample, a dropped sample is skipped
    (the DAC code and the acceleration word held, the status unchanged) and
    the plant settles on the held DAC code.
    """
    bt = BitTrue(core.datapath, probation=0 if core.bank is None else core.bank.probation_reset)
    n = env.samples
    controls = controls_of(env)
    adc, dac, accel, flags, count, lock, losses = ([0] * n for _ in range(7))
    last_dac = last_accel = 0
    sets = dict(schedule)
    for k in range(n):
        valid, resets = controls[k]
        adc[k] = int(env.sample(k))
        if k in sets:
            bt.load(sets[k])
        if resets:
            bt.reset()
        if valid:
            out = bt.step(adc[k])
            last_dac, last_accel = out.dac, out.accel
        env.settle(k, last_dac)
        dac[k], accel[k] = last_dac, last_accel
        st = bt.status
        flags[k], count[k], lock[k], losses[k] = st.flags, st.count, st.lock, st.lock_losses
    return Vectors.of(adc, dac, accel, flags, count, lock, losses)


def trace_of(core, sim: SimRun) -> CoreTrace:
    """The :class:`~fbagen.cosim.trace.CoreTrace` of a testbench run (``wall_s``: the vvp run)."""
    g = sim.got
    cols = {k: np.asarray(g[k], dtype=np.int64)
            for k in ("adc", "dac", "accel", "dac_cycle", "accel_cycle")}
    cols["status"] = np.array(g["status"], dtype=object)  # wider than 64 bits for many flags
    return CoreTrace.from_status(core, cols, sim.wall_s)
