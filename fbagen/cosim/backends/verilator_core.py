"""The Verilator backend: the emitted Verilog of the core, in a generated C++ harness.

The whole run happens in C++ (no per-cycle Python): the harness
(``hdl_templates/verilator_core.cpp.j2``) drives the Verilated core cycle for
cycle exactly as :mod:`~fbagen.cosim.backends.amaranth` does, against the truth
plant of ``sim/fbagen_plant.h`` (a :class:`~fbagen.cosim.env.ClosedLoop`: its
matrices, force term and noise are written to a binary file) or against the
codes of a :class:`~fbagen.cosim.env.Replay`. The harness writes one trace
line per sample, read back into a :class:`~fbagen.cosim.trace.CoreTrace`; the
front then compares it with the bit-true model like any backend's.

Builds are cached (:func:`fbagen.cosim.backends.verilator_harness.build_harness`): the first
build of a core takes several seconds, later runs of the same core and
period start at once. For a ``ClosedLoop`` the backend also fills the
environment's ``adc`` and ``x`` arrays, as running it sample by sample would.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...errors import DesignError
from ...export.verilog import core_verilog
from ...resources import render
from ..env import Replay
from .verilator_harness import HarnessBuild,  write_codes_file, write_plant_file

__all__ = ["RunInfo", "MODULE", "TEMPLATE", "harness_source", "verilog_of", "write_input",
           "wave_vars"]

#: The Verilog module name (the Verilated class is ``V<MODULE>``).
MODULE = "fbagen_core"
#: The harness template in ``hdl_templates/``.
TEMPLATE = "verilator_core.cpp.j2"

_verilog_cache: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


@dataclass(frozen=True)
class RunInfo:
    """The last run: its build, the harness's own loop time, the process time."""

    build: HarnessBuild
    samples: int
    cycles: int
    sim_s: float      # the harness's sample loop (core, plant, trace writing)
    wall_s: float     # the harness process, file I/O included

    @property
    def samples_per_s(self) -> float:
        """Samples per second of the harness's loop."""
        return self.samples / self.sim_s if self.sim_s > 0 else float("inf")


def verilog_of(core) -> str:
    try:
        text = _verilog_cache.get(core)
    except TypeError:                 # not weak-referenceable: no memo
        return core_verilog(core, MODULE)
    if text is None:
        text = _verilog_cache[core] = core_verilog(core, MODULE)
    return text


def harness_source(core, period_cycles: int, *, wave: str | None = None,
                   clock_hz: float = 100e6) -> str:
    """The C++ main of ``core`` at one sample every ``period_cycles`` cycles.

    ``wave`` (``"vcd"`` or ``"fst"``) dumps the run to ``$FBAGEN_WAVE`` (the build needs
    ``--trace`` or ``--trace-fst``), stamped in ps at ``clock_hz``.
    """
    sig = core.signature.members
    widths = {p: sig[p].shape.width for p in ("adc_data", "dac_data", "accel", "status")}
    for port in ("adc_data", "dac_data", "accel"):
        if widths[port] > 64:
            raise DesignError(f"the Verilator backend handles {port} up to 64 bits, not "
                              f"{widths[port]}")
    status = widths["status"]
    return render(TEMPLATE, module=MODULE, period=period_cycles,
                           adc_bits=widths["adc_data"], dac_bits=widths["dac_data"],
                           accel_bits=widths["accel"],
                           adc_mask=hex((1 << widths["adc_data"]) - 1),
                           status_words=0 if status <= 64 else -(-status // 32),
                           **wave_vars(wave, clock_hz))


def wave_vars(wave: str | None, clock_hz: float) -> dict[str, Any]:
    """The template variables of a harness that dumps its run (none without a wave)."""
    if wave is None:
        return {}
    return {"wave": wave, "half_period_ps": max(1, round(0.5e12 / clock_hz))}


def write_input(env, path: Path) -> str:
    """Write the harness's input file for ``env``; return the harness mode."""
    if isinstance(env, Replay):
        write_codes_file(path, env.codes)
        return "replay"
    truth = env.truth
    if truth.n_axes != 1:
        raise DesignError(f"the Verilator backend runs one axis, not {truth.n_axes}")
    write_plant_file(path, phi=truth.phi, gam_old=truth.gam_old, gam_new=truth.gam_new,
                     wx=env.wx, noise=env.noise, lag=truth.delay.samples,
                     adc_lsb=env.adc_lsb, adc_bits=env.adc_bits, dac_lsb=env.dac_lsb)
    return "plant"
