"""One front for the bit-true closed loop: :func:`run_loops` over the registered engines.

As :func:`fbagen.cosim.front.cosimulate` takes a backend, :func:`run_loops`
takes an :class:`Engine`. Each engine module registers its runner here at
import (:func:`register_engine`), so the front never imports an engine; the
package :mod:`fbagen.fixed` imports the built-in two:

* :attr:`Engine.BATCH`: :mod:`fbagen.fixed.batch_engine`, every run a row of
  numpy ``int64`` arrays (refuses a datapath whose intermediates leave
  ``int64``: :class:`EngineRefused`);
* :attr:`Engine.INTERPRETER`: :mod:`fbagen.fixed.loop`, run by run on Python
  integers (any width).

:attr:`Engine.AUTO` runs the batch engine unless it refuses the datapath,
then the interpreter. The engines give the same words, flags, counters and
displacements bit for bit, so the same :class:`BatchRun`, whichever ran
(:attr:`BatchRun.engine` says which).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..config import DesignConfig, Scenario
from ..design.stimuli import adc_noise, n_samples, stimulus
from ..errors import DesignError
from ..model.truth import TruthPlant
from .design import FixedDesign

__all__ = ["Engine", "EngineRefused", "LoopInputs", "BatchRun", "register_engine",
           "registered_engines", "get_engine", "run_loops", "scenario_inputs"]


class Engine(enum.Enum):
    """Which engine runs the bit-true closed loops."""

    AUTO = "auto"                #: the batch engine, or the interpreter if it refuses
    BATCH = "batch"              #: :mod:`fbagen.fixed.batch_engine`
    INTERPRETER = "interpreter"  #: :mod:`fbagen.fixed.loop`


class EngineRefused(ValueError):
    """An engine cannot run this datapath exactly (:attr:`Engine.AUTO` tries the next)."""


def _float_array(name: str, a, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, not {arr.shape}")
    return arr


def codes_array(name: str, a, ndim: int = 2) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim != ndim or not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{name} must be a {ndim}-d integer array (batch, samples), "
                         f"not {arr.dtype} of shape {arr.shape}")
    return arr.astype(np.int64)


@dataclass(frozen=True, eq=False)
class LoopInputs:
    """What a batch of closed-loop runs is given (one axis); checked and normalised.

    Attributes
    ----------
    truth : TruthPlant or tuple of TruthPlant
        One plant for every run, or one per run (delays may differ).
    f0, f1 : ndarray of float, (runs, samples)
        The acceleration at the start and the end of each period, per run.
    noise : ndarray of float, (runs, samples), or None
        ADC noise in displacement units (None: none).
    x0 : ndarray of float, (runs, 2), or None
        Initial plant state ``[X, X']`` (a ``(2,)`` is given to every run; None: rest).
    adc_override : (ndarray of bool, ndarray of int64), each (runs, samples), or None
        ``(mask, code)``: where ``mask[b, k]``, run ``b``'s ADC returns
        ``code[b, k]`` whatever ``X`` (a stuck or railed converter).
    """

    truth: TruthPlant | tuple[TruthPlant, ...]
    f0: np.ndarray
    f1: np.ndarray
    noise: np.ndarray | None = None
    x0: np.ndarray | None = None
    adc_override: tuple[np.ndarray, np.ndarray] | None = None

    def __post_init__(self):
        f0 = np.asarray(self.f0, dtype=float)
        if f0.ndim != 2:
            raise ValueError(f"f0 must have shape (batch, samples), not {f0.shape}")
        batch, n = f0.shape
        put = object.__setattr__
        put(self, "f0", f0)
        put(self, "f1", _float_array("f1", self.f1, (batch, n)))
        if self.noise is not None:
            put(self, "noise", _float_array("noise", self.noise, (batch, n)))
        if not isinstance(self.truth, TruthPlant):
            plants = tuple(self.truth)
            if len(plants) != batch:
                raise ValueError(f"truth must be one TruthPlant or {batch} (one per run), "
                                 f"not {len(plants)}")
            put(self, "truth", plants)
        if any(p.n_axes != 1 or p.phi.shape != (2, 2) for p in self.plants):
            raise ValueError("truth: the batch loop supports one-axis plants ([X, X']) only")
        if self.x0 is not None:
            put(self, "x0", np.broadcast_to(np.asarray(self.x0, dtype=float), (batch, 2)))
        if self.adc_override is not None:
            mask = np.asarray(self.adc_override[0], dtype=bool)
            forced = codes_array("adc_override code", self.adc_override[1])
            if mask.shape != (batch, n) or forced.shape != (batch, n):
                raise ValueError(f"adc_override must be two arrays of shape {(batch, n)}, not "
                                 f"{mask.shape} and {forced.shape}")
            put(self, "adc_override", (mask, forced))

    @property
    def runs(self) -> int:
        return self.f0.shape[0]

    @property
    def samples(self) -> int:
        return self.f0.shape[1]

    @property
    def plants(self) -> tuple[TruthPlant, ...]:
        """One truth plant per run."""
        return (self.truth,) * self.runs if isinstance(self.truth, TruthPlant) else self.truth


@dataclass(frozen=True, eq=False)
class BatchRun:
    """A batch of closed-loop bit-true runs: each row is one :class:`~fbagen.fixed.loop.FixedRun`.

    Attributes
    ----------
    adc, dac, accel, flags, count, lock, lock_losses : ndarray of int64, (batch, samples)
        ADC codes in, DAC and accel words out, the sticky flags, the
        saturation counter, the lock state and the loss-of-lock counter after
        each sample (the status word's fields).
    x : ndarray of float, (batch, samples)
        The true displacement ``X(k)``.
    event_names : tuple of str
        The saturating nodes, in op order (flag bit ``k`` is ``event_names[k]``).
    events : ndarray of int64, (batch, len(event_names))
        Saturation events per node over each run.
    state_names : tuple of str
    final_states : ndarray of int64, (batch, states)
        The controller's state registers after the last sample.
    states : ndarray of int64, (batch, samples, states), or None
        The state registers before each sample (as :attr:`FixedRun.states`),
        with ``record_states``: the lock state and its counters among them.
    node_hits : ndarray of bool, (batch, samples, len(event_names)), or None
        With ``record_hits``: which nodes saturated in each sample (the events
        of a sample are its row's sum, uncapped by the counter).
    engine : Engine
        The engine that ran the batch (:attr:`Engine.BATCH` or :attr:`Engine.INTERPRETER`).
    """

    adc: np.ndarray
    dac: np.ndarray
    accel: np.ndarray
    flags: np.ndarray
    count: np.ndarray
    lock: np.ndarray
    lock_losses: np.ndarray
    x: np.ndarray
    event_names: tuple[str, ...]
    events: np.ndarray
    state_names: tuple[str, ...]
    final_states: np.ndarray
    states: np.ndarray | None = None
    node_hits: np.ndarray | None = None
    engine: Engine = Engine.BATCH

    @property
    def batch(self) -> int:
        """Number of runs."""
        return self.adc.shape[0]

    def events_of(self, b: int) -> dict[str, int]:
        """Run ``b``'s saturation events per node (as :attr:`FixedRun.events`)."""
        return {name: int(c) for name, c in zip(self.event_names, self.events[b])}


#: ``runner(fixed_design, inputs, *, record_states, record_hits, progress) -> BatchRun``.
Runner = Callable[..., BatchRun]

_REGISTRY: dict[Engine, Runner] = {}


def register_engine(engine: Engine) -> Callable[[Runner], Runner]:
    """Decorator: the decorated function runs ``engine``'s loops.

    Raises
    ------
    TypeError
        If ``engine`` is not an :class:`Engine` or is :attr:`Engine.AUTO`.
    ValueError
        If another function already runs ``engine``.
    """
    if not isinstance(engine, Engine) or engine is Engine.AUTO:
        raise TypeError(f"engine must be Engine.BATCH or Engine.INTERPRETER, not {engine!r}")

    def decorate(fn: Runner) -> Runner:
        if engine in _REGISTRY and _REGISTRY[engine] is not fn:
            raise ValueError(f"engine {engine.value!r} is registered already, to "
                             f"{_REGISTRY[engine].__name__}")
        _REGISTRY[engine] = fn
        return fn
    return decorate


def registered_engines() -> tuple[Engine, ...]:
    """The engines that have a runner, in :class:`Engine` order."""
    return tuple(e for e in Engine if e in _REGISTRY)


def get_engine(engine: Engine) -> Runner:
    """The runner of ``engine`` (not :attr:`Engine.AUTO`).

    Raises
    ------
    KeyError
        If no runner is registered for it.
    """
    try:
        return _REGISTRY[engine]
    except KeyError:
        raise KeyError(f"no runner is registered for engine {engine!r} "
                       "(import fbagen.fixed)") from None


def run_loops(fixed_design: FixedDesign, inputs: LoopInputs, engine: Engine = Engine.AUTO, *,
              record_states: bool = False, record_hits: bool = False,
              progress: Callable[[int, int], object] | None = None) -> BatchRun:
    """The bit-true controller ``fixed_design`` in closed loop, one run per row of ``inputs``.

    Row ``b`` is :func:`~fbagen.fixed.loop.run_fixed_loop` on ``inputs``' row
    ``b`` (its plant, acceleration, noise, start and ADC rewrites), with the
    design's converters, word for word and bit for bit on either engine.
    ``record_states`` and ``record_hits`` fill :attr:`BatchRun.states` and
    :attr:`BatchRun.node_hits`. ``progress(done, total)`` is called as the
    runs go (the batch engine every 10 000 samples of every run, the
    interpreter every 10 000 samples of each run: ``done / total`` is the
    fraction run).

    Raises
    ------
    EngineRefused
        If ``engine`` (not :attr:`Engine.AUTO`) cannot run the datapath exactly.
    """
    if not isinstance(engine, Engine):
        raise TypeError(f"engine must be an Engine, not {engine!r}")
    if not isinstance(inputs, LoopInputs):
        raise TypeError(f"inputs must be a LoopInputs, not {type(inputs).__name__}")
    kw = dict(record_states=record_states, record_hits=record_hits, progress=progress)
    if engine is not Engine.AUTO:
        return get_engine(engine)(fixed_design, inputs, **kw)
    try:
        return get_engine(Engine.BATCH)(fixed_design, inputs, **kw)
    except EngineRefused:
        return get_engine(Engine.INTERPRETER)(fixed_design, inputs, **kw)


def scenario_inputs(cfg: DesignConfig, sc: Scenario, samples: int | None):
    """``(f0, f1, noise)`` of the first ``samples`` samples of a scenario, ``(samples, 1)`` each."""
    total = n_samples(sc, cfg.t0)
    n = total if samples is None else samples
    if not 1 <= n <= total:
        raise DesignError(f"samples must be from 1 to the {total} samples of scenario "
                          f"{sc.name!r}, not {n}")
    f0, f1 = stimulus(sc, cfg.t0, 1, cfg.base_dir)
    v = adc_noise(sc, f0.shape[0], 1, cfg.adc.noise_rms_lsb * cfg.adc.lsb)
    return f0[:n], f1[:n], v[:n]

