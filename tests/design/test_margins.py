"""Stability margins: how far the true delay and plant may be from the design's."""

from pathlib import Path

import numpy as np
import pytest

from fbagen.config import load_config
from fbagen.design.analysis import bandwidth_hz, delay_robustness
from fbagen.design.margins import (PlantParameter, _radius, delay_margin, margin,
                                   perturbed_plant, plant_margins)
from fbagen.design.observer import ObserverMode
from fbagen.design.synthesis import design_controller, make_loop
from fbagen.model import Hold

FULL, KALMAN = ObserverMode.FULL_STATE, ObserverMode.KALMAN
HARDWARE = Path(__file__).resolve().parents[2] / "examples" / "hardware.toml"


def _physical(plant):
    m, c, k = (float(a[0, 0]) for a in (plant.mass, plant.damping, plant.stiffness))
    return np.sqrt(k / m), c / (2 * np.sqrt(k * m)), 1 / k


def test_perturbed_plant_changes_one_parameter_at_a_time(paper_cfg):
    wn, zeta, gain = _physical(paper_cfg.plant)
    for kw, want in (({"natural_frequency_pct": 10}, (1.1 * wn, zeta, gain)),
                     ({"damping_pct": -10}, (wn, 0.9 * zeta, gain)),
                     ({"gain_pct": 10}, (wn, zeta, 1.1 * gain))):
        assert _physical(perturbed_plant(paper_cfg.plant, **kw)) == pytest.approx(want, rel=1e-12)
    with pytest.raises(ValueError, match="above -100 %"):
        perturbed_plant(paper_cfg.plant, gain_pct=-100)


def test_margin_is_the_first_boundary_not_the_last():
    """Stable below 3.3 and again above 7: the margin is 3.3 (to the resolution)."""
    ok = lambda x: x < 3.3 or x > 7  # noqa: E731
    m = margin(ok, step=0.5, limit=10, resolution=0.01)
    assert 3.3 - 0.01 <= m < 3.3
    assert margin(lambda x: True, step=0.5, limit=10, resolution=0.01) == 10


def test_delay_margin_agrees_with_the_robustness_rows(designs):
    """The paper's full-state design: +0.5 stable, +1 and -0.5 not (see test_analysis)."""
    cfg, design = designs.get(Hold.RAMP, FULL)
    dm = delay_margin(cfg, design)
    rows = delay_robustness(lambda tau: make_loop(cfg, design, quantized=False, truth_delay_s=tau),
                            cfg.delay_s, cfg.t0, 1)
    stable = {r.offset_samples: r.stable for r in rows}
    assert stable[0.5] and not stable[1.0] and not stable[-0.5]
    assert 0.5 <= dm.plus < 1.0 and dm.minus < 0.5
    base = make_loop(cfg, design, quantized=False)
    assert _radius(base, cfg.plant, cfg.delay_s + dm.plus * cfg.t0) < 1
    assert _radius(base, cfg.plant, cfg.delay_s + (dm.plus + dm.resolution) * cfg.t0) >= 1


def test_plant_margin_is_the_stability_boundary(designs):
    """The ZOH Kalman design: just inside each finite margin the loop is stable, just
    outside it is not."""
    cfg, design = designs.get(Hold.ZOH, KALMAN)
    pm = plant_margins(cfg, design)
    assert set(pm) == set(PlantParameter)
    base = make_loop(cfg, design, quantized=False)
    finite = 0
    for p, m in pm.items():
        for sign, v in ((-1, m.minus), (1, m.plus)):
            if v >= m.limit:
                continue
            finite += 1
            kw = lambda pct: {f"{p.value}_pct": sign * pct}  # noqa: E731
            assert _radius(base, perturbed_plant(cfg.plant, **kw(v)), cfg.delay_s) < 1
            bad = perturbed_plant(cfg.plant, **kw(v + m.resolution))
            assert _radius(base, bad, cfg.delay_s) >= 1, (p, sign, v)
    assert finite >= 2


def test_hardware_example_survives_a_wrong_delay_and_plant():
    """examples/hardware.toml (retuned, bench/retune_hardware.py): stable for the true
    delay off by -2 .. +2 samples, at the extreme +-10 % plant corners with delay -2,
    0, +2, and F_hat's -10 dB bandwidth >= 2000 Hz (measured: 5903 Hz; worst corner
    0.9969; the paper's weights were unstable at +-1 sample)."""
    cfg = load_config(HARDWARE)
    design = design_controller(cfg)
    rows = delay_robustness(lambda tau: make_loop(cfg, design, quantized=False, truth_delay_s=tau),
                            cfg.delay_s, cfg.t0, 2)
    assert [r.offset_samples for r in rows] == [i / 2 for i in range(-4, 5)]
    assert all(r.stable for r in rows), rows
    base = make_loop(cfg, design, quantized=False)
    worst = max(_radius(base, perturbed_plant(cfg.plant, natural_frequency_pct=a,
                                              damping_pct=b, gain_pct=c),
                        cfg.delay_s + off * cfg.t0)
                for a in (-10, 10) for b in (-10, 10) for c in (-10, 10) for off in (-2, 0, 2))
    assert worst < 0.998, worst
    assert bandwidth_hz(base, "F_hat", cfg.analysis.bandwidth_level_db) >= 2000
