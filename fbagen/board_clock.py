"""MMCME2 clock synthesis arithmetic: which ``hdl.clock_hz`` a board oscillator can make.

Plain data, no Amaranth (the board check runs before any HDL is built). A
7-series MMCME2 makes ``f_out = f_in * M / (D * O)``; :func:`mmcm_for` finds
integer ``M`` (CLKFBOUT_MULT_F), ``D`` (DIVCLK_DIVIDE) and ``O``
(CLKOUT0_DIVIDE_F) within :data:`MMCM_LIMITS`. The clock domain built from
them is :class:`fbagen.export.clocking.MmcmClockDomain`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

__all__ = ["MMCM_LIMITS", "MmcmLimits", "MmcmParams", "mmcm_for", "nearest_clocks"]


class MmcmLimits:
    """MMCME2 operating limits in Hz and the integer ranges fbagen searches.

    Defaults: Artix-7 -1 / -1L (DS181 v1.27, "MMCM Switching Characteristics":
    F_VCOMIN 600 MHz, F_VCOMAX 1200 MHz, F_PFDMIN 10 MHz, F_PFDMAX 450 MHz,
    F_OUTMIN 4.69 MHz; F_OUTMAX capped at the BUFGCTRL 464 MHz of -1) and UG472
    (CLKFBOUT_MULT_F 2-64, DIVCLK_DIVIDE 1-106, CLKOUT0_DIVIDE_F 1-128; integers only).
    """

    vco_min_hz: float = 600e6
    vco_max_hz: float = 1200e6
    pfd_min_hz: float = 10e6
    pfd_max_hz: float = 450e6
    out_min_hz: float = 4.69e6
    out_max_hz: float = 464e6
    mult: tuple[int, int] = (2, 64)
    divclk: tuple[int, int] = (1, 106)
    outdiv: tuple[int, int] = (1, 128)


MMCM_LIMITS = MmcmLimits()


@dataclass(frozen=True)
class MmcmParams:
    """One MMCME2 setting: ``f_out = f_in * mult / (divclk * outdiv)`` exactly."""

    f_in_hz: float
    mult: int        # CLKFBOUT_MULT_F
    divclk: int      # DIVCLK_DIVIDE
    outdiv: int      # CLKOUT0_DIVIDE_F

    @property
    def vco_hz(self) -> float:
        return self.f_in_hz * self.mult / self.divclk

    @property
    def pfd_hz(self) -> float:
        return self.f_in_hz / self.divclk

    @property
    def f_out_hz(self) -> float:
        return self.vco_hz / self.outdiv

    def check(self, limits: MmcmLimits = MMCM_LIMITS) -> None:
        """Raise ValueError naming the first MMCME2 limit this setting breaks."""
        for name, v, (lo, hi) in (("CLKFBOUT_MULT_F", self.mult, limits.mult),
                                  ("DIVCLK_DIVIDE", self.divclk, limits.divclk),
                                  ("CLKOUT0_DIVIDE_F", self.outdiv, limits.outdiv)):
            if not lo <= v <= hi:
                raise ValueError(f"MMCME2 {name} = {v} is outside {lo}-{hi}")
        for name, v, lo, hi in (("VCO", self.vco_hz, limits.vco_min_hz, limits.vco_max_hz),
                                ("PFD", self.pfd_hz, limits.pfd_min_hz, limits.pfd_max_hz),
                                ("output", self.f_out_hz, limits.out_min_hz,
                                 limits.out_max_hz)):
            if not lo <= v <= hi:
                raise ValueError(f"MMCME2 {name} frequency {v / 1e6:g} MHz is outside "
                                 f"{lo / 1e6:g}-{hi / 1e6:g} MHz")


def mmcm_for(f_in_hz: float, f_out_hz: float,
             limits: MmcmLimits = MMCM_LIMITS) -> MmcmParams | None:
    """Integer MMCME2 settings that make exactly ``f_out_hz`` from ``f_in_hz``, or None.

    Of the settings within ``limits``, the one with the smallest DIVCLK_DIVIDE
    (the highest phase-detector frequency), then the highest VCO (both give the
    least output jitter, as the Clocking Wizard prefers).
    """
    fin, fout = Fraction(f_in_hz), Fraction(f_out_hz)
    if not limits.out_min_hz <= f_out_hz <= limits.out_max_hz:
        return None
    best = None
    for d in range(limits.divclk[0], limits.divclk[1] + 1):
        pfd = fin / d
        if pfd < limits.pfd_min_hz:
            break
        if pfd > limits.pfd_max_hz:
            continue
        for m in range(limits.mult[0], limits.mult[1] + 1):
            vco = pfd * m
            if not limits.vco_min_hz <= vco <= limits.vco_max_hz:
                continue
            o = vco / fout
            if o.denominator != 1 or not limits.outdiv[0] <= o <= limits.outdiv[1]:
                continue
            key = (d, -vco)
            if best is None or key < best[0]:
                best = (key, MmcmParams(float(f_in_hz), m, d, int(o)))
    if best is None:
        return None
    best[1].check(limits)
    return best[1]


def nearest_clocks(f_in_hz: float, f_hz: float, step_hz: float = 1e6,
                   limits: MmcmLimits = MMCM_LIMITS) -> tuple[float | None, float | None]:
    """The nearest multiples of ``step_hz`` below and above ``f_hz`` that an MMCME2 makes
    from ``f_in_hz`` (None where there is none), for error messages."""
    below = above = None
    n = math.floor(f_hz / step_hz)
    k = n
    while k * step_hz >= limits.out_min_hz and below is None:
        if k * step_hz < f_hz and mmcm_for(f_in_hz, k * step_hz, limits) is not None:
            below = k * step_hz
        k -= 1
    k = n + 1
    while k * step_hz <= limits.out_max_hz and above is None:
        if mmcm_for(f_in_hz, k * step_hz, limits) is not None:
            above = k * step_hz
        k += 1
    return below, above
