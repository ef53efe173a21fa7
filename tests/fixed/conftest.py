"""The hardware-realistic design, quantised once per session."""

from __future__ import annotations

from pathlib import Path

import pytest

from fbagen.config import load_config
from fbagen.design.synthesis import design_controller
from fbagen.fixed.pipeline import fixed_design
from fbagen.model.truth import truth_plant

HARDWARE_TOML = Path(__file__).resolve().parents[2] / "examples" / "hardware.toml"


@pytest.fixture(scope="session")
def hw():
    """``(cfg, design, fixed design, one-step error on the budget run, truth plant)``."""
    cfg = load_config(HARDWARE_TOML)
    design = design_controller(cfg)
    fd, err = fixed_design(cfg, design)
    return cfg, design, fd, err, truth_plant(cfg.plant, cfg.delay_s, cfg.t0)
