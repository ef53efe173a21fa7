"""``hdl.architecture = "auto"``: the lowest-latency core that fits the part and meets the clock.

Every architecture and lane count (parallel; serial with 1, 2, 4, ... lanes) is
scheduled (its latency is exact) and costed with :mod:`fbagen.fixed.cost`
(its DSP48E1 count is the one Yosys reports; LUT and FF are the model's). A
candidate fits when it needs at most ``margin`` (default half) of the part's
DSP48E1 and LUT, and its modelled longest register-to-register path
(:func:`~fbagen.fixed.cost.stage_ns`, xc7 logic only) is within
:data:`~fbagen.fixed.cost.XC7_LOGIC_SHARE` of the clock period; the fitting
one with the lowest latency wins, ties to fewer DSP48E1, then LUT. The
choice is made once, where the :class:`~fbagen.hdl.hardware.Hardware` is built.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..config import Architecture, HdlConfig
from ..errors import DesignError
from ..fixed.cost import (PART_CAPACITY, XC7_LOGIC_SHARE, Cost, parallel_cost, serial_cost,
                          stage_ns)
from ..fixed.datapath import Datapath
from .schedule import schedule

__all__ = ["AUTO_PART", "AUTO_MARGIN", "SERIAL_LANES", "CANDIDATES", "ArchitectureRow",
           "architecture_table",
           "choose_architecture", "resolve_architecture", "pareto"]

#: The part ``"auto"`` sizes for (the Arty A7-35T's, fbagen's default board).
AUTO_PART = "xc7a35t"
#: The share of the part's DSP48E1 and LUT a chosen core may take.
AUTO_MARGIN = 0.5
#: Serial lane counts tried.
SERIAL_LANES = (1, 2, 4, 8)
#: Every core ``"auto"`` chooses from, in table order: the one list of architectures
#: (``fbagen quantize``'s table and ``fbagen build``'s resource table both list these).
CANDIDATES: tuple[tuple[Architecture, int], ...] = (
    ((Architecture.PARALLEL, 1),) + tuple((Architecture.SERIAL, n) for n in SERIAL_LANES))
#: The clock ``"auto"`` checks timing at when none is given (the shipped boards').
AUTO_CLOCK_HZ = 100e6


@dataclass(frozen=True)
class ArchitectureRow:
    """One candidate core: its latency, modelled cost and path, and whether it fits.

    ``fits``: within the part's margin and the clock's logic share
    (``meets_timing``: :attr:`stage_ns` at most :data:`XC7_LOGIC_SHARE` of the period).
    """

    architecture: Architecture
    lanes: int
    latency: int
    interval: int
    cost: Cost
    fits: bool
    stage_ns: float = 0.0
    meets_timing: bool = True


def architecture_table(dp: Datapath, part: str = AUTO_PART, margin: float = AUTO_MARGIN,
                       clock_hz: float = AUTO_CLOCK_HZ) -> list[ArchitectureRow]:
    """Every candidate of ``dp`` with latency, cost, path and fit (``part``, ``margin``,
    ``clock_hz``)."""
    lut_cap, _, dsp_cap = PART_CAPACITY[part]
    rows = []
    for arch, lanes in CANDIDATES:
        sch = schedule(dp, arch, lanes)
        serial = arch is Architecture.SERIAL
        c = serial_cost(dp, lanes) if serial else parallel_cost(dp)
        path = stage_ns(dp, serial, lanes)
        timed = path <= XC7_LOGIC_SHARE * 1e9 / clock_hz
        fits = c.tiles <= margin * dsp_cap and c.lut <= margin * lut_cap and timed
        rows.append(ArchitectureRow(arch, lanes, sch.latency, sch.interval, c, fits, path,
                                    timed))
    return rows


def choose_architecture(dp: Datapath, part: str = AUTO_PART, margin: float = AUTO_MARGIN,
                        clock_hz: float = AUTO_CLOCK_HZ) -> ArchitectureRow:
    """The fitting candidate with the lowest latency (ties: fewer DSP48E1, then LUT).

    Raises
    ------
    DesignError
        If no candidate fits the part, or none meets the clock.
    """
    rows = architecture_table(dp, part, margin, clock_hz)
    fit = [r for r in rows if r.fits]
    if not fit and not any(r.meets_timing for r in rows):
        best = min(rows, key=lambda r: r.stage_ns)
        raise DesignError(
            f'hdl.architecture = "auto": no core meets hdl.clock_hz = {clock_hz:g}: the '
            f"fastest, {best.architecture.value} with {best.lanes} lane(s), has a "
            f"{best.stage_ns:.2f} ns logic path (xc7 model), more than "
            f"{XC7_LOGIC_SHARE:.0%} of the {1e9 / clock_hz:.3g} ns period; lower "
            f"hdl.clock_hz to at most {XC7_LOGIC_SHARE * 1e3 / best.stage_ns:.0f} MHz")
    if not fit:
        small = min(rows, key=lambda r: (r.cost.tiles, r.cost.lut))
        raise DesignError(
            f'hdl.architecture = "auto": no core fits {margin:.0%} of the {part} '
            f"({PART_CAPACITY[part][2]} DSP48E1, {PART_CAPACITY[part][0]} LUT); the smallest, "
            f"{small.architecture.value} with {small.lanes} lane(s), needs "
            f"{small.cost.tiles} DSP48E1 and {small.cost.lut} LUT")
    return min(fit, key=lambda r: (r.latency, r.cost.tiles, r.cost.lut))


def resolve_architecture(hdl: HdlConfig, dp: Datapath) -> tuple[Architecture, int]:
    """``(architecture, lanes)`` of ``hdl``, with ``"auto"`` chosen for ``dp``."""
    if hdl.architecture is Architecture.AUTO:
        row = choose_architecture(dp, clock_hz=hdl.clock_hz)
        return row.architecture, row.lanes
    return hdl.architecture, (hdl.lanes if hdl.architecture is Architecture.SERIAL else 1)


def pareto(rows: list[ArchitectureRow]) -> list[bool]:
    """Whether each row is Pareto-optimal in (latency, DSP48E1, LUT, FF): none is as good
    in all four and better in one."""
    def key(r):
        return (r.latency, r.cost.tiles, r.cost.lut, r.cost.ff)
    return [not any(all(a <= b for a, b in zip(key(o), key(r))) and key(o) != key(r)
                    for o in rows) for r in rows]
