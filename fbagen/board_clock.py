"""Clock synthesis arithmetic: which ``hdl.clock_hz`` a board oscillator can make.

Plain data, no Amaranth (the board check runs before any HDL is built). A
7-series MMCME2 makes ``f_out = f_in * M / (D * O)``; :func:`mmcm_for` finds
integer ``M`` (CLKFBOUT_MULT_F), ``D`` (DIVCLK_DIVIDE) and ``O``
(CLKOUT0_DIVIDE_F) within :data:`MMCM_LIMITS`. An ECP5 EHXPLLL with its
feedback from CLKOP makes ``f_out = f_in / CLKI_DIV * CLKFB_DIV`` with the VCO
at ``f_out * CLKOP_DIV``; :func:`pll_for` finds them within :data:`PLL_LIMITS`,
as Lattice's ``ecppll`` does. The clock domains built from them are
:class:`fbagen.export.clocking.MmcmClockDomain` and
:class:`fbagen.export.clocking.Ecp5PllClockDomain`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

__all__ = ["MMCM_LIMITS", "MmcmLimits", "MmcmParams", "mmcm_for", "nearest_clocks",
           "PLL_LIMITS", "PllLimits", "PllParams", "pll_for", "nearest_pll_clocks"]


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
    return _nearest(lambda f: mmcm_for(f_in_hz, f, limits) is not None, f_hz, step_hz,
                    limits.out_min_hz, limits.out_max_hz)


def _nearest(makes, f_hz: float, step_hz: float, lo_hz: float,
             hi_hz: float) -> tuple[float | None, float | None]:
    """The nearest multiples of ``step_hz`` below and above ``f_hz`` for which ``makes``."""
    below = above = None
    n = math.floor(f_hz / step_hz)
    k = n
    while k * step_hz >= lo_hz and below is None:
        if k * step_hz < f_hz and makes(k * step_hz):
            below = k * step_hz
        k -= 1
    k = n + 1
    while k * step_hz <= hi_hz and above is None:
        if makes(k * step_hz):
            above = k * step_hz
        k += 1
    return below, above


# -- ECP5 EHXPLLL ---------------------------------------------------------------------------

class PllLimits:
    """ECP5 EHXPLLL operating limits in Hz and its divider ranges.

    Lattice FPGA-DS-02012 (ECP5 and ECP5-5G data sheet), "sysCLOCK PLL Timing":
    f_IN 8-400 MHz, f_OUT 3.125-400 MHz, f_VCO 400-800 MHz, f_PFD 3.125-400 MHz;
    FPGA-TN-02200 (ECP5 sysCLOCK PLL/DLL design and usage guide): CLKI_DIV 1-128,
    CLKFB_DIV 1-80, CLKOP_DIV 1-128. The same numbers as Project Trellis's ``ecppll``.
    """

    in_min_hz: float = 8e6
    in_max_hz: float = 400e6
    vco_min_hz: float = 400e6
    vco_max_hz: float = 800e6
    pfd_min_hz: float = 3.125e6
    pfd_max_hz: float = 400e6
    out_min_hz: float = 3.125e6
    out_max_hz: float = 400e6
    clki_div: tuple[int, int] = (1, 128)
    clkfb_div: tuple[int, int] = (1, 80)
    clkop_div: tuple[int, int] = (1, 128)
    #: ``ecppll`` prefers, among exact settings, the VCO nearest this (mid-range).
    vco_preferred_hz: float = 600e6


PLL_LIMITS = PllLimits()


@dataclass(frozen=True)
class PllParams:
    """One EHXPLLL setting, feedback from CLKOP: ``f_out = f_in / clki_div * clkfb_div``."""

    f_in_hz: float
    clki_div: int     # CLKI_DIV
    clkfb_div: int    # CLKFB_DIV
    clkop_div: int    # CLKOP_DIV

    @property
    def pfd_hz(self) -> float:
        return self.f_in_hz / self.clki_div

    @property
    def f_out_hz(self) -> float:
        return self.pfd_hz * self.clkfb_div

    @property
    def vco_hz(self) -> float:
        return self.f_out_hz * self.clkop_div

    def check(self, limits: PllLimits = PLL_LIMITS) -> None:
        """Raise ValueError naming the first EHXPLLL limit this setting breaks."""
        for name, v, (lo, hi) in (("CLKI_DIV", self.clki_div, limits.clki_div),
                                  ("CLKFB_DIV", self.clkfb_div, limits.clkfb_div),
                                  ("CLKOP_DIV", self.clkop_div, limits.clkop_div)):
            if not lo <= v <= hi:
                raise ValueError(f"EHXPLLL {name} = {v} is outside {lo}-{hi}")
        for name, v, lo, hi in (("input", self.f_in_hz, limits.in_min_hz, limits.in_max_hz),
                                ("VCO", self.vco_hz, limits.vco_min_hz, limits.vco_max_hz),
                                ("PFD", self.pfd_hz, limits.pfd_min_hz, limits.pfd_max_hz),
                                ("output", self.f_out_hz, limits.out_min_hz,
                                 limits.out_max_hz)):
            if not lo <= v <= hi:
                raise ValueError(f"EHXPLLL {name} frequency {v / 1e6:g} MHz is outside "
                                 f"{lo / 1e6:g}-{hi / 1e6:g} MHz")


def pll_for(f_in_hz: float, f_out_hz: float,
            limits: PllLimits = PLL_LIMITS) -> PllParams | None:
    """Integer EHXPLLL dividers that make exactly ``f_out_hz`` from ``f_in_hz``, or None.

    ``ecppll``'s choice among the exact settings: the VCO nearest 600 MHz, then the
    smallest CLKI_DIV, CLKFB_DIV and CLKOP_DIV, in that order (its search loops).
    """
    fin, fout = Fraction(f_in_hz), Fraction(f_out_hz)
    if not (limits.out_min_hz <= f_out_hz <= limits.out_max_hz
            and limits.in_min_hz <= f_in_hz <= limits.in_max_hz):
        return None
    best = None
    for ref in range(limits.clki_div[0], limits.clki_div[1] + 1):
        pfd = fin / ref
        if pfd < limits.pfd_min_hz:
            break
        fb = fout / pfd
        if pfd > limits.pfd_max_hz or fb.denominator != 1 \
                or not limits.clkfb_div[0] <= fb <= limits.clkfb_div[1]:
            continue
        for od in range(limits.clkop_div[0], limits.clkop_div[1] + 1):
            vco = fout * od
            if not limits.vco_min_hz <= vco <= limits.vco_max_hz:
                continue
            key = (abs(vco - Fraction(limits.vco_preferred_hz)), ref, int(fb), od)
            if best is None or key < best[0]:
                best = (key, PllParams(float(f_in_hz), ref, int(fb), od))
    if best is None:
        return None
    best[1].check(limits)
    return best[1]


def nearest_pll_clocks(f_in_hz: float, f_hz: float, step_hz: float = 1e6,
                       limits: PllLimits = PLL_LIMITS) -> tuple[float | None, float | None]:
    """The nearest multiples of ``step_hz`` below and above ``f_hz`` that an EHXPLLL makes
    from ``f_in_hz`` (None where there is none), for error messages."""
    return _nearest(lambda f: pll_for(f_in_hz, f, limits) is not None, f_hz, step_hz,
                    limits.out_min_hz, limits.out_max_hz)
