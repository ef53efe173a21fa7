"""The scaled delta-form realisation is the float controller, term for term."""

import dataclasses

import numpy as np
import pytest

from fbagen.design.controller import controller_step
from fbagen.errors import DesignError
from fbagen.fixed.compare import float_state
from fbagen.fixed.linear import linear_step
from fbagen.fixed.realise import realise


def _random_state(fd, rng):
    names = [s.name for s in fd.datapath.states()]
    state = fd.datapath.consistent({n: int(rng.integers(-2000, 2000)) for n in names})
    return names, tuple(state[n] for n in names)


@pytest.mark.parametrize("seed", range(5))
def test_linear_interpreter_equals_controller_step(hw, seed):
    """Float coefficients through the datapath == ``controller_step`` (1e-9 relative)."""
    cfg, design, fd, _, _ = hw
    rng = np.random.default_rng(seed)
    names, codes = _random_state(fd, rng)
    y = int(rng.integers(-5000, 5000))
    dp = fd.datapath
    state = {n: c * 2.0 ** -dp.fmt(n).frac_bits for n, c in zip(names, codes)}
    nxt, env = linear_step(dp, state, {"y": float(y)}, {}, quantized=False)
    lin = dataclasses.replace(design, u_limit=np.inf)
    c_next, u, mu = controller_step(lin, float_state(fd, names, codes), np.array([y * fd.adc_lsb]))
    assert env["u_next"] == pytest.approx(u[0] / fd.dac_lsb, rel=1e-9)
    real = fd.realisation
    for i, a in enumerate(real.deltas):
        unit = dp.node(a).unit
        assert nxt[a] == pytest.approx(c_next[i] / unit, rel=1e-9, abs=1e-9)


def test_full_state_design_is_refused(hw):
    cfg, design, *_ = hw
    from fbagen.design.summary import full_state_variant
    with pytest.raises(DesignError) as exc:
        realise(full_state_variant(design), cfg.adc.lsb, cfg.dac.lsb)
    assert str(exc.value) == ('observer.mode must be "kalman" or "poles" for a fixed-point '
                              'controller (the hardware measures only X), not "full_state"')


def test_structural_zeros_are_pruned(hw):
    """The mu1 row of ``A(I - LC) - I`` has exact zeros on X' and mu1."""
    _, _, fd, _, _ = hw
    row = fd.realisation.rows["muhat"]
    assert "vhat" not in row and "muhat" not in row
    assert row["du_km%d" % fd.realisation.ell] == pytest.approx(-1.0, rel=1e-12)
