"""Fault scenarios of the core-level co-simulation, and what each one must do.

A :class:`Fault` is one event of a :class:`FaultKind` at sample ``k0``;
:func:`fbagen.cosim.front.cosimulate` takes a tuple of them
(``faults=(...)``). Faults on the converters and on the core's control inputs
are applied by :class:`FaultyEnvironment`, a wrapper around the environment
(:class:`~fbagen.cosim.env.ClosedLoop` or :class:`~fbagen.cosim.env.Replay`):

* it rewrites the ADC code of the affected samples (stuck, railed);
* it gives every sample a :class:`Control` ``(valid, reset_cycles)``,
  :meth:`FaultyEnvironment.control`, which the backends honour: ``valid``
  False, the backend does not raise ``adc_valid`` for that sample;
  ``reset_cycles`` > 0, it holds the core's ``rst`` high for that many cycles
  just before the sample's ``adc_valid`` cycle. The plain environments return
  ``Control(True, 0)`` (equal to ``(True, False)``).

An over-range shock is not a fault of the electronics but of the world: it is
added to the acceleration before the closed loop is built
(:func:`apply_shocks`).

The expected words come from the bit-true model run under the same controls
(:func:`fbagen.cosim.check.bittrue_vectors` with ``controls=``): the model
restarts fresh (:class:`~fbagen.fixed.bittrue.BitTrue`'s reset: states,
flags and counter zero) at a sample preceded by a reset, and skips a dropped
sample, which then repeats the last DAC code and acceleration word (the DAC
latches its code on ``dac_valid``; no telemetry word comes) with the status
word unchanged. The valid cycles expected are the core's latencies, ``-1``
for a dropped sample (:func:`expected_cycles`). Every word of every sample
must then be equal.

Expected behaviour
------------------
Measured on ``examples/hardware.toml`` (parallel core, latency 9 cycles;
18-bit ADC at +-50 um, 20-bit DAC at +-32 g; ``input_full_scale`` 2.5 g) in
closed loop on a 1 g, 200 Hz sine (``|X|`` envelope 1.02 um), each fault at
sample 500. *Recovery* is the number of samples after the fault ends until
the true displacement ``|X|`` stays within twice its envelope over the 500
samples (one period) before the fault (:func:`recovery`).
``tests/cosim/test_cosim_faults.py`` measures it and holds it to the loop's
own settling time (:func:`settling_samples`: the linear loop's 2 % step
settling, 59 samples here), not to a bare number. In every case the core
matches the bit-true model on every word of every sample (Amaranth,
Verilator and Icarus).

==============  ============================  ===========================  ==========================
fault           the core                      the bit-true model           the loop (measured)
==============  ============================  ===========================  ==========================
ADC stuck at    computes on the stuck code    steps on the same codes      stuck at 0 for 20 samples:
code c for n    every sample; nodes rail      (flags, counter as the       flags u_next, dac, accel;
samples         when the error grows          core's)                      5 events; recovery 33.
                                                                           Stuck for 50 samples:
                                                                           lock lost (see below)
ADC railed at   as stuck at the rail code     the same                     2 samples at +FS / -FS:
+FS / -FS                                                                  recovery 47 / 47 samples;
                                                                           flags du, u_next, dac,
                                                                           accel, vhat_next,
                                                                           muhat_next; 23 / 21 events.
                                                                           1 sample (or 3): lock
                                                                           lost (see below)
shock of 10 x   runs normally; the ADC (X     the same                     at rest, 25 g for 1 ms:
input_full_     leaves its range: peak                                     |X| peaks at 2705 um, U
scale, 1 ms     2705 um) and the DAC rail                                  rails; flags du, u_next,
                                                                           dac, accel; recovery 2655
                                                                           samples. On the sine it
                                                                           depends on the phase (461
                                                                           to 4329, or lock lost)
reset, r >= 1   states, flags, counter and    restarts fresh at k0 (the    the DAC keeps its last
cycles before   every register to 0: status   same words as a model run    code until k0's dac_valid
sample k0       0, ``dac_data`` reads 0       from reset on the codes      (``dac_data`` is not
                until k0's ``dac_valid``;     from k0)                     latched without it); the
                k0 runs normally                                           fresh controller re-
                                                                           acquires: recovery 31
                                                                           samples (peak 2.2 um)
dropped sample  no ``adc_valid``: no run, no  skips the step: states,      the DAC holds one more
k0 (n samples)  ``dac_valid`` nor             flags, counter unchanged;    period: |X| never leaves
                ``accel_valid`` that period   DAC code and accel word      twice its envelope
                (expected cycle -1); status   repeated                     (recovery 0; peak 1.04 um)
                unchanged
==============  ============================  ===========================  ==========================

*Lock* (issue 11): a railed ADC code is gated (the observer predicts
instead), so a rail glitch of 1 to 5 samples is not seen at all and one of 50
recovers in ~40 samples; a DAC saturated for the loop delay loses lock, and
the lock supervisor (:class:`~fbagen.fixed.datapath.Supervise`) holds the
coil, re-initialises the observer from the measurement and re-engages near
X = 0: the 25 g / 1 ms shock at rest above recovers in 530 samples, and every
case of the issue's grid within 20 ms (README, "Overload"). Before, a
one-sample rail glitch, a stuck ADC of 50 samples or a 2 ms shock threw the
loop into a limit cycle at the DAC rails for good; the strict xfail that
recorded it is now ``test_a_one_sample_rail_glitch_recovers``. The figures in
the table above for the ADC rails and the shock are from before the gate.

The reset is asserted between samples, in the core's idle cycles (a real
sample period has 1000 cycles and the core needs 10), and the co-simulation
inserts its cycles without moving the sampling instants; a reset in the
middle of a sample's computation is not a scenario here. At the top level
(:func:`fbagen.cosim.front.cosimulate_top`) the ADC and input faults apply
(Amaranth, Verilator, Icarus), and a dropped sample is what the pins can
show of one: the AD4003 misses the CNV edge (no conversion), the reader still
clocks its 18 bits out and gets the part's previous result again, so the core
steps on a repeated code (``FaultyEnvironment(at_pins=True)``; the bit-true
model steps on the same codes). A reset there is the board's ``rst``
(:func:`pin_resets`): the whole pipeline restarts between two samples without
moving the sampling instants, the model restarts fresh at the sample, and the
UART frames restart at sequence 0 (:func:`telemetry_schedule`); one that would
cut the previous sample's DAC frame or a UART frame is refused (one line).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..design.analysis import step_metrics
from ..design.synthesis import make_loop
# The fault description is the bit-true analyses' too (fbagen.fixed.faults); re-exported here.
from ..fixed.faults import (INPUT_KINDS, Fault, FaultKind, adc_overrides, apply_shocks,
                            check_faults)

__all__ = ["FaultKind", "Fault", "Control", "NO_CONTROL", "FaultyEnvironment", "check_faults",
           "apply_shocks", "with_faults", "controls_of", "expected_cycles", "Recovery",
           "recovery", "settling_samples", "INPUT_KINDS", "pin_resets", "telemetry_schedule"]


class Control(NamedTuple):
    """A sample's control inputs: raise ``adc_valid``; cycles of ``rst`` before it."""

    valid: bool
    reset_cycles: int


#: The control of a sample without a fault.
NO_CONTROL = Control(True, 0)


class FaultyEnvironment:
    """An environment with ADC and control faults applied.

    Parameters
    ----------
    inner : Environment
        The fault-free world (:class:`~fbagen.cosim.env.ClosedLoop`, or
        :class:`~fbagen.cosim.env.Replay`).
    faults : tuple of Fault
        Checked by :func:`check_faults`; shocks are ignored here (see
        :func:`apply_shocks`).
    adc_bits : int
        The ADC's word length (the rail codes).
    at_pins : bool
        The faults of the top level at its pins (:func:`~fbagen.cosim.front.cosimulate_top`):
        a dropped sample is then a conversion the AD4003 missed (it ignored the CNV
        edge), so the reader clocks out the part's previous result again (0 before
        the first conversion) and the core steps on that repeated code: every
        sample is valid, :meth:`sample` returns the repeat, and the bit-true model
        agrees by stepping on the codes the ADC gave.

    Attributes
    ----------
    adc : ndarray
        The codes the core was given (after the faults), filled as it runs.
    """

    def __init__(self, inner, faults, adc_bits: int, *, at_pins: bool = False):
        self.inner = inner
        self.at_pins = bool(at_pins)
        self.samples = inner.samples
        self.faults = check_faults(faults, inner.samples, adc_bits)
        self.adc_bits = adc_bits
        n = inner.samples
        # The ADC rewrites are the bit-true analyses' (one definition: fbagen.fixed.faults).
        self._override, self._code = adc_overrides(self.faults, n, adc_bits)
        self._valid = np.ones(n, dtype=bool)
        self._reset = np.zeros(n, dtype=np.int64)
        for f in self.faults:
            if f.kind is FaultKind.DROP:
                self._valid[f.k0:f.end] = False
            elif f.kind is FaultKind.RESET:
                self._reset[f.k0] = f.cycles
        self.adc = np.zeros(n, dtype=np.int64)

    def sample(self, k: int) -> int:
        code = self.inner.sample(k)
        if self._override[k]:
            code = int(self._code[k])
        if self.at_pins and not self._valid[k]:        # a missed conversion: the last again
            code = int(self.adc[k - 1]) if k else 0
        self.adc[k] = code
        return code

    def settle(self, k: int, dac_code: int) -> None:
        self.inner.settle(k, dac_code)

    def control(self, k: int) -> Control:
        """Sample ``k``'s controls (at the pins every sample is valid: see ``at_pins``)."""
        return Control(bool(self._valid[k]) or self.at_pins, int(self._reset[k]))

    @property
    def missed(self) -> np.ndarray:
        """Per sample: a dropped sample (at the pins: a conversion the part missed)."""
        return ~self._valid

    @property
    def overrides(self) -> tuple[np.ndarray, np.ndarray]:
        """``(mask, code)`` per sample: the ADC code replaced by ``code`` where ``mask``."""
        return self._override.copy(), self._code.copy()

    @property
    def x(self):
        """The inner environment's true displacement per sample (a closed loop's)."""
        return getattr(self.inner, "x", None)


def with_faults(env, faults, adc_bits: int, *, at_pins: bool = False):
    """``env`` wrapped in a :class:`FaultyEnvironment` when any fault acts on it, else ``env``."""
    faults = check_faults(faults, env.samples, adc_bits)
    if any(f.kind not in INPUT_KINDS for f in faults):
        return FaultyEnvironment(env, faults, adc_bits, at_pins=at_pins)
    return env


def controls_of(env) -> list[Control]:
    """Every sample's :class:`Control` (an environment without ``control``: none)."""
    ctl = getattr(env, "control", None)
    if ctl is None:
        return [NO_CONTROL] * env.samples
    return [Control(*ctl(k)) for k in range(env.samples)]


def expected_cycles(controls, latency: int) -> np.ndarray:
    """The cycle a valid must rise at, per sample: ``latency``, ``-1`` for a dropped sample."""
    valid = np.array([bool(c[0]) for c in controls], dtype=bool)
    return np.where(valid, latency, -1).astype(np.int64)


def pin_resets(controls, period: int) -> dict[int, int]:
    """``{cycle: sample}`` of every cycle the board's ``rst`` is high at the top level.

    A reset of ``r`` cycles before sample ``k0`` holds ``rst`` in the ``r``
    cycles before the one the sample timer would strobe for ``k0`` (cycle
    ``k0 * period``, counted from the first cycle after the power-on reset): the
    timer restarts with a strobe in that very cycle, so the sampling instants do
    not move; the ADC read, the core and the DAC frame of sample ``k0 - 1`` are
    done by then, the DAC writer sends its control frame again before ``k0``'s
    code, and the telemetry restarts (sequence 0 at sample ``k0``).
    """
    out = {}
    for k, c in enumerate(controls):
        for j in range(1, int(c[1]) + 1):
            out[k * period - j] = k
    return out


def telemetry_schedule(controls, decimation: int) -> list[tuple[int, int]]:
    """``(sample, sequence byte)`` of every UART frame of a top-level run.

    A frame on every ``decimation``-th sample from the first, its sequence byte
    counting from 0; a reset before a sample restarts both there (the telemetry's
    registers are reset).
    """
    out, seg, due = [], 0, 0
    for k, c in enumerate(controls):
        if c[1]:
            seg, due = k, 0
        if (k - seg) % decimation == 0:
            out.append((k, due % 256))
            due += 1
    return out


@dataclass(frozen=True)
class Recovery:
    """How the loop came back after a fault (samples counted from the fault's end).

    Attributes
    ----------
    envelope : float
        ``max |X|`` over the window before the fault.
    peak : float
        ``max |X|`` from the fault's start to the end of the run.
    samples : int or None
        Samples from the fault's end until ``|X|`` stays within ``factor``
        times the envelope to the end of the run (0: it never left; None: it
        never came back).
    """

    envelope: float
    peak: float
    samples: int | None
    factor: float


def recovery(x, k0: int, end: int, *, window: int, factor: float = 2.0) -> Recovery:
    """The recovery of ``|x|`` after a fault over samples ``k0 .. end - 1``."""
    x = np.abs(np.asarray(x, dtype=float))
    if not 0 < window <= k0 < end <= len(x):
        raise ValueError(f"need 0 < window <= k0 < end <= {len(x)}, not window={window}, "
                         f"k0={k0}, end={end}")
    env = float(x[k0 - window:k0].max())
    after = x[end:]
    out = np.flatnonzero(after > factor * env)
    if out.size and out[-1] == after.size - 1:
        samples = None
    else:
        samples = int(out[-1] + 1) if out.size else 0
    return Recovery(env, float(x[k0:].max()), samples, factor)


def settling_samples(cfg, fixed_design) -> int:
    """The loop's own settling time in samples: the yardstick of a recovery.

    The linear closed loop's step settling time (the reading error within 2 %
    of a ``analysis.step_amplitude`` step, :func:`fbagen.design.analysis.step_metrics`,
    ideal converters) of the design behind ``fixed_design``, rounded up.
    """
    m = step_metrics(make_loop(cfg, fixed_design.design, quantized=False),
                     cfg.analysis.step_amplitude)
    return max(1, math.ceil(m.settling_time_s / cfg.t0 - 1e-9))
