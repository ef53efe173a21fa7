"""Acceleration stimuli sampled for the truth plant.

A stimulus is returned as two arrays ``(f0, f1)`` of shape (samples, n): the
acceleration at the start of every period and its left limit at the end. The
truth plant integrates ``F`` exactly as linear over each period (for a
piecewise-constant stimulus ``f1 == f0``). Steps and square edges fall on
sample instants (rounded to the nearest sample).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import scipy.signal

from ..config import Scenario, ScenarioKind
from ..config.schema import MAX_SCENARIO_SAMPLES
from ..errors import ConfigError

__all__ = ["stimulus", "adc_noise", "n_samples", "lengthen", "EXTENSIBLE"]


def n_samples(sc: Scenario, t0: float) -> int:
    """Number of samples in a scenario (at least one)."""
    return max(1, int(round(sc.duration_s / t0)))


#: Scenario kinds that go on past their ``duration_s`` unchanged: a step holds, a square
#: and a sine repeat, noise is drawn further from the same seed.
EXTENSIBLE = (ScenarioKind.STEP, ScenarioKind.SQUARE, ScenarioKind.SINE, ScenarioKind.NOISE)


def lengthen(sc: Scenario, samples: int, t0: float) -> Scenario:
    """``sc`` long enough for ``samples`` samples (itself when it already is).

    Raises
    ------
    ConfigError
        If ``samples`` is not a positive integer, is beyond
        :data:`~fbagen.config.schema.MAX_SCENARIO_SAMPLES`, or the scenario is longer
        only by changing what it is (a chirp sweeps once, a CSV file ends).
    """
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ConfigError(f"the number of samples must be a positive integer, not {samples!r}")
    if samples > MAX_SCENARIO_SAMPLES:
        raise ConfigError(f"the number of samples must be at most {MAX_SCENARIO_SAMPLES}, not "
                          f"{samples}")
    have = n_samples(sc, t0)
    if samples <= have:
        return sc
    if sc.kind not in EXTENSIBLE:
        raise ConfigError(f"scenario {sc.name!r} ({sc.kind.value}) has {have} samples "
                          f"({sc.duration_s:g} s), fewer than the {samples} asked for; a "
                          f"{sc.kind.value} cannot run longer than its scenario.duration_s: "
                          f"ask for at most {have} samples, or lengthen the scenario")
    return dataclasses.replace(sc, duration_s=samples * t0 * (1 + 1e-9))


def _smooth(fn, n_samp: int, t0: float) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n_samp + 1) * t0
    v = fn(t)
    return v[:-1], v[1:]


def _csv(sc: Scenario, t0: float, n_samp: int, base_dir: Path) -> np.ndarray:
    p = Path(sc.path)
    p = p if p.is_absolute() else base_dir / p
    try:
        data = np.loadtxt(p, delimiter=",", ndmin=2, comments="#")
    except (OSError, ValueError) as exc:
        raise ConfigError(f"scenario.{sc.name}.path: cannot read CSV {str(p)!r}: {exc}") from None
    if sc.column >= data.shape[1]:
        raise ConfigError(f"scenario.{sc.name}.column must be below {data.shape[1]} "
                          f"(the file's column count), not {sc.column}")
    col = data[:, sc.column]
    rate = sc.sample_rate_hz
    t_file = np.arange(len(col)) / rate
    t = np.arange(n_samp + 1) * t0
    return np.interp(t, t_file, col, right=col[-1])


def stimulus(sc: Scenario, t0: float, n_axes: int = 1,
             base_dir: Path = Path(".")) -> tuple[np.ndarray, np.ndarray]:
    """Sample a scenario: ``(f0, f1)``, each of shape (samples, n_axes)."""
    n_samp = n_samples(sc, t0)
    k = np.arange(n_samp)
    if sc.kind == ScenarioKind.STEP:
        v = np.where(k >= round(sc.start_s / t0), sc.amplitude, 0.0)
        a0 = a1 = v
    elif sc.kind == ScenarioKind.SQUARE:
        # A rectangular wave between 0 and the amplitude: every edge is a step.
        half = max(1, int(round(0.5 / (sc.frequency_hz * t0))))
        v = np.where((k // half) % 2 == 0, sc.amplitude, 0.0)
        a0 = a1 = v
    elif sc.kind == ScenarioKind.SINE:
        a0, a1 = _smooth(lambda t: sc.amplitude * np.sin(2 * np.pi * sc.frequency_hz * t),
                         n_samp, t0)
    elif sc.kind == ScenarioKind.CHIRP:
        a0, a1 = _smooth(lambda t: sc.amplitude * scipy.signal.chirp(
            t, sc.f0_hz, sc.duration_s, sc.f1_hz, method="linear", phi=-90), n_samp, t0)
    elif sc.kind == ScenarioKind.NOISE:
        rng = np.random.default_rng(sc.seed)
        # One-sided ASD a: white noise of variance a^2 fs / 2, held over each period.
        a0 = a1 = rng.normal(0.0, sc.asd * np.sqrt(0.5 / t0), n_samp)
    else:
        v = _csv(sc, t0, n_samp, base_dir)
        a0, a1 = v[:-1], v[1:]
    f0 = np.zeros((n_samp, n_axes))
    f1 = np.zeros((n_samp, n_axes))
    f0[:, sc.axis], f1[:, sc.axis] = a0, a1
    return f0, f1


def adc_noise(sc: Scenario, n_samp: int, n_axes: int, rms: float) -> np.ndarray:
    """Gaussian ADC noise of standard deviation ``rms`` (reproducible per scenario)."""
    if rms == 0:
        return np.zeros((n_samp, n_axes))
    rng = np.random.default_rng([sc.seed, 0xADC])
    return rng.normal(0.0, rms, (n_samp, n_axes))
