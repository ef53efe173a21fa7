"""Stability margins of a float design: how wrong the delay and the plant may be.

The loop is the design's own (observer or full state) against the ZOH truth
plant with the quantisers off, as in :func:`~fbagen.design.summary.design_summary`.
A margin is the largest deviation such that every smaller one (in the same
direction) keeps the closed loop stable: a scan in coarse steps, then a
bisection of the first stable/unstable interval.

The plant ``X/(F - U) = 1/(M s^2 + C s + K)`` is perturbed one physical
parameter at a time, the others held:

* natural frequency ``w_n = sqrt(K/M)`` times ``1 + p`` (``M / (1+p)^2``,
  ``C / (1+p)``: damping ratio and static gain kept);
* damping ratio ``zeta = C / (2 sqrt(K M))`` times ``1 + p`` (``C (1+p)``);
* gain (the whole transfer function) times ``1 + p`` (``M, C, K / (1+p)``).
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass
from typing import Callable

from ..config import DesignConfig
from ..model.plant import Plant
from ..model.truth import truth_plant
from ..records import Record
from .analysis import spectral_radius
from .closed_loop import Loop
from .controller import ControllerDesign
from .synthesis import make_loop

__all__ = ["PlantParameter", "Margin", "perturbed_plant", "margin", "delay_margin",
           "plant_margins", "plant_corners_stable", "DELAY_LIMIT_SAMPLES", "PLANT_LIMIT_PCT"]

#: How far the margins are searched (a margin at the limit is "at least" the limit).
DELAY_LIMIT_SAMPLES = 10.0
PLANT_LIMIT_PCT = 50.0


class PlantParameter(enum.Enum):
    """A physical parameter of the plant that may differ from the model."""

    NATURAL_FREQUENCY = "natural_frequency"
    DAMPING = "damping"
    GAIN = "gain"


@dataclass(frozen=True)
class Margin(Record):
    """The stable range ``[-minus, +plus]`` around nominal, each side capped at ``limit``."""

    minus: float
    plus: float
    limit: float
    resolution: float


def perturbed_plant(plant: Plant, *, natural_frequency_pct: float = 0.0,
                    damping_pct: float = 0.0, gain_pct: float = 0.0) -> Plant:
    """The plant with its natural frequency, damping ratio and gain changed by percentages."""
    wn, zeta, gain = (1 + natural_frequency_pct / 100, 1 + damping_pct / 100,
                      1 + gain_pct / 100)
    if min(wn, zeta, gain) <= 0:
        raise ValueError(f"a plant perturbation must stay above -100 %, not "
                         f"{natural_frequency_pct:g} / {damping_pct:g} / {gain_pct:g} %")
    return dataclasses.replace(plant, mass=plant.mass / wn ** 2 / gain,
                               damping=plant.damping * zeta / wn / gain,
                               stiffness=plant.stiffness / gain)


def margin(stable: Callable[[float], bool], *, step: float, limit: float,
           resolution: float) -> float:
    """Largest ``m <= limit`` with ``stable(x)`` for every scanned ``0 < x <= m``."""
    good, x = 0.0, step
    while x <= limit + 1e-12:
        if not stable(x):
            bad = x
            while bad - good > resolution:
                mid = 0.5 * (good + bad)
                good, bad = (mid, bad) if stable(mid) else (good, mid)
            return good
        good, x = x, x + step
    return min(good, limit)


def _radius(base: Loop, plant: Plant, delay_s: float) -> float:
    """Spectral radius of ``base`` against another truth plant."""
    truth = base.truth.with_delay(delay_s) if plant is base.truth.plant else \
        truth_plant(plant, delay_s, base.truth.delay.t0)
    return spectral_radius(dataclasses.replace(base, truth=truth))


def delay_margin(cfg: DesignConfig, design: ControllerDesign, *,
                 limit: float = DELAY_LIMIT_SAMPLES, resolution: float = 0.01,
                 base: Loop | None = None) -> Margin:
    """How many samples the true delay may be shorter (``minus``) or longer (``plus``).

    ``base``: the design's loop with ideal converters, when the caller has made it.
    """
    base = make_loop(cfg, design, quantized=False) if base is None else base

    def side(sign):
        def ok(off):
            tau = cfg.delay_s + sign * off * cfg.t0
            return tau > 0 and _radius(base, cfg.plant, tau) < 1
        return margin(ok, step=0.5, limit=limit, resolution=resolution)
    return Margin(side(-1), side(+1), limit, resolution)


def plant_margins(cfg: DesignConfig, design: ControllerDesign, *,
                  limit: float = PLANT_LIMIT_PCT, resolution: float = 0.25,
                  base: Loop | None = None) -> dict[PlantParameter, Margin]:
    """For each plant parameter, how many percent it may fall (``minus``) or rise (``plus``).

    ``base``: the design's loop with ideal converters, when the caller has made it.
    """
    base = make_loop(cfg, design, quantized=False) if base is None else base
    out = {}
    for p in PlantParameter:
        def side(sign, p=p):
            def ok(pct):
                pl = perturbed_plant(cfg.plant, **{f"{p.value}_pct": sign * pct})
                return _radius(base, pl, cfg.delay_s) < 1
            return margin(ok, step=5.0, limit=limit, resolution=resolution)
        out[p] = Margin(side(-1), side(+1), limit, resolution)
    return out


def plant_corners_stable(cfg: DesignConfig, design: ControllerDesign, *, pct: float,
                         delay_offsets: tuple[float, ...]) -> tuple[bool, float]:
    """Stable at every corner of ``+-pct`` in all three plant parameters, at every delay offset.

    Returns ``(all stable, the largest spectral radius)``.
    """
    base = make_loop(cfg, design, quantized=False)
    worst = 0.0
    signs = (-1.0, 0.0, 1.0)
    for a in signs:
        for b in signs:
            for c in signs:
                pl = perturbed_plant(cfg.plant, natural_frequency_pct=a * pct,
                                     damping_pct=b * pct, gain_pct=c * pct)
                for off in delay_offsets:
                    worst = max(worst, _radius(base, pl, cfg.delay_s + off * cfg.t0))
    return worst < 1, worst
