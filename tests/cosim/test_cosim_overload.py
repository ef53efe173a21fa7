"""The overload table's hardware spot check (fbagen.cosim.overload) and ``fbagen overload``'s
refusals. The table itself is tests/fixed/test_overload.py's."""

import numpy as np

from fbagen.cli.app import main
from fbagen.cosim.env import Replay
from fbagen.cosim.faults import FaultyEnvironment
from fbagen.cosim.front import Backend
from fbagen.cosim.overload import overload_table, spot_cases, spot_check
from fbagen.fixed.faults import Fault, adc_overrides
from fbagen.fixed.lock import LockCriterion
from fbagen.fixed.overload import Background, OverloadCase, run_cases


def _short(cfg, faults, samples, bg=Background.SINE):
    return OverloadCase("t", "t", bg, faults, samples, 0.0)


def test_the_hardware_spot_check_matches_the_table_run(hardware):
    cfg, fd = hardware
    case = _short(cfg, (Fault.rail(300, 2, high=False),), 420)
    runs = run_cases(cfg, fd, [case])
    calls = []
    (chk,) = spot_check(cfg, fd, [case], runs, backend=Backend.AMARANTH, after=100,
                        progress=lambda *c: calls.append(c))
    assert chk.bit_exact and chk.loop_equal and chk.samples == 402
    what = "co-simulation of 1 rows on amaranth"           # issue 28: counted on stderr
    assert calls == [(what, 0, 1), (what, 1, 1)]


def test_the_table_with_spot_checks_is_the_analysis_table_plus_them(hardware):
    """cosim.overload.overload_table(spot=...) adds the co-simulated rows to the analysis'
    table (the grid's three spot rows, here a glitch at rest, alone)."""
    cfg, fd = hardware
    case = OverloadCase("adc glitch", "ADC at +FS x2", Background.REST, (Fault.rail(300, 2),),
                        420)
    assert spot_cases([case]) == [case]
    crit = LockCriterion(window=100, factor=2.0, hold=50, floor=2 * cfg.dac.lsb)
    plain, _ = overload_table(cfg, fd, [case], criterion=crit)
    table, _ = overload_table(cfg, fd, [case], criterion=crit, spot=Backend.AMARANTH)
    assert plain.spot_checks == () and table.rows == plain.rows
    (chk,) = table.spot_checks
    assert chk.bit_exact and chk.loop_equal and chk.backend == "amaranth"
    assert table.as_json()["spot_checks"] == [chk.as_json()]


def test_the_adc_rewrites_are_the_faulty_environments(hardware):
    """adc_overrides (the analysis') == FaultyEnvironment.overrides (the co-simulation's)."""
    cfg, _ = hardware
    faults = (Fault.rail(3, 2), Fault.stuck(7, 3, -5), Fault.rail(12, 1, high=False),
              Fault.shock(1, 4, 2.0), Fault.drop(15), Fault.reset(16))
    want = FaultyEnvironment(Replay(np.zeros(20, dtype=np.int64)), faults,
                             cfg.adc.bits).overrides
    got = adc_overrides(faults, 20, cfg.adc.bits)
    for a, b in zip(got, want):
        np.testing.assert_array_equal(a, b)
        assert a.dtype == b.dtype


def test_the_cli_refuses_a_plot_that_is_not_png(capsys):
    assert main(["overload", "examples/hardware.toml", "--plot", "x.svg"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["fbagen: error: --plot must be a path ending in .png, not 'x.svg'"]
