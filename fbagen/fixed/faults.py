"""Faults of a closed-loop run: what goes wrong, when, and what it does to the inputs.

A :class:`Fault` is one event of a :class:`FaultKind` at sample ``k0``: the
ADC stuck or railed (its codes rewritten, :func:`adc_overrides`), an
over-range shock or a sustained over-range input (the acceleration changed,
:func:`apply_shocks`), a reset of the core or a dropped sample (its control
inputs). The bit-true analyses (:mod:`fbagen.fixed.overload`) and the
co-simulation (:mod:`fbagen.cosim.faults`, which applies the control faults
to the hardware and says what each fault must do there) take the same
:class:`Fault` objects.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from ..errors import DesignError

__all__ = ["FaultKind", "Fault", "ADC_KINDS", "INPUT_KINDS", "check_faults", "apply_shocks",
           "adc_overrides"]


class FaultKind(enum.Enum):
    """What goes wrong."""

    ADC_STUCK = "adc_stuck"          #: the ADC returns ``code`` for ``n`` samples
    ADC_RAIL_HIGH = "adc_rail_high"  #: the ADC returns its largest code for ``n`` samples
    ADC_RAIL_LOW = "adc_rail_low"    #: the ADC returns its smallest code for ``n`` samples
    SHOCK = "shock"                  #: ``amplitude`` added to the acceleration for ``n`` samples
    OVERRANGE = "overrange"          #: the acceleration held at ``amplitude`` for ``n`` samples
    RESET = "reset"                  #: ``rst`` high for ``cycles`` cycles before sample ``k0``
                                     #: (at the pins: the board's,
                                     #: :func:`fbagen.cosim.faults.pin_resets`)
    DROP = "drop"                    #: no ``adc_valid`` for ``n`` samples from ``k0`` (at
                                     #: the pins: conversions the ADC missed)


#: The kinds that rewrite ADC codes.
ADC_KINDS = (FaultKind.ADC_STUCK, FaultKind.ADC_RAIL_HIGH, FaultKind.ADC_RAIL_LOW)
#: The kinds that act on the acceleration (the world), not on the electronics.
INPUT_KINDS = (FaultKind.SHOCK, FaultKind.OVERRANGE)


def _int(name: str, v, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
        raise DesignError(f"fault {name} must be an integer of at least {lo}, not {v!r}")
    return int(v)


@dataclass(frozen=True)
class Fault:
    """One fault event, from sample ``k0`` for ``n`` samples.

    Build one with the constructors (:meth:`stuck`, :meth:`rail`, :meth:`shock`,
    :meth:`reset`, :meth:`drop`).

    Attributes
    ----------
    kind : FaultKind
    k0 : int
        The first sample affected (for a reset: the sample it precedes).
    n : int
        Samples affected (1 for a reset).
    code : int or None
        The stuck code (:attr:`FaultKind.ADC_STUCK` only).
    amplitude : float or None
        The acceleration added (:attr:`FaultKind.SHOCK`) or held
        (:attr:`FaultKind.OVERRANGE`), in input units; None for the others.
    cycles : int
        Clock cycles ``rst`` is high (:attr:`FaultKind.RESET` only).

    Raises
    ------
    DesignError
        For an unknown kind or a parameter that does not fit it (one line).
    """

    kind: FaultKind
    k0: int
    n: int = 1
    code: int | None = None
    amplitude: float | None = None
    cycles: int = 1

    def __post_init__(self):
        if not isinstance(self.kind, FaultKind):
            raise DesignError(f"fault kind must be a FaultKind "
                              f"({', '.join(k.name for k in FaultKind)}), not {self.kind!r}")
        object.__setattr__(self, "k0", _int("k0", self.k0, 0))
        object.__setattr__(self, "n", _int("n", self.n, 1))
        object.__setattr__(self, "cycles", _int("cycles", self.cycles, 1))
        kind = self.kind
        if (self.code is not None) != (kind is FaultKind.ADC_STUCK):
            raise DesignError(f"a {kind.value} fault {'needs' if self.code is None else 'takes no'}"
                              f" ADC code")
        if self.code is not None:
            object.__setattr__(self, "code", _int("code", self.code, -(1 << 62)))
        if (self.amplitude is not None) != (kind in INPUT_KINDS):
            raise DesignError(f"a {kind.value} fault "
                              f"{'needs' if self.amplitude is None else 'takes no'} amplitude")
        if self.amplitude is not None:
            if isinstance(self.amplitude, bool) or not isinstance(
                    self.amplitude, (int, float, np.floating, np.integer)) \
                    or not math.isfinite(self.amplitude):
                raise DesignError(f"a {kind.value}'s amplitude must be a finite number, not "
                                  f"{self.amplitude!r}")
            object.__setattr__(self, "amplitude", float(self.amplitude))
        if kind is FaultKind.RESET and self.n != 1:
            raise DesignError(f"a reset precedes one sample (n = 1), not n = {self.n}; "
                              f"use cycles= for a longer reset")
        if kind is not FaultKind.RESET and self.cycles != 1:
            raise DesignError(f"a {kind.value} fault takes no cycles")

    # ---------------------------------------------------------- constructors
    @classmethod
    def stuck(cls, k0: int, n: int, code: int) -> "Fault":
        """The ADC stuck at ``code`` for samples ``k0 .. k0 + n - 1``, then released."""
        return cls(FaultKind.ADC_STUCK, k0, n, code=code)

    @classmethod
    def rail(cls, k0: int, n: int, *, high: bool = True) -> "Fault":
        """The ADC railed at its positive (``high``) or negative full-scale code."""
        return cls(FaultKind.ADC_RAIL_HIGH if high else FaultKind.ADC_RAIL_LOW, k0, n)

    @classmethod
    def shock(cls, k0: int, n: int, amplitude: float) -> "Fault":
        """``amplitude`` (input units) added to the acceleration over samples ``k0 ..``."""
        return cls(FaultKind.SHOCK, k0, n, amplitude=amplitude)

    @classmethod
    def overrange(cls, k0: int, n: int, level: float) -> "Fault":
        """The acceleration held at ``level`` (input units) over samples ``k0 ..``: a
        sustained over-range input, which replaces the stimulus while it lasts."""
        return cls(FaultKind.OVERRANGE, k0, n, amplitude=level)

    @classmethod
    def reset(cls, k0: int, cycles: int = 1) -> "Fault":
        """``rst`` high for ``cycles`` clock cycles just before sample ``k0``'s ``adc_valid``."""
        return cls(FaultKind.RESET, k0, cycles=cycles)

    @classmethod
    def drop(cls, k0: int, n: int = 1) -> "Fault":
        """``adc_valid`` missing for samples ``k0 .. k0 + n - 1``."""
        return cls(FaultKind.DROP, k0, n)

    @property
    def end(self) -> int:
        """The first sample after the fault."""
        return self.k0 + self.n

    def adc_code(self, adc_bits: int) -> int | None:
        """The code the ADC returns under this fault (None: not an ADC fault)."""
        if self.kind is FaultKind.ADC_STUCK:
            return self.code
        if self.kind is FaultKind.ADC_RAIL_HIGH:
            return (1 << (adc_bits - 1)) - 1
        if self.kind is FaultKind.ADC_RAIL_LOW:
            return -(1 << (adc_bits - 1))
        return None

    def __str__(self) -> str:
        if self.kind is FaultKind.RESET:
            return f"reset of {self.cycles} cycle(s) before sample {self.k0}"
        extra = (f" at code {self.code}" if self.kind is FaultKind.ADC_STUCK else
                 f" of {self.amplitude:g}" if self.kind in INPUT_KINDS else "")
        return f"{self.kind.value}{extra} from sample {self.k0} for {self.n}"


def check_faults(faults, samples: int, adc_bits: int) -> tuple[Fault, ...]:
    """``faults`` as a tuple, checked against a run of ``samples`` samples.

    Raises
    ------
    DesignError
        If one is not a :class:`Fault`, starts or ends beyond the run, has a
        stuck code outside the ADC's range, or two rewrite the same ADC code
        or reset before the same sample (one line: which).
    """
    if isinstance(faults, Fault):
        faults = (faults,)
    try:
        faults = tuple(faults)
    except TypeError:
        raise DesignError(f"faults must be a tuple of Fault, not {faults!r}") from None
    lo, hi = -(1 << (adc_bits - 1)), (1 << (adc_bits - 1)) - 1
    adc_owner: dict[int, Fault] = {}
    resets: dict[int, Fault] = {}
    for f in faults:
        if not isinstance(f, Fault):
            raise DesignError(f"faults must be Fault objects, not {f!r}")
        if f.k0 >= samples:
            raise DesignError(f"fault {f} starts beyond the run's {samples} samples")
        if f.end > samples:
            raise DesignError(f"fault {f} ends beyond the run's {samples} samples")
        if f.kind is FaultKind.ADC_STUCK and not lo <= f.code <= hi:
            raise DesignError(f"fault {f}: the code must be an ADC code in [{lo}, {hi}]")
        if f.kind in ADC_KINDS:
            for k in range(f.k0, f.end):
                if k in adc_owner:
                    raise DesignError(f"faults {adc_owner[k]} and {f} both rewrite the ADC "
                                      f"code of sample {k}")
                adc_owner[k] = f
        if f.kind is FaultKind.RESET:
            if f.k0 in resets:
                raise DesignError(f"faults {resets[f.k0]} and {f} both reset before sample "
                                  f"{f.k0}")
            resets[f.k0] = f
    return faults


def apply_shocks(faults, f0: np.ndarray, f1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The acceleration ``(f0, f1)`` with every shock added (on axis 0); copies.

    A shock is a rectangle over whole periods: ``amplitude`` at the start and
    at the end of every period from ``k0`` to ``k0 + n - 1``. An over-range
    fault replaces the acceleration by its ``amplitude`` over the same
    periods (applied after the shocks).
    """
    f0, f1 = np.array(f0, dtype=float), np.array(f1, dtype=float)
    for f in faults:
        if f.kind is FaultKind.SHOCK:
            f0[f.k0:f.end, 0] += f.amplitude
            f1[f.k0:f.end, 0] += f.amplitude
    for f in faults:
        if f.kind is FaultKind.OVERRANGE:
            f0[f.k0:f.end, 0] = f.amplitude
            f1[f.k0:f.end, 0] = f.amplitude
    return f0, f1


def adc_overrides(faults, samples: int, adc_bits: int) -> tuple[np.ndarray, np.ndarray]:
    """``(mask, code)`` per sample: the ADC code replaced by ``code`` where ``mask``.

    ``faults`` are checked by :func:`check_faults`; the faults that are not on the
    ADC rewrite nothing.
    """
    mask = np.zeros(samples, dtype=bool)
    code = np.zeros(samples, dtype=np.int64)
    for f in check_faults(faults, samples, adc_bits):
        c = f.adc_code(adc_bits)
        if c is not None:
            mask[f.k0:f.end] = True
            code[f.k0:f.end] = c
    return mask, code
