"""The loop's delay budget, and the converter timing and widths it is counted from.

:func:`interfaces` turns ``cfg.hdl`` into the converters' and the telemetry's
timing in clock cycles (:class:`Interfaces`), :func:`check_widths` refuses
converter widths the parts cannot carry, :func:`delay_budget` and
:func:`check_delay` add up the delay (:class:`DelayBudget`), and
:func:`matched_hdl` gives ``cfg.hdl`` for another architecture with the
analog delay that fits it. No core is built here.

The loop delay the controller was designed for (``plant.delay_s``) is the
analog delay outside the digital pipeline (``hdl.analog_delay_s``: sensor
front end, DAC settling, coil driver) plus the pipeline's latency from the
ADC's CNV rising edge (the sampling instant) to the DAC's LDAC falling edge
(the output update): the AD4003 conversion and SPI read, the core, and the
AD5791 frame (:attr:`fbagen.hdl.top.Top.latency`). Every part of that is an
exact number of clock cycles. The design file states the physical quantity,
the identified total ``plant.delay_s``; without ``hdl.analog_delay_s`` the
analog part is derived from the exact latency of the architecture built
(``DelayBudget.derived``), so a longer pipeline (more registers for the
clock) or another architecture never sends the user back to the file. Given
both, they must add up within one clock cycle, or the design is refused with
the value to set. The core-only output uses the same budget: the core is the
middle of that pipeline.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from ..config import Architecture, CoefficientMode, DesignConfig, HdlConfig
from ..errors import DesignError
from .choose import resolve_architecture
from .parts import AD4003, AD5791, AdcTiming, DacTiming
from .schedule import Schedule, schedule
from .spi_adc import read_cycles
from .spi_dac import write_cycles

__all__ = ["DelayBudget", "Interfaces", "interfaces", "check_widths", "delay_budget",
           "check_delay", "matched_hdl"]


@dataclass(frozen=True)
class Interfaces:
    """The converter and telemetry timing of ``cfg.hdl``, in clock cycles.

    Attributes
    ----------
    period : int
        Cycles per sample.
    adc, dac : AdcTiming, DacTiming
    telemetry_divisor : int
        Cycles per UART bit.
    adc_cycles : int
        From the CNV rising edge to the ADC reader's ``valid`` (conversion and read).
    dac_cycles : int
        From the core's ``dac_valid`` to the LDAC falling edge (the AD5791 frame).
    """

    period: int
    adc: AdcTiming
    dac: DacTiming
    telemetry_divisor: int
    adc_cycles: int
    dac_cycles: int


def interfaces(cfg: DesignConfig) -> Interfaces:
    """The SPI and UART timing of ``cfg.hdl`` from the datasheets (AD4003, AD5791).

    Raises
    ------
    DesignError
        If an SPI clock is above what the part accepts (the key and the limit named), or
        ``dac.bits`` does not fit the AD5791's frame (:func:`check_widths`).
    """
    check_widths(cfg, top=False)
    hdl = cfg.hdl
    try:
        adc = AdcTiming.for_clock(AD4003(), hdl.clock_hz, hdl.adc_sck_hz)
    except ValueError as exc:
        raise DesignError(f"hdl.adc_sck_hz: {exc}") from None
    try:
        dac = DacTiming.for_clock(AD5791(), hdl.clock_hz, hdl.dac_sclk_hz)
    except ValueError as exc:
        raise DesignError(f"hdl.dac_sclk_hz: {exc}") from None
    return Interfaces(round(hdl.clock_hz / cfg.rate_hz), adc, dac,
                      round(hdl.clock_hz / hdl.telemetry_baud),
                      read_cycles(adc, cfg.adc.bits), write_cycles(dac, cfg.dac.bits))


def check_widths(cfg: DesignConfig, *, top: bool = True) -> None:
    """Refuse converter widths that the parts of the pipeline cannot carry.

    With ``top = False`` (the core alone, integrated with the user's own
    converters) only ``dac.bits`` is checked: the delay budget counts the
    AD5791's frame, which carries at most 20 bits; any ``adc.bits`` is a core's
    input width (the budget counts an AD4003 read of that many bits).

    ``adc.bits`` must be the AD4003's 18: the part always converts and shifts
    out 18 bits, and the read, the delay budget and the ADC noise model are
    that part's. ``dac.bits`` may be at most the AD5791's 20: a narrower code
    is left-justified in the DAC register (the same full scale, one LSB is
    ``2 ** (20 - dac.bits)`` part LSBs, :class:`~fbagen.hdl.spi_dac.SpiDacWriter`).

    Raises
    ------
    DesignError
        Naming the key, the part and the allowed width.
    """
    adc, dac = AD4003(), AD5791()
    if top and cfg.adc.bits != adc.bits:
        raise DesignError(f"adc.bits must be {adc.bits} for the {adc.name} that the top level "
                          f"reads, not {cfg.adc.bits}")
    if cfg.dac.bits > dac.bits:
        raise DesignError(f"dac.bits must be at most {dac.bits} for the {dac.name} that the top "
                          f"level drives, not {cfg.dac.bits}")


@dataclass(frozen=True)
class DelayBudget:
    """The loop delay split into its analog and digital parts (seconds).

    ``latency_cycles`` is the whole digital pipeline, CNV rising edge to LDAC
    falling edge: ``adc_cycles + core_cycles + dac_cycles``.
    """

    plant_delay_s: float
    analog_delay_s: float
    latency_cycles: int
    clock_hz: float
    cycles_per_sample: int
    core_cycles: int = 0
    adc_cycles: int = 0
    dac_cycles: int = 0
    #: ``hdl.analog_delay_s`` was not given: the analog delay is ``plant.delay_s``
    #: minus the digital latency.
    derived: bool = False

    @property
    def digital_delay_s(self) -> float:
        """The core's latency in seconds."""
        return self.latency_cycles / self.clock_hz

    @property
    def total_delay_s(self) -> float:
        """Analog plus digital: the delay the hardware loop really has."""
        return self.analog_delay_s + self.digital_delay_s

    @property
    def mismatch_cycles(self) -> float:
        """``(total - plant.delay_s) * clock_hz``."""
        return (self.total_delay_s - self.plant_delay_s) * self.clock_hz

    def as_json(self) -> dict[str, Any]:
        """The JSON form (the ``delay`` entry of the core's and the top's descriptions)."""
        return {"plant_delay_s": self.plant_delay_s, "analog_delay_s": self.analog_delay_s,
                "analog_derived": self.derived, "digital_delay_s": self.digital_delay_s,
                "total_delay_s": self.total_delay_s, "mismatch_cycles": self.mismatch_cycles}


def _ns(s: float) -> str:
    return f"{s * 1e9:.6g} ns"


def _parts(b: DelayBudget, arch: str) -> str:
    return (f"ADC {b.adc_cycles} + core {b.core_cycles} ({arch}) + DAC {b.dac_cycles} cycles "
            f"= {b.latency_cycles} cycles, {_ns(b.digital_delay_s)}")


def delay_budget(cfg: DesignConfig, core_cycles: int,
                 io: Interfaces | None = None) -> DelayBudget:
    """The budget of ``cfg`` for a core of the given latency (not checked).

    ``io`` is ``interfaces(cfg)``, computed when not given. Without
    ``hdl.analog_delay_s`` the analog delay is derived: ``plant.delay_s``
    minus the pipeline's latency.

    Raises
    ------
    DesignError
        If the pipeline's latency alone exceeds ``plant.delay_s`` (nothing is
        left for the analog delay), or an SPI clock is too fast for its part.
    """
    hdl: HdlConfig = cfg.hdl
    io = interfaces(cfg) if io is None else io
    total = io.adc_cycles + core_cycles + io.dac_cycles
    digital = total / hdl.clock_hz
    analog = hdl.analog_delay_s
    if analog is None:
        analog = cfg.delay_s - digital
        if analog < 0:
            raise DesignError(
                f"plant.delay_s = {cfg.delay_s:g} s must be at least the pipeline's latency "
                f"(CNV to LDAC: {total} cycles, {_ns(digital)} at hdl.clock_hz = "
                f"{hdl.clock_hz:g}), not less: raise plant.delay_s or hdl.clock_hz")
    return DelayBudget(cfg.delay_s, analog, total, hdl.clock_hz, io.period,
                       core_cycles, io.adc_cycles, io.dac_cycles, hdl.analog_delay_s is None)


def check_delay(cfg: DesignConfig, sch: Schedule, io: Interfaces | None = None) -> DelayBudget:
    """Check that analog + digital delay is ``plant.delay_s`` and the pipeline keeps up.

    Parameters
    ----------
    sch : Schedule
        The core's schedule (:attr:`ControllerCore.schedule`).
    io : Interfaces, optional
        ``interfaces(cfg)``, computed when not given.

    Raises
    ------
    DesignError
        If ``hdl.analog_delay_s`` plus the pipeline's latency misses
        ``plant.delay_s`` by more than one clock cycle, or the ADC read and the
        core need more cycles per sample than ``hdl.clock_hz / sampling.rate_hz``.
    """
    b = delay_budget(cfg, sch.latency, io)
    serial = sch.architecture is Architecture.SERIAL
    arch = sch.architecture.value + (f", {sch.lanes} lane{'s' if sch.lanes > 1 else ''}"
                                     if serial else "")
    if not abs(b.mismatch_cycles) <= 1 + 1e-6:
        raise DesignError(
            f"plant.delay_s = {b.plant_delay_s:g} s must equal hdl.analog_delay_s + the "
            f"pipeline's latency within one clock cycle ({_ns(1 / b.clock_hz)} at "
            f"hdl.clock_hz = {b.clock_hz:g}), not {b.analog_delay_s:g} s + {_parts(b, arch)} "
            f"= {b.total_delay_s:.12g} s, {b.mismatch_cycles:+.6g} cycles off; set "
            f"hdl.analog_delay_s = {b.plant_delay_s - b.digital_delay_s:.12g}")
    need = b.adc_cycles + 1 + sch.interval
    if b.cycles_per_sample < need:
        raise DesignError(
            f"hdl.clock_hz = {b.clock_hz:g} gives {b.cycles_per_sample} cycles per sample at "
            f"sampling.rate_hz = {cfg.rate_hz:g}, fewer than the {need} the ADC read and the "
            f"{arch} core need (raise hdl.clock_hz or hdl.adc_sck_hz"
            f"{' or hdl.lanes' if serial else ''})")
    return b


def matched_hdl(cfg: DesignConfig, datapath, *, architecture: Architecture | None = None,
                lanes: int | None = None, io: Interfaces | None = None,
                sch: Schedule | None = None) -> HdlConfig:
    """``cfg.hdl`` with another architecture or lane count, and the analog delay that fits.

    ``hdl.analog_delay_s`` becomes ``plant.delay_s - latency / hdl.clock_hz``
    for the new pipeline, so its delay budget adds up exactly (for example to
    compare architectures on one design file). ``io`` is ``interfaces(cfg)``
    (computed when not given): the converters' timing does not depend on the
    core's architecture. ``sch`` is the new core's schedule (of ``datapath``,
    ``cfg.hdl.coefficients``), made here when not given.
    """
    io = interfaces(cfg) if io is None else io
    arch = cfg.hdl.architecture if architecture is None else architecture
    n = cfg.hdl.lanes if lanes is None else lanes
    if arch is Architecture.AUTO:
        arch, n = resolve_architecture(replace(cfg.hdl, architecture=arch), datapath)
    if sch is None:
        sch = schedule(datapath, arch, n if arch is Architecture.SERIAL else 1,
                       runtime=cfg.hdl.coefficients is CoefficientMode.RUNTIME)
    elif (sch.architecture, sch.lanes) != (arch, n if arch is Architecture.SERIAL else 1):
        raise ValueError(f"sch must be the schedule of the {arch.value} core with {n} lane(s), "
                         f"not of the {sch.architecture.value} core with {sch.lanes}")
    core = sch.latency
    latency = io.adc_cycles + core + io.dac_cycles
    return replace(cfg.hdl, architecture=arch, lanes=n,
                   analog_delay_s=cfg.delay_s - latency / cfg.hdl.clock_hz)
