"""The runtime-coefficient top's export: its JSON's buses, the board files (uart_rx pin, AXI
tied off on a bare board), vivado_core.tcl wiring the AXI4-Lite interface in a block design."""

from pathlib import Path

import pytest

from fbagen.boards import load_board
from fbagen.errors import FbagenError
from fbagen.export.board import RUNTIME_PORTS, UART_RX, board_files, pin_table, board_platform
from fbagen.export.top import top_description, top_verilog
from fbagen.hdl.hardware import build_hardware

from tcl_support import needs_tclsh, run_tcl, vivado_returns

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def runtime_top(runtime_cfg, runtime_fd):
    """``(cfg, hardware, Verilog)`` of examples/runtime.toml's pipeline."""
    hw = build_hardware(runtime_cfg, runtime_fd)
    return runtime_cfg, hw, top_verilog(hw.top)


def test_the_json_says_runtime_and_lists_the_bus_ports(runtime_top):
    cfg, hw, _ = runtime_top
    d = top_description(cfg, hw.top, hw.budget)
    assert d["coefficients"] == "runtime"
    axi = d["buses"]["axi4_lite"]
    assert {p: v["direction"] for p, v in axi["ports"].items()} == \
        {p: v for p, v in RUNTIME_PORTS.items() if p.startswith("s_axi_")}
    assert (axi["ports"]["s_axi_awaddr"]["bits"], axi["ports"]["s_axi_wdata"]["bits"]) == (12, 32)
    uart = d["buses"]["uart_command"]
    assert (uart["port"], uart["baud"], uart["divisor"]) == ("uart_rx", 4e6, 25)


def test_board_files_wire_uart_rx_and_tie_the_axi_inputs(runtime_top, tmp_path):
    cfg, hw, text = runtime_top
    board = load_board("arty_a7_35")
    files = board_files(board, text, clock_hz=cfg.hdl.clock_hz, adc_timing=hw.top.adc.timing)
    wrapper = files["fbagen_board.v"]
    assert ".uart_rx(" in wrapper
    for port in ("s_axi_awvalid", "s_axi_wvalid", "s_axi_arvalid"):
        assert f".{port}(1'h0)" in wrapper
    rows = {r.port: r for r in pin_table(board, board_platform(board, runtime=True), True)}
    assert (rows["uart_rx"].fpga_pin, rows["uart_rx"].direction) == ("A9", "in")  # uart_txd_in
    xdc = files["fbagen_board.xdc"]
    assert f"set_false_path -from [get_ports {UART_RX}_0__io]" in xdc
    assert "A9" in xdc
    assert "fbagen_top.v" in files["vivado_core.tcl"]      # the top (its buses), not the core
    readme = files["README.md"]
    assert "`source vivado_core.tcl`: it adds `fbagen_top.v`" in readme
    assert "the AXI4-Lite slave `s_axi_*` is tied off here" in readme
    assert "| `uart_rx` | in | uart#0.rx | A9 |" in readme


@needs_tclsh
@pytest.mark.parametrize("bd", ["design_1", ""])
def test_vivado_core_adds_the_top_to_a_block_design(runtime_top, tmp_path, bd):
    cfg, hw, text = runtime_top
    board = load_board("arty_a7_35")
    files = board_files(board, text, core_module="fbagen_core", clock_hz=cfg.hdl.clock_hz,
                        adc_timing=hw.top.adc.timing)
    script = tmp_path / "vivado_core.tcl"
    script.write_text(files["vivado_core.tcl"])
    (tmp_path / "fbagen_top.v").write_text(text)
    returns = [("current_bd_design*", bd), ("create_bd_cell*", "/fbagen_top_0"),
               ("get_bd_pins*", "/fbagen_top_0/clk"), *vivado_returns(board.part.name)]
    run = run_tcl(script, returns=returns)
    assert run.finished, run.error
    added = [c.args[-1] for c in run.called("add_files")]
    assert [Path(a).name for a in added] == ["fbagen_top.v"]
    cells = run.called("create_bd_cell")
    if not bd:
        assert cells == []
        return
    assert cells[0].args[:4] == ("-type", "module", "-reference", "fbagen_top")
    props = [c.args[:2] for c in run.called("set_property")]
    assert ("CONFIG.ASSOCIATED_BUSIF", "s_axi") in props
    assert ("CONFIG.ASSOCIATED_RESET", "rst") in props
    assert ("CONFIG.POLARITY", "ACTIVE_HIGH") in props


def test_a_board_without_uart_rx_refuses_a_runtime_top(runtime_top, tmp_path):
    _, _, text = runtime_top
    src = (ROOT / "boards" / "arty_a7_35.toml").read_text()
    lines = [ln for ln in src.splitlines() if not ln.startswith("rx = ")
             and "the command channel of" not in ln]
    path = tmp_path / "no_rx.toml"
    path.write_text("\n".join(lines) + "\n")
    board = load_board(path)
    assert board.uart_rx is None
    with pytest.raises(FbagenError) as e:
        board_files(board, text)
    assert str(e.value) == ("board 'no_rx' has no [uart] rx pin: a runtime-coefficient design "
                            "needs it for the command channel (add rx = [resource, number, "
                            "subsignal] to no_rx.toml)")
