"""``hdl.architecture = "auto"``: the lowest-latency core within half the part."""

import dataclasses

import pytest

from fbagen.flow.stages import ARCHITECTURES, architecture_stage
from fbagen.config import Architecture
from fbagen.errors import DesignError
from fbagen.fixed.cost import PART_CAPACITY, XC7_PRODUCT_NS
from fbagen.hdl.choose import (CANDIDATES, architecture_table, choose_architecture,
                               resolve_architecture)
from fbagen.hdl.hardware import build_hardware
from fbagen.hdl.pipeline import interfaces


def test_table_covers_every_core_and_the_choice_is_the_fastest_that_fits(hardware):
    _, fd = hardware
    rows = architecture_table(fd.datapath)
    assert [(r.architecture, r.lanes) for r in rows] == [
        (Architecture.PARALLEL, 1), (Architecture.SERIAL, 1), (Architecture.SERIAL, 2),
        (Architecture.SERIAL, 4), (Architecture.SERIAL, 8)]
    lut, _, dsp = PART_CAPACITY["xc7a35t"]
    for r in rows:
        assert r.fits == (r.cost.tiles <= dsp / 2 and r.cost.lut <= lut / 2)
    best = choose_architecture(fd.datapath)
    assert best.fits and best.latency == min(r.latency for r in rows if r.fits)
    # the parallel core (37 DSP48E1) takes more than 30 % of the 90: a serial core wins
    tight = choose_architecture(fd.datapath, margin=0.3)
    assert tight.architecture is Architecture.SERIAL and tight.cost.tiles <= 27


def test_nothing_fits_is_refused(hardware):
    _, fd = hardware
    with pytest.raises(DesignError, match=r'^hdl.architecture = "auto": no core fits 1% of the '
                                          r"xc7a35t \(90 DSP48E1, 20800 LUT\); the smallest, "
                                          r"serial with 1 lane\(s\), needs 2 DSP48E1 and \d+ LUT$"):
        choose_architecture(fd.datapath, margin=0.01)


def test_auto_is_resolved_where_the_hardware_is_built(hardware):
    cfg, fd = hardware
    hdl = dataclasses.replace(cfg.hdl, architecture=Architecture.AUTO)
    auto = dataclasses.replace(cfg, hdl=hdl)
    arch, lanes = resolve_architecture(auto.hdl, fd.datapath)
    best = choose_architecture(fd.datapath)
    assert (arch, lanes) == (best.architecture, best.lanes)
    hw = build_hardware(auto, fd, top=False)
    assert hw.core.architecture is best.architecture and hw.core.lanes == best.lanes
    assert hw.core.latency == best.latency


def test_auto_counts_timing(hardware):
    """Every core holds a product per stage: the model's path is the DSP48E1 cascade's."""
    _, fd = hardware
    rows = architecture_table(fd.datapath)
    assert all(r.stage_ns == pytest.approx(XC7_PRODUCT_NS) and r.meets_timing for r in rows)
    fast = architecture_table(fd.datapath, clock_hz=150e6)   # 3.33 ns < 4.22 ns: none
    assert not any(r.meets_timing or r.fits for r in fast)
    with pytest.raises(DesignError) as e:
        choose_architecture(fd.datapath, clock_hz=150e6)
    assert str(e.value) == (
        'hdl.architecture = "auto": no core meets hdl.clock_hz = 1.5e+08: the fastest, '
        "parallel with 1 lane(s), has a 4.22 ns logic path (xc7 model), more than 50% of "
        "the 6.67 ns period; lower hdl.clock_hz to at most 119 MHz")


@pytest.mark.parametrize("arch, lanes", [(Architecture.AUTO, 1), (Architecture.SERIAL, 8)])
def test_the_build_lists_every_core_auto_chooses_from(hardware, arch, lanes):
    """Issue 28: ``fbagen quantize``'s table and the build's resource table list the same
    cores (one list, :data:`CANDIDATES`), and the build marks the one the design builds
    (``"auto"``'s choice, or an 8-lane serial core) as configured."""
    cfg, fd = hardware
    cfg = dataclasses.replace(cfg, hdl=dataclasses.replace(cfg.hdl, architecture=arch,
                                                           lanes=lanes))
    quantize = [(r.architecture.value, r.lanes) for r in architecture_table(fd.datapath)]
    jobs = architecture_stage(cfg, fd, interfaces(cfg), "xc7a35t", False, None)
    build = [(r.architecture, r.lanes) for r in jobs.rows]
    assert build == quantize == list(ARCHITECTURES) == [(a.value, n) for a, n in CANDIDATES]
    assert ("serial", 8) in build
    want = resolve_architecture(cfg.hdl, fd.datapath)
    assert [(r.architecture, r.lanes) for r in jobs.rows if r.configured] == \
        [(want[0].value, want[1])]
