"""Over-range inputs: every saturation, sticky flag and counter value matches bit for bit."""

import numpy as np
import pytest

from fbagen.cosim.check import bittrue_vectors
from fbagen.cosim.front import cosimulate, replay
from fbagen.fixed.bittrue import COUNTER_BITS
from fbagen.hdl.core import ControllerCore
from fbagen.config import Architecture


@pytest.mark.parametrize("arch", [(Architecture.PARALLEL, 1), (Architecture.SERIAL, 2)],
                         ids=["parallel", "serial2"])
def test_a_shock_far_beyond_full_scale_in_closed_loop(hardware, support, arch):
    """A 25 g step (10x the proof's full scale): the DAC and the ADC saturate and recover."""
    cfg, fd = hardware
    cfg = support.with_arch(cfg, fd, *arch)
    res = cosimulate(cfg, fd, support.shock(25.0, 600))
    got, want = res.trace.vectors, res.expected
    assert res.bit_exact, str(res.comparison.first)
    np.testing.assert_array_equal(got.flags, want.flags)
    np.testing.assert_array_equal(got.count, want.count)
    dac = fd.datapath.fmt("dac")
    assert (got.dac == dac.max_code).any()             # the DAC really rails
    assert (np.abs(got.adc) == 2 ** (cfg.adc.bits - 1)).any() or \
        (got.adc == 2 ** (cfg.adc.bits - 1) - 1).any()  # and so does the ADC
    assert want.count[-1] > 0 and want.flags[-1] != 0
    names = fd.datapath.saturating_ops()
    hit = {names[k] for k in range(len(names)) if want.flags[-1] >> k & 1}
    assert {"u_next", "dac"} <= hit


@pytest.mark.parametrize("pattern", ["stuck_high", "stuck_low", "alternating", "random"])
def test_saturated_adc_codes_open_loop(hardware, arch, pattern):
    """A stuck, railed or random ADC: the status words agree with the bit-true model."""
    cfg, fd = hardware
    top = 2 ** (cfg.adc.bits - 1)
    n = 120
    adc = {"stuck_high": np.full(n, top - 1), "stuck_low": np.full(n, -top),
           "alternating": np.where(np.arange(n) % 2, top - 1, -top),
           "random": np.random.default_rng(9).integers(-top, top, n)}[pattern]
    want = bittrue_vectors(fd.datapath, adc)
    core = ControllerCore.from_design(fd, architecture=arch[0], lanes=arch[1])
    res = replay(core, want)
    assert res.bit_exact, str(res.comparison.first)
    np.testing.assert_array_equal(res.trace.vectors.flags, want.flags)
    np.testing.assert_array_equal(res.trace.vectors.count, want.count)
    # a railed code is gated (one event per sample, the observer predicts); random codes
    # saturate several nodes per sample
    assert want.count[-1] > n if pattern == "random" else want.count[-1] >= n


@pytest.mark.parametrize("architecture", [Architecture.PARALLEL, Architecture.SERIAL],
                         ids=lambda a: a.value)   # the concrete cores ("auto" resolves to one)
def test_the_counter_saturates_at_16_bits(support, architecture):
    """256 saturating operations per sample: the counter stops at 65535, as in BitTrue."""
    dp = support.saturating_many(256)
    adc = np.random.default_rng(2).integers(-128, 128, 300)
    adc[:3] = [0, 1, -2]                 # in range: no event on those samples
    want = bittrue_vectors(dp, adc)
    assert want.count[-1] == (1 << COUNTER_BITS) - 1 and want.count[-2] == want.count[-1]
    assert want.count[2] == 0
    core = ControllerCore(datapath=dp, architecture=architecture)
    res = replay(core, want)
    assert res.bit_exact, str(res.comparison.first)
    np.testing.assert_array_equal(res.trace.vectors.count, want.count)
    assert res.trace.vectors.flags[-1] == (1 << 256) - 1
