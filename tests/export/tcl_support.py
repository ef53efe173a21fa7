"""Run a generated Vivado TCL (or XDC) script in ``tclsh`` against recording fake commands.

The prelude defines a proc for every Vivado command fbagen's scripts may call;
each records its name and arguments to a log and returns a canned value. The
``unknown`` proc fails with the command's name, so a typo or a command the
recorder does not know stops the run. :func:`run_tcl` returns the calls in
order and whether the script ran to its end.

Canned values: ``returns`` is an ordered list of ``(glob pattern, value)``;
the first pattern that matches ``"name arg1 arg2 ..."`` gives the value
(default ``""``). :func:`vivado_returns` gives values that make the scripts
take their normal path (an open project with ``part``, one cell, a positive
slack).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

import pytest

__all__ = ["VIVADO_COMMANDS", "Call", "TclRun", "run_tcl", "vivado_returns", "needs_tclsh"]

needs_tclsh = pytest.mark.skipif(
    shutil.which("tclsh") is None and not os.environ.get("CI"),
    reason="tclsh is not installed (apt-get install tcl)")

#: The Vivado commands the recorder knows (``get_pin``: Amaranth's template spells it so).
VIVADO_COMMANDS: tuple[str, ...] = (
    "create_project", "open_project", "current_project", "get_projects", "current_design",
    "read_verilog", "read_vhdl", "read_xdc", "add_files", "update_compile_order",
    "get_files", "get_filesets",
    "synth_design", "opt_design", "place_design", "route_design", "phys_opt_design",
    "write_bitstream", "write_checkpoint", "write_cfgmem",
    "report_utilization", "report_timing_summary", "report_io", "report_control_sets",
    "report_clock_utilization", "report_route_status", "report_drc", "report_methodology",
    "report_power",
    "set_property", "get_property", "set_false_path", "set_max_delay", "create_clock",
    "get_cells", "get_pins", "get_pin", "get_nets", "get_ports", "get_clocks", "get_iobanks",
    "get_timing_paths", "all_fanin", "send_msg_id", "quit",
    "set_input_delay", "set_output_delay", "set_multicycle_path", "create_generated_clock",
    "open_hw_manager", "connect_hw_server", "open_hw_target", "get_hw_devices",
    "current_hw_device", "refresh_hw_device", "program_hw_devices", "close_hw_target",
    "disconnect_hw_server", "close_hw_manager",
    "current_bd_design", "create_bd_cell", "get_bd_pins",
)

_PRELUDE = r"""
set ::fbagen_log [open $::env(FBAGEN_TCL_LOG) w]
fconfigure $::fbagen_log -encoding utf-8
proc ::fbagen_enc {s} { string map [list \\ \\\\ \n \\n \t \\t] $s }
proc ::fbagen_record {name argv} {
    set fields [list [::fbagen_enc $name]]
    foreach a $argv { lappend fields [::fbagen_enc $a] }
    puts $::fbagen_log [join $fields \t]
    flush $::fbagen_log
}
proc ::fbagen_return {name argv} {
    set call [join [concat [list $name] $argv] " "]
    foreach {pattern value} $::fbagen_returns {
        if {[string match $pattern $call]} { return $value }
    }
    return ""
}
set ::fbagen_returns [list]
"""

_DRIVER = r"""
foreach cmd $::fbagen_commands {
    proc ::$cmd {args} [format {::fbagen_record %s $args; return [::fbagen_return %s $args]} \
                        $cmd $cmd]
}
proc ::unknown {args} {
    ::fbagen_record __unknown__ $args
    error "not a Vivado command the recorder knows: [lindex $args 0]"
}
cd $::env(FBAGEN_TCL_CWD)
if {[catch {source $::env(FBAGEN_TCL_SCRIPT)} msg]} {
    ::fbagen_record __error__ [list $msg]
    puts stderr $msg
    exit 1
}
::fbagen_record __end__ {}
exit 0
"""


@dataclass(frozen=True)
class Call:
    """One recorded command."""

    name: str
    args: tuple[str, ...]

    def option(self, flag: str) -> str | None:
        """The value after ``flag`` (``-part``), or None."""
        a = self.args
        return a[a.index(flag) + 1] if flag in a[:-1] else None


@dataclass(frozen=True)
class TclRun:
    """The outcome of one recorded run."""

    returncode: int
    calls: tuple[Call, ...]
    stdout: str
    stderr: str

    @property
    def finished(self) -> bool:
        """The script ran to its end without an error."""
        return self.returncode == 0 and bool(self.calls) and self.calls[-1].name == "__end__"

    @property
    def error(self) -> str | None:
        """The message of the error that stopped the script."""
        errs = [c for c in self.calls if c.name == "__error__"]
        return errs[0].args[0] if errs else None

    def called(self, name: str) -> list[Call]:
        return [c for c in self.calls if c.name == name]

    def index(self, name: str) -> int:
        """Position of the first call of ``name``."""
        return next(i for i, c in enumerate(self.calls) if c.name == name)

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.calls]


def _brace(text: str) -> str:
    if any(ch in text for ch in "{}\\"):
        raise ValueError(f"recorder values may not contain braces or backslashes: {text!r}")
    return "{" + text + "}"


def _decode(field: str) -> str:
    out, i = [], 0
    while i < len(field):
        ch = field[i]
        if ch == "\\" and i + 1 < len(field):
            out.append({"n": "\n", "t": "\t", "\\": "\\"}[field[i + 1]])
            i += 2
        else:
            out.append(ch)
            i += 1
    return "".join(out)


def vivado_returns(part: str, *, slack: str = "0.500", xdc: str = "user.xdc",
                   projects: str = "fake_project") -> list[tuple[str, str]]:
    """Canned values for a normal run: an open project on ``part`` with ``xdc``."""
    return [
        ("get_projects *", projects),
        ("current_project*", "fake_project"),
        ("get_property PART *", part),
        ("get_property SLACK *", slack),
        ("get_filesets constrs_1", "constrs_1"),
        ("get_filesets sources_1", "sources_1"),
        ("get_files -quiet -of_objects constrs_1 *", xdc),
        ("get_timing_paths *", "fake_path"),
        ("get_cells *", "fake_cell"),
        ("get_pins *", "fake_cell/PRE"),
        ("get_pin *", "fake_cell/D"),
        ("get_clocks *", "fake_clock"),
        ("all_fanin *", "fake_port"),
    ]


def run_tcl(script: Path, *, cwd: Path | None = None,
            returns: list[tuple[str, str]] = (), timeout: float = 60) -> TclRun:
    """Source ``script`` in tclsh with the recording prelude (working directory ``cwd``)."""
    script = Path(script).resolve()
    with tempfile.TemporaryDirectory(prefix="fbagen-tcl-") as d:
        log = Path(d) / "calls.log"
        lines = [_PRELUDE]
        for pattern, value in returns:
            lines.append(f"lappend ::fbagen_returns {_brace(pattern)} {_brace(value)}")
        lines.append("set ::fbagen_commands {" + " ".join(VIVADO_COMMANDS) + "}")
        lines.append(_DRIVER)
        driver = Path(d) / "driver.tcl"
        driver.write_text("\n".join(lines))
        env = {**os.environ, "FBAGEN_TCL_LOG": str(log), "FBAGEN_TCL_SCRIPT": str(script),
               "FBAGEN_TCL_CWD": str(Path(cwd or script.parent).resolve())}
        p = subprocess.run(["tclsh", str(driver)], capture_output=True, text=True, env=env,
                           timeout=timeout)
        text = log.read_text(encoding="utf-8") if log.exists() else ""
    calls = []
    for line in text.splitlines():
        fields = [_decode(f) for f in line.split("\t")]
        calls.append(Call(fields[0], tuple(fields[1:])))
    return TclRun(p.returncode, tuple(calls), p.stdout, p.stderr)
