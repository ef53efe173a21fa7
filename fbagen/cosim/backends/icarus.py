"""The Icarus Verilog backend: the core's and the top level's Verilog in generated testbenches.

The core runs in :mod:`~fbagen.cosim.backends.icarus_core`'s vector testbench,
the top level in :mod:`~fbagen.cosim.backends.icarus_top`'s testbench with the
converters' models in Verilog.
"""

from __future__ import annotations

import time

from ..faults import controls_of
from ..registry import Backend, register_backend
from ..trace import CoreTrace
from ..wave import icarus_dump
from .icarus_core import (TB_MODULE, SimRun, require_tool, bittrue_loop, build_dir, compile_bench,
                          make_bench, simulate_bench, trace_of)
from .icarus_top import run_top_icarus

__all__ = ["IcarusBackend"]


@register_backend(Backend.ICARUS)
class IcarusBackend:
    """Runs a :class:`~fbagen.hdl.core.ControllerCore`'s Verilog in Icarus Verilog.

    Parameters
    ----------
    module : str
        Verilog module name of the core.

    Attributes
    ----------
    timings : dict
        Of the last :meth:`run`, in seconds: ``bittrue`` (the Python loop),
        ``emit`` (Verilog and vectors), ``compile`` (iverilog), ``sim`` (vvp).
    last : SimRun or None
        The last run's testbench verdict.
    last_top : TopRun or None
        The last :meth:`run_top`'s (:mod:`fbagen.cosim.backends.icarus_top`).
    """

    name = "icarus"
    #: ``(path, format)``: dump the next run's waveform there (``$dumpfile``/``$dumpvars``).
    wave = None
    #: A retune's bus traffic for the next top-level run (:class:`fbagen.cosim.retune.BusScript`).
    bus = None

    def __init__(self, module: str = "fbagen_core"):
        self.module = module
        self.timings: dict = {}
        self.last: SimRun | None = None
        self.last_top = None

    def run(self, core, env, period_cycles: int, clock_hz: float) -> CoreTrace:
        """Drive ``env.samples`` samples, one every ``period_cycles`` cycles.

        ``wall_s`` of the trace is the ``vvp`` run alone (see :attr:`timings`).
        ADC faults (:class:`~fbagen.cosim.faults.FaultyEnvironment`'s rewritten
        codes) are replayed like any codes; control faults (a reset, a dropped
        sample) are driven by the testbench from two more vector columns
        (:func:`~fbagen.cosim.backends.icarus_core.make_bench` with
        ``controls``), the model run under the same controls.
        """
        require_tool("iverilog")
        require_tool("vvp")
        controls = controls_of(env)
        t0 = time.perf_counter()
        expected = bittrue_loop(core, env)
        t1 = time.perf_counter()
        bench = make_bench(core, expected, period_cycles=period_cycles, clock_hz=clock_hz,
                           module=self.module, controls=controls)
        t2 = time.perf_counter()
        dump = icarus_dump(TB_MODULE, self.wave)
        with build_dir() as d:
            compile_s = compile_bench(bench, d, dump.files)
            sim = simulate_bench(bench, d, dump.vvp_args)
            dump.collect(d)
        self.last = sim
        self.timings = {"bittrue": t1 - t0, "emit": t2 - t1, "compile": compile_s,
                        "sim": sim.wall_s}
        return trace_of(core, sim)

    def run_top(self, top, env, clock_hz: float) -> CoreTrace:
        """The whole pipeline at its pins (:mod:`fbagen.cosim.backends.icarus_top`).

        ``wall_s`` of the trace is the ``vvp`` run alone (see :attr:`timings`);
        :attr:`last_top` is the run's :class:`~fbagen.cosim.backends.icarus_top.TopRun`.
        """
        trace, run, self.timings = run_top_icarus(top, env, clock_hz, wave=self.wave,
                                                  bus=getattr(self, "bus", None))
        self.last_top = run
        return trace
