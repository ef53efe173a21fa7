"""The whole pipeline in Verilator at its pins: C++ bus-functional models, per-cycle plant.

:meth:`VerilatorBackend.run_top <fbagen.cosim.backends.verilator.VerilatorBackend.run_top>`
delegates here. The verified Verilog of the :class:`~fbagen.hdl.top.Top`
(:func:`fbagen.export.top.top_verilog`) is compiled with a generated C++ main
(``hdl_templates/verilator_top.cpp.j2``) that steps, every clock cycle and
exactly as :class:`~fbagen.cosim.backends.amaranth_top.TopRecorder` does, the C++ ports
of :mod:`fbagen.cosim.bfm` (``fbagen_bfm.h``, rendered from
``hdl_templates/fbagen_bfm.h.j2`` and the table of checks :mod:`fbagen.hdl.checks`:
AD4003, AD5791, UART receiver, same checks and messages) and the truth plant advanced one clock
cycle at a time (``sim/fbagen_cycle_plant.h``), so the plant feels each DAC
update at the very cycle the AD5791 model reports its LDAC falling edge, plus
the analog delay rounded to whole cycles. No Python runs per cycle.

The harness evaluates the instances of :data:`GATED` (the controller core above
all) only at the edges that can change them (:mod:`.verilator_gate`: an edge is
left out when the instance's last edge changed none of its registers and its inputs
have not moved since, so the same edge again would compute the same state), and
Verilator's model once per cycle while no input pin moves. The pins, the models and
the plant still see every cycle; ``tests/cosim/test_cosim_verilator_gate.py`` and
``bench/bench_verilator_top.py`` hold the output to the ungated harness's, byte for
byte. ``harness_source(..., gated=False)`` with ``sim_verilog(..., gated=False)``
builds the ungated harness.

The per-cycle plant is the continuous plant of the environment's
:class:`~fbagen.model.truth.TruthPlant` discretised exactly for one clock period
``h = 1 / clock_hz`` (:func:`cycle_matrices`); the acceleration is linear within
every sample period, from ``f0[k]`` at the k-th CNV rising edge to ``f1[k]`` one
period later. A :class:`~fbagen.cosim.env.ClosedLoop` keeps only the force term
``wx = psi0 f0 + psi1 f1`` of each sample; ``f0`` and ``f1`` are recovered from it
(two equations, two unknowns per sample) unless the environment has ``f0`` and
``f1`` attributes. The analog delay is the environment's total delay minus the
top's latency: ``analog_cycles = round((l T0 - eps - latency / clock_hz) * clock_hz)``;
its rounding error is ``analog_delay_rounding_ns`` in the trace's ``extra``.

Input file ``FBAGENC1`` (little-endian; see ``sim/fbagen_cycle_plant.h``): int64
``nx, period, analog_cycles, samples, adc_bits``; double ``adc_lsb, dac_lsb``;
double ``dphi[nx*nx]`` (``expm(A h) - I``, row-major), ``gam[nx]``, ``psi0[nx]``,
``psi1[nx]``, ``f0[samples]``, ``f1[samples]``, ``noise[samples]``. A
:class:`~fbagen.cosim.env.Replay` uses the ``FBAGENR1`` codes file
(:func:`fbagen.cosim.backends.verilator_harness.write_codes_file`).

Output: the text trace of :mod:`fbagen.cosim.backends.verilator_harness` (columns ``adc dac accel
status dac_cycle accel_cycle x``), the UART's raw bytes beside it (``<trace>.uart``, the
trace's ``uart``) and one stdout line ``uart frames=<n>
mismatches=<m> first=none|<frame>,<sample>,<expected seq, accel, status>,<got
...>``. A datasheet violation ends the harness with exit code 3 and the model's
message, raised here as :class:`~fbagen.cosim.bfm.ProtocolError`.
"""

from __future__ import annotations

import os
import tempfile
import weakref
from pathlib import Path

import numpy as np
from amaranth.hdl import Shape
from amaranth.lib import wiring
from scipy.linalg import expm

from ...errors import DesignError
from ...export.lint import waiver_config
from ...export.top import top_verilog
from ...hdl.checks import template_context
from ...hdl.parts import AD4003, AD5791, cycles
from ...resources import render
from ..axi_bfm import AxiRead, AxiResponse
from ..bfm import ProtocolError
from ..env import ClosedLoop, Replay
from ..faults import FaultyEnvironment, controls_of
from ..retune import RetuneBus, bus_summary, line_check
from ..trace import CoreTrace
from .verilator_core import RunInfo, wave_vars
from .verilator_gate import Gating, gate
from .verilator_harness import (SIM_HEADERS, build_harness, read_trace, run_harness,
                                trace_columns, trace_flags, traced_build, wave_env,
                                write_codes_file, write_controls_file)

__all__ = ["DUT", "MODULE", "TEMPLATE", "GATED", "gating", "sim_wrapper", "sim_verilog",
           "HEADERS", "BFM_HEADER", "bfm_header",
           "harness_source", "cycle_matrices",
           "analog_cycles", "write_cycle_plant_file", "build_top", "run_top"]

#: The Verilog module name of the top, as :func:`fbagen.export.top.top_verilog` emits it.
DUT = "fbagen_top"
#: The simulation wrapper around it (the Verilated class is ``V<MODULE>``): the same
#: ports without ``rst``, which it holds high in its first cycle.
MODULE = "fbagen_top_sim"
#: The harness template in ``hdl_templates/``.
TEMPLATE = "verilator_top.cpp.j2"
#: The ``sim/`` headers the top-level harness includes.
HEADERS = (*SIM_HEADERS, "fbagen_cycle_plant.h")
#: The converter models' header, rendered from the table of checks (:func:`bfm_header`).
BFM_HEADER = "fbagen_bfm.h"
#: Its template in ``hdl_templates/``.
BFM_TEMPLATE = "fbagen_bfm.h.j2"

#: The DUT's sub-instances whose idle clock edges the harness leaves out
#: (:mod:`~fbagen.cosim.backends.verilator_gate`; those a top does not have, or whose
#: state the gate cannot read, stay on ``clk``). The controller core works ~33 of a
#: sample period's 1000 cycles and, evaluated every cycle, took ~80 % of the run time;
#: a runtime top's command channel, AXI4-Lite slave and register arbiter are idle
#: between bus transactions (the coefficient bank's write decode reads their
#: outputs); the converters' controllers work ~10 % of the cycles. The telemetry UART
#: and the sample timer count every cycle: gating them costs more than it saves.
GATED = ("core", "command", "axi_lite", "reg_arbiter", "adc", "dac")

#: With gating, the wrapper's ``rst`` register has a clock of its own (the harness raises it
#: when ``board_rst`` differs from ``rst``) and is an output.
RESET_CLOCK, RESET = "gclk_rst", "gate_rst"

#: Harness exit codes (``fbagen_bfm.h``) and what they raise.
_ERRORS = {3: ProtocolError, 4: RuntimeError, 5: ValueError}

_verilog_cache: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_gating_cache: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_waiver_cache: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _verilog(top) -> str:
    """The verified Verilog of ``top`` (module :data:`DUT`), memoised per top."""
    try:
        text = _verilog_cache.get(top)
    except TypeError:
        return top_verilog(top, DUT)
    if text is None:
        text = _verilog_cache[top] = top_verilog(top, DUT)
    return text


def _waivers(top, text: str) -> str:
    """The lint waivers of ``top``'s Verilog ``text``, memoised per top (their per-line scan
    of the Verilog took ~0.4 s of every run)."""
    try:
        found = _waiver_cache.get(top)
    except TypeError:
        return waiver_config(verilog=text)
    if found is None:
        found = _waiver_cache[top] = waiver_config(verilog=text)
    return found


def gating(top) -> Gating | None:
    """The clock gating of :data:`GATED` in ``top``'s Verilog, memoised per top; None when
    the gate's parse does not cover it (then every edge of every instance is evaluated)."""
    try:
        if top in _gating_cache:
            return _gating_cache[top]
    except TypeError:
        pass
    try:
        g = gate(_verilog(top), DUT, GATED)
    except DesignError:
        g = None
    try:
        _gating_cache[top] = g
    except TypeError:
        pass
    return g


def sim_verilog(top, *, gated: bool = True) -> str:
    """The Verilog the harness is built from: the DUT (its :data:`GATED` instances on their own
    clocks unless ``gated`` is false or :func:`gating` is None), then :func:`sim_wrapper`."""
    g = gating(top) if gated else None
    return (_verilog(top) if g is None else g.verilog) + sim_wrapper(top, g)


def sim_wrapper(top, gating: Gating | None = None) -> str:
    """Verilog module :data:`MODULE`: :data:`DUT` with its ``rst`` held high for one cycle.

    With ``rst`` a top-level input, Verilator evaluates the logic that depends on
    it (most next-state logic) at every ``eval`` (twice per cycle); inside the
    wrapper it is a register, evaluated once per clock edge. The reset is the
    same as the harness driving ``rst`` high for the first cycle. After that
    the register follows the input ``board_rst`` one cycle late (the harness
    raises it the cycle before: a board reset, :func:`~fbagen.cosim.faults.pin_resets`).
    With ``gating`` (:func:`gating`), it also has the gated instances' clocks and the
    words that tell the harness an edge can be left out (:mod:`.verilator_gate`).
    """
    ports = []
    for name, member in top.signature.members.items():
        width = Shape.cast(member.shape).width
        rng = f"[{width - 1}:0] " if width > 1 else ""
        ports.append((name, "input" if member.flow == wiring.In else "output", rng))
    decl = "\n".join(f"  {d} {r}{n};" for n, d, r in ports)
    conn = ", ".join(f".{n}({n})" for n, _, _ in ports)
    names = ", ".join(n for n, _, _ in ports)
    extra, body, rst_clk = "", "", "clk"
    if gating is not None:
        # rst on a clock of its own too, which the harness raises only when board_rst
        # differs from rst (an edge that would not change it is left out): else every
        # gated register's reset term would be re-evaluated at every clk edge.
        extra = "".join(f", {name}" for _, name in gating.ports) + f", {RESET_CLOCK}, {RESET}"
        conn += "".join(f", .{g.clock}({g.clock})" for g in gating.instances)
        body = (gating.body + f"  input {RESET_CLOCK};\n  output {RESET};\n"
                f"  assign {RESET} = rst;\n")
        rst_clk = RESET_CLOCK
    return (f"\n// Simulation wrapper (fbagen/cosim/backends/verilator_top.py): {DUT} with rst held high "
            f"in the first cycle, then board_rst a cycle late.\n"
            f"module {MODULE}(clk, board_rst, {names}{extra});\n  input clk;\n  input board_rst;\n"
            f"{decl}\n  reg rst = 1'b1;\n  always @(posedge {rst_clk}) rst <= board_rst;\n"
            f"  {DUT} dut(.clk(clk), .rst(rst), {conn});\n{body}endmodule\n")


def _cpp_double(x: float) -> str:
    r = repr(float(x))
    if not np.isfinite(x):
        raise DesignError(f"cannot write {r} into the C++ harness")
    return r


def _limit(t_ns: float, clock_hz: float) -> str:
    return f"{{{_cpp_double(t_ns)}, {cycles(t_ns, clock_hz)}}}"


def _part_limits(part, clock_hz: float) -> str:
    """The part's limits, in the order of its ``Limit`` fields in ``fbagen_bfm.h``."""
    order = template_context(clock_hz)["limits"][type(part).__name__]
    return ", ".join(_limit(getattr(part, lim["field"]), clock_hz) for lim in order)


def _adc_part(part: AD4003, clock_hz: float) -> str:
    return f'{{"{part.name}", {part.bits}, {_part_limits(part, clock_hz)}}}'


def _dac_part(part: AD5791, clock_hz: float) -> str:
    return f'{{"{part.name}", {part.bits}, {part.frame_bits}, {_part_limits(part, clock_hz)}}}'


def bfm_header() -> str:
    """``fbagen_bfm.h``: the C++ converter and UART models, their checks from the one table.

    Rendered from ``hdl_templates/fbagen_bfm.h.j2`` and :mod:`fbagen.hdl.checks`
    (the limits' values are given at run time, in the parts' ``Limit`` fields).
    """
    ctx = template_context(1e9)
    return render(BFM_TEMPLATE, checks=ctx["checks"], limits=ctx["limits"],
                           formats=ctx["formats"])


def harness_source(top, clock_hz: float, *, direct_eval: bool = True,
                   wave: str | None = None, gated: bool = True) -> str:
    """The C++ main of ``top`` at ``clock_hz`` (the converters' limits are compiled in).

    ``direct_eval`` calls Verilator's generated eval loop directly (see the template).
    ``wave`` (``"vcd"`` or ``"fst"``) dumps the run to ``$FBAGEN_WAVE``. ``gated``
    leaves out the idle edges of :func:`gating`'s instances (with :func:`sim_verilog`'s
    ``gated``; false: every edge of the whole DUT, the harness before issue 28).
    """
    sig = top.core.signature.members
    aw, sw = sig["accel"].shape.width, sig["status"].shape.width
    if max(aw, sw) > 64:
        raise DesignError(f"the Verilator top-level backend handles accel and status words up "
                          f"to 64 bits each, not accel {aw} and status {sw} bits")
    tlm = top.telemetry
    return render(TEMPLATE, module=MODULE, dut=DUT, direct_eval=direct_eval,
                           clock_hz=_cpp_double(clock_hz),
                           period=top.period, divisor=tlm.divisor, decimation=tlm.decimation,
                           frame_bytes=tlm.frame_bytes, accel_width=aw, status_width=sw,
                           dac_bits=sig["dac_data"].shape.width,
                           adc_part=_adc_part(AD4003(), clock_hz),
                           dac_part=_dac_part(AD5791(), clock_hz),
                           runtime=bool(getattr(top, "runtime", False)),
                           **_gate_vars(top, gated), **wave_vars(wave, clock_hz))


def _gate_vars(top, gated: bool) -> dict:
    """The template's gating variables: the gated instances, the wrapper's clock inputs and
    its other inputs (the pins the harness drives)."""
    g = gating(top) if gated else None
    if g is None:
        return {"gated": [], "clocks": [], "inputs": []}
    pins = [n for n, m in top.signature.members.items() if m.flow == wiring.In]
    return {"gated": list(g.instances),
            "clocks": ["clk", RESET_CLOCK, *(i.clock for i in g.instances)],
            "inputs": ["board_rst", *pins]}


def build_top(top, clock_hz: float, *, cache: Path | None = None, wave=None,
              lookup: bool = False):
    """Build (or find cached) the top-level harness of ``top``; a :class:`HarnessBuild`.

    ``wave`` (``(path, format)``) builds it with tracing (:func:`harness_source`).
    With ``lookup``, nothing is built: the cached build, or None when a build would
    happen.
    """
    text = _verilog(top)
    # The wrapper goes last: the per-line waivers keep the DUT's line numbers.
    args = dict(cache=cache, headers=HEADERS, waivers=_waivers(top, text),
                generated={BFM_HEADER: bfm_header()}, flags=trace_flags(wave))
    verilog = sim_verilog(top)
    fmt = None if wave is None else wave[1].value
    if lookup:
        return build_harness(verilog, MODULE, harness_source(top, clock_hz, wave=fmt),
                             lookup=True, **args) or build_harness(
            verilog, MODULE, harness_source(top, clock_hz, direct_eval=False, wave=fmt),
            lookup=True, **args)
    try:
        return build_harness(verilog, MODULE, harness_source(top, clock_hz, wave=fmt), **args)
    except DesignError as exc:
        if not any(s in _log_of(exc) for s in ("___024root___eval", "__Vtrigprevexpr")):
            raise
    return build_harness(verilog, MODULE, harness_source(top, clock_hz, direct_eval=False,
                                                         wave=fmt), **args)


def _log_of(exc: DesignError) -> str:
    """The build log a build error names (empty if none)."""
    msg = str(exc)
    if "(log: " not in msg:
        return msg
    try:
        return Path(msg.rsplit("(log: ", 1)[1].rstrip(")")).read_text()
    except OSError:
        return msg


def cycle_matrices(a: np.ndarray, b: np.ndarray, h: float):
    """``(dphi, gam, psi0, psi1)`` of ``x' = A x + B w`` over one clock period ``h``.

    ``dphi = expm(A h) - I`` (from ``A int_0^h e^{As} ds``, without the
    cancellation of subtracting I), ``gam = int_0^h e^{As} B ds``, and the
    first-order-hold weights: ``w`` linear from ``w0`` to ``w1`` over the period
    adds ``psi0 w0 + psi1 w1`` (the block exponential of
    :func:`fbagen.model.truth.truth_plant`).
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    nx, m = b.shape
    blk = np.zeros((2 * nx, 2 * nx))
    blk[:nx, :nx] = a
    blk[:nx, nx:] = np.eye(nx)
    s = expm(blk * h)[:nx, nx:]                     # int_0^h e^{As} ds
    dphi = a @ s
    gam = s @ b
    blk = np.zeros((nx + 2 * m, nx + 2 * m))
    blk[:nx, :nx] = a
    blk[:nx, nx:nx + m] = b
    blk[nx:nx + m, nx + m:] = np.eye(m) / h
    foh = expm(blk * h)[:nx, nx + m:]
    return dphi, gam, gam - foh, foh


def analog_cycles(env: ClosedLoop, latency: int, clock_hz: float) -> tuple[int, float]:
    """``(cycles, rounding ns)`` of the analog delay: the loop's total delay minus ``latency``.

    Raises
    ------
    DesignError
        If the pipeline's latency alone is longer than the loop's delay.
    """
    d = env.truth.delay
    analog_s = d.samples * d.t0 - d.eps - latency / clock_hz
    n = round(analog_s * clock_hz)
    if n < 0:
        raise DesignError(f"the loop's delay {d.samples * d.t0 - d.eps:.12g} s is shorter than "
                          f"the pipeline's latency of {latency} cycles at {clock_hz:g} Hz")
    return n, (n / clock_hz - analog_s) * 1e9


def _forces(env: ClosedLoop) -> tuple[np.ndarray, np.ndarray]:
    """``f0``, ``f1`` per sample: the environment's, or solved from ``wx = psi0 f0 + psi1 f1``."""
    f0, f1 = getattr(env, "f0", None), getattr(env, "f1", None)
    if f0 is not None and f1 is not None:
        return np.asarray(f0, float).reshape(-1), np.asarray(f1, float).reshape(-1)
    t = env.truth
    m = np.hstack([np.asarray(t.psi0, float).reshape(-1, 1),
                   np.asarray(t.psi1, float).reshape(-1, 1)])         # (nx, 2)
    wx = np.asarray(env.wx, float)
    # Rows scaled to 1 first: X's row is ~T0 times X''s and would drown in it.
    r = 1.0 / np.abs(m).max(axis=1, keepdims=True)
    f = np.linalg.lstsq(r * m, r * wx.T, rcond=None)[0]                # (2, samples)
    scale = np.abs(wx).max() if wx.size else 0.0
    if wx.size and np.abs(m @ f - wx.T).max() > 1e-12 * max(scale, 1e-300):
        raise DesignError("the environment's force term is not psi0 f0 + psi1 f1")
    return f[0], f[1]


def write_cycle_plant_file(path: Path, env: ClosedLoop, *, period: int, analog: int,
                           clock_hz: float) -> None:
    """The ``FBAGENC1`` file of a one-axis :class:`ClosedLoop` at ``clock_hz``."""
    truth = env.truth
    if truth.n_axes != 1:
        raise DesignError(f"the Verilator backend runs one axis, not {truth.n_axes}")
    a, b = truth.plant.first_order()
    dphi, gam, psi0, psi1 = cycle_matrices(a, b, 1.0 / clock_hz)
    nx = dphi.shape[0]
    f0, f1 = _forces(env)
    n = env.samples
    f64 = lambda v, k: np.ascontiguousarray(v, dtype="<f8").reshape(k).tobytes()
    parts = [b"FBAGENC1", np.array([nx, period, analog, n, env.adc_bits], dtype="<i8").tobytes(),
             np.array([env.adc_lsb, env.dac_lsb], dtype="<f8").tobytes(), f64(dphi, nx * nx),
             f64(gam, nx), f64(psi0, nx), f64(psi1, nx), f64(f0, n), f64(f1, n),
             f64(env.noise, n)]
    Path(path).write_bytes(b"".join(parts))


def _uart(stdout: str, decimation: int) -> dict:
    line = next((ln for ln in stdout.splitlines() if ln.startswith("uart ")), None)
    if line is None:
        raise DesignError("the Verilator top-level harness did not report the UART check")
    kv = dict(tok.split("=", 1) for tok in line.split()[1:])
    first = None
    if kv["first"] != "none":
        v = [int(x) for x in kv["first"].split(",")]
        first = {"frame": v[0], "sample": v[1], "expected": v[2:5], "got": v[5:8]}
    return {"uart_frames": int(kv["frames"]), "uart_mismatches": int(kv["mismatches"]),
            "uart_first_mismatch": first, "uart_decimation": decimation}


def write_bus_file(path: Path, script) -> None:
    """The harness's bus file of a retune (:class:`~fbagen.cosim.retune.BusScript`; the
    format is in ``hdl_templates/verilator_top.cpp.j2``)."""
    lines = [f"until {script.until}"]
    if script.bus is RetuneBus.UART:
        lines.append(f"uart {script.uart_start} {len(script.uart_bytes)}")
        lines.append(" ".join(str(b) for b in script.uart_bytes))
    else:
        lines.append(f"axi {len(script.axi)}")
        for t in script.axi:
            kind, data = ("r", 0) if isinstance(t, AxiRead) else ("w", t.data & 0xFFFF_FFFF)
            lines.append(f"{kind} {t.at} {t.addr} {data}")
    Path(path).write_text("\n".join(lines) + "\n")


def _axi_responses(stdout: str) -> list[AxiResponse]:
    out = []
    for ln in stdout.splitlines():
        if ln.startswith("axi_resp "):
            kind, addr, data, resp, cycle = ln.split()[1:]
            out.append(AxiResponse(kind == "w", int(addr), int(data), int(resp), int(cycle)))
    return out


def run_top(backend, top, env, clock_hz: float) -> CoreTrace:
    """Run ``top`` against ``env`` (a fresh :class:`ClosedLoop` or a :class:`Replay`).

    ``env`` may be a :class:`~fbagen.cosim.faults.FaultyEnvironment` around one:
    its ADC code rewrites, missed conversions (``at_pins``) and board resets go to the harness
    in a controls file (:func:`write_controls_file`), and the AD4003 model
    converts the rewritten (or the previous) code at the CNV edge, as the Python
    models do.

    ``backend.bus`` (a retune's :class:`~fbagen.cosim.retune.BusScript`) goes to the
    harness in a bus file (:func:`write_bus_file`, ``$FBAGEN_BUS``); a runtime top's
    telemetry line (frames and acknowledgements) is checked here
    (:func:`~fbagen.cosim.retune.line_check`).

    Sets ``backend.last`` (a :class:`~fbagen.cosim.backends.verilator_core.RunInfo`)
    and, for a ``ClosedLoop``, fills its ``adc`` and ``x`` arrays.

    Raises
    ------
    ProtocolError
        If the pins break a converter's datasheet timing (the C++ model's message,
        the same as the Python model's).
    RuntimeError
        If the samples are not through after two periods per sample and two more.
    """
    faulty, env = (env, env.inner) if isinstance(env, FaultyEnvironment) else (None, env)
    if not isinstance(env, (ClosedLoop, Replay)):
        raise DesignError(f"the Verilator backend runs a ClosedLoop or a Replay, not "
                          f"{type(env).__name__}")
    extra = {}
    if isinstance(env, ClosedLoop):
        analog, rounding = analog_cycles(env, top.latency, clock_hz)
        extra = {"analog_delay_cycles": analog, "analog_delay_rounding_ns": rounding}
    wave = getattr(backend, "wave", None)
    build = traced_build(lambda: build_top(top, clock_hz, cache=backend.cache, wave=wave))
    with tempfile.TemporaryDirectory(prefix="fbagen-verilator-top-") as d:
        inp, out = Path(d) / "input.bin", Path(d) / "trace.txt"
        if isinstance(env, Replay):
            write_codes_file(inp, env.codes)
            mode = "replay"
        else:
            write_cycle_plant_file(inp, env, period=top.period, analog=analog,
                                   clock_hz=clock_hz)
            mode = "plant"
        args = [mode, str(inp), str(out)]
        if faulty is not None:
            mask, code = faulty.overrides
            write_controls_file(Path(d) / "controls.bin", override=mask, code=code,
                                valid=~faulty.missed,
                                reset=[faulty.control(k)[1] for k in range(env.samples)])
            args.append(str(Path(d) / "controls.bin"))
        run_env = wave_env(wave)
        script = getattr(backend, "bus", None)
        if script is not None:
            write_bus_file(Path(d) / "bus.txt", script)
            run_env = {**(run_env or os.environ), "FBAGEN_BUS": str(Path(d) / "bus.txt")}
        proc = run_harness(build, args, errors=_ERRORS, env=run_env)
        trace = read_trace(out)
        uart_bytes = out.with_name(out.name + ".uart").read_bytes()
    cols = trace_columns(trace, env)
    if faulty is not None:
        faulty.adc[:] = cols["adc"]
    backend.last = RunInfo(build, trace.samples, trace.cycles, trace.sim_s, proc.wall_s)
    res = CoreTrace.from_status(top.core, cols, proc.wall_s)
    if getattr(top, "runtime", False):
        line = line_check(top, uart_bytes, [0] * len(uart_bytes), controls_of(faulty or env),
                          cols["accel"], [int(w) for w in cols["status"]])
        extra.update(line)
        if script is not None:
            extra.update(bus_summary(script, acks=line["uart_acks"],
                                     responses=_axi_responses(proc.stdout)))
    else:
        extra.update(_uart(proc.stdout, top.telemetry.decimation))
    return CoreTrace(res.vectors, res.dac_cycle, res.accel_cycle, res.wall_s, extra,
                     uart=uart_bytes)
