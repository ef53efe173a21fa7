"""The bit-true controller in closed loop with the truth plant.

Per sample: the ADC converts ``X(k) + noise`` to a code, the bit-true model
turns it into a DAC code, and the DAC code (times its LSB) drives the truth
plant through the exact loop delay. Every code, status word and controller
state is recorded, so runs can be replayed into the HDL and compared with a
float controller started from the same state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.truth import TruthPlant, drive_terms, plant_step_terms
from .bittrue import COUNTER_BITS, BitTrue
from .datapath import Datapath

__all__ = ["FixedRun", "run_fixed_loop", "adc_code"]

_COUNT_TOP = (1 << COUNTER_BITS) - 1     # the status counter saturates there


def adc_code(x: float, lsb: float, bits: int) -> int:
    """The code of a bipolar ADC (round to nearest, clipped to the code range)."""
    top = 1 << (bits - 1)
    return int(min(max(round(x / lsb), -top), top - 1))


@dataclass(frozen=True, eq=False)
class FixedRun:
    """A closed-loop bit-true run (arrays over samples)."""

    adc: np.ndarray          # ADC codes fed to the controller
    dac: np.ndarray          # DAC codes out
    accel: np.ndarray        # measured-acceleration words out
    flags: np.ndarray        # sticky saturation flags after each sample
    count: np.ndarray        # saturation counter after each sample
    x: np.ndarray            # true displacement X(k)
    state_names: list        # names of the controller's state registers
    states: list             # their codes (a tuple) before each sample
    events: dict             # saturation events per node over the run
    hits: np.ndarray | None = None   # saturation events in each sample (the counter unsaturated)


def run_fixed_loop(dp: Datapath, truth: TruthPlant, adc_lsb: float, adc_bits: int,
                   dac_lsb: float, f0: np.ndarray, f1: np.ndarray,
                   noise: np.ndarray | None = None, record_states: bool = True,
                   x0: np.ndarray | None = None, progress=None,
                   adc_override: tuple[np.ndarray, np.ndarray] | None = None) -> FixedRun:
    """Run the bit-true controller against the truth plant (one axis).

    Parameters
    ----------
    f0, f1 : ndarray, (samples, 1)
        The acceleration at the start and the end of each period.
    noise : ndarray, (samples, 1), optional
        ADC noise in displacement units.
    x0 : ndarray, optional
        Initial plant state ``[X, X']``.
    progress : callable, optional
        Called as ``progress(done, total)`` every 10 000 samples.
    adc_override : (ndarray of bool, ndarray of int), optional
        ``(mask, code)`` per sample: the controller is given ``code[k]``
        instead of the converted one where ``mask[k]`` (a stuck or railed ADC,
        :attr:`fbagen.cosim.faults.FaultyEnvironment.overrides`).
    """
    n_samp = f0.shape[0]
    # The plant in a fixed order of float operations (not BLAS), as the batch loop does.
    wx = np.stack(drive_terms(truth.psi0.tolist(), truth.psi1.tolist(), f0.T, f1.T), 1).tolist()
    coefs = truth.phi.tolist(), truth.gam_old.tolist(), truth.gam_new.tolist()
    lt = truth.delay.samples
    v = np.zeros(n_samp) if noise is None else noise[:, 0]
    bt = BitTrue(dp)
    hist = [[0.0]] * (lt + 1)     # U(k-1), U(k-2), ...
    x = [0.0, 0.0] if x0 is None else [float(c) for c in x0]
    cols = {k: [0] * n_samp for k in ("adc", "dac", "accel", "flags", "count", "hits")}
    mask, forced = (None, None) if adc_override is None else adc_override
    total = 0
    xs = np.zeros(n_samp)
    states = []
    state_names = [s.name for s in dp.states()]
    for k in range(n_samp):
        code = adc_code(x[0] + v[k], adc_lsb, adc_bits)
        if mask is not None and mask[k]:
            code = int(forced[k])
        if record_states:
            states.append(bt.state_tuple())
        o = bt.step(code)
        u = [o.dac * dac_lsb]
        xs[k] = x[0]
        x = plant_step_terms(*coefs, x, hist[lt - 1], hist[lt - 2] if lt >= 2 else u, wx[k])
        hist = [u] + hist[:-1]
        cols["adc"][k], cols["dac"][k], cols["accel"][k] = code, o.dac, o.accel
        cols["flags"][k], cols["count"][k] = o.status.flags, o.status.count
        if o.status.count != total or total >= _COUNT_TOP:   # past its top: the events
            now = o.status.count if o.status.count < _COUNT_TOP else sum(bt.events.values())
            cols["hits"][k], total = now - total, now
        if progress is not None and (k + 1) % 10_000 == 0:
            progress(k + 1, n_samp)
    arr = {k: _codes(v_) for k, v_ in cols.items()}
    return FixedRun(arr["adc"], arr["dac"], arr["accel"], arr["flags"], arr["count"], xs,
                    state_names, states, dict(bt.events), arr["hits"])


def _codes(values: list) -> np.ndarray:
    """Integer codes as ``int64``, or exact Python ints (``object``) past 64 bits."""
    try:
        return np.array(values, dtype=np.int64)
    except OverflowError:      # e.g. an accel word with many fraction bits
        return np.array(values, dtype=object)
