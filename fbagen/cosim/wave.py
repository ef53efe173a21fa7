"""Waveforms of a co-simulation: ``fbagen cosim ... --wave FILE.vcd|FILE.fst``.

Every backend dumps the whole run in its simulator's own format: Amaranth's
simulator writes VCD (``Simulator.write_vcd``), Verilator traces with
``--trace`` (VCD) or ``--trace-fst``, Icarus with ``$dumpfile``/``$dumpvars``
(``vvp -fst`` for FST). The signal names are the emitted Verilog's (Verilator
and Icarus simulate that very text; Amaranth names its signals as the Verilog
does: ``adc_data``, ``dac_data``, ...).

A VCD is then cut to a window of samples (:func:`trim_vcd`): by default the
:data:`DEFAULT_WINDOW` samples around the first mismatch (the first ones when
there is none), or the whole run (``--wave-window all``). A sample starts at a
rising edge of its marker signal (``adc_valid`` for the core, ``adc_cnv`` at the
pins). An FST is written whole (it is compressed; no window is cut from it).
"""

from __future__ import annotations

import enum
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

from ..errors import FbagenError

__all__ = ["WaveFormat", "WaveRequest", "DEFAULT_WINDOW", "ALL", "wave_request",
           "sample_window", "trim_vcd", "finish_wave", "CORE_MARKER", "TOP_MARKER",
           "IcarusDump", "icarus_dump", "vcd_signals", "vcd_rises"]

#: Samples of the default window.
DEFAULT_WINDOW = 20
#: ``--wave-window all``: the whole run.
ALL = "all"
CORE_MARKER = "adc_valid"
TOP_MARKER = "adc_cnv"


class WaveFormat(enum.Enum):
    """The waveform file's format, from its suffix."""

    VCD = "vcd"
    FST = "fst"


@dataclass(frozen=True)
class WaveRequest:
    """Where to write the waveform, and the window (``None``: the whole run)."""

    path: Path
    window: int | None = DEFAULT_WINDOW

    @property
    def format(self) -> WaveFormat:
        return WaveFormat(self.path.suffix.lower().lstrip("."))


def wave_request(path: str, window: str | int | None = None) -> WaveRequest:
    """The request of ``--wave PATH [--wave-window N|all]``.

    Raises
    ------
    FbagenError
        If the path does not end in ``.vcd`` or ``.fst``, or the window is not a
        positive integer or ``all``.
    """
    p = Path(path)
    if p.suffix.lower() not in (".vcd", ".fst"):
        raise FbagenError(f"--wave must be a path ending in .vcd or .fst, not {path!r}")
    if window is None:
        return WaveRequest(p, DEFAULT_WINDOW)
    if str(window).strip().lower() == ALL:
        return WaveRequest(p, None)
    try:
        n = int(str(window))
    except ValueError:
        n = 0
    if n < 1:
        raise FbagenError(f"--wave-window must be a positive integer or \"all\", not "
                          f"{window!r}")
    return WaveRequest(p, n)


def sample_window(first_mismatch: int | None, samples: int,
                  window: int | None) -> tuple[int, int]:
    """``(first, end)`` samples of the window: ``window`` samples centred on the first
    mismatch (its half before it), the first ``window`` without one, or all."""
    if window is None or window >= samples:
        return 0, samples
    if first_mismatch is None:
        return 0, window
    lo = max(0, min(first_mismatch - window // 2, samples - window))
    return lo, lo + window


_VAR = re.compile(r"\$var\s+\S+\s+\d+\s+(\S+)\s+(\S+)")


def vcd_signals(lines: list[str]) -> tuple[int, dict[str, list[str]]]:
    """The line after ``$enddefinitions`` and the ids of each reference name."""
    ids: dict[str, list[str]] = {}
    for i, ln in enumerate(lines):
        for m in _VAR.finditer(ln):
            ids.setdefault(m.group(2), []).append(m.group(1))
        if "$enddefinitions" in ln:
            return i + 1, ids
    raise ValueError("not a VCD file: no $enddefinitions")


def _change(ln: str) -> tuple[str, str] | None:
    """``(id, value line)`` of a value change line, or None."""
    s = ln.strip()
    if not s or s[0] in "#$":
        return None
    if s[0] in "bBrR":
        parts = s.split()
        return (parts[1], s) if len(parts) == 2 else None
    return s[1:], s


def vcd_rises(lines: list[str], start: int, ids: set[str]) -> list[int]:
    """Times at which any of ``ids`` changes to 1 (its first rise per time)."""
    t, out, last = 0, [], {}
    for ln in lines[start:]:
        if ln.startswith("#"):
            t = int(ln[1:].split()[0])
            continue
        ch = _change(ln)
        if ch is None or ch[0] not in ids:
            continue
        v = ch[1][0] if ch[1][0] not in "bB" else ch[1].split()[0][-1]
        if v == "1" and last.get(ch[0]) != "1" and (not out or out[-1] != t):
            out.append(t)
        last[ch[0]] = v
    return out


def trim_vcd(src: Path, dst: Path, marker: str, first: int, end: int) -> tuple[int, int]:
    """Write to ``dst`` the part of VCD ``src`` from sample ``first`` to before ``end``.

    A sample starts at a rising edge of the signal named ``marker``; the cut
    starts with a ``$dumpvars`` of every signal's value at the start of sample
    ``first`` and ends just before sample ``end`` starts. Returns the ``(start,
    stop)`` times cut (in the file's timescale).

    Raises
    ------
    ValueError
        If ``src`` is not a VCD or has no signal ``marker``.
    """
    lines = Path(src).read_text().splitlines()
    body, ids = vcd_signals(lines)
    if marker not in ids:
        raise ValueError(f"the waveform has no signal {marker!r}")
    rises = vcd_rises(lines, body, set(ids[marker]))
    t0 = rises[first] if first < len(rises) else 0
    t1 = rises[end] if end < len(rises) else None
    out = lines[:body]
    state: dict[str, str] = {}
    t, started = 0, False
    for ln in lines[body:]:
        if ln.startswith("#"):
            t = int(ln[1:].split()[0])
            if t1 is not None and t >= t1:
                if not started:
                    out += [f"#{t0}", "$dumpvars", *state.values(), "$end"]
                    started = True
                out.append(f"#{t1}")          # the window ends where the next sample starts
                break
            if not started and t > t0:
                out += [f"#{t0}", "$dumpvars", *state.values(), "$end"]
                started = True
            if started:
                out.append(ln)
            continue
        ch = _change(ln)
        if ch is None:
            if started and not ln.strip().startswith(("$dumpvars", "$end")):
                out.append(ln)
            continue
        if started:
            out.append(ln)
        else:
            state[ch[0]] = ch[1]
    if not started:
        out += [f"#{t0}", "$dumpvars", *state.values(), "$end"]
    Path(dst).write_text("\n".join(out) + "\n")
    return t0, t if t1 is None else t1


def finish_wave(raw: Path, req: WaveRequest, marker: str, first_mismatch: int | None,
                samples: int) -> Path:
    """Move the backend's whole-run dump ``raw`` to ``req.path``, cut to the window (VCD)."""
    req.path.parent.mkdir(parents=True, exist_ok=True)
    first, end = sample_window(first_mismatch, samples, req.window)
    if req.format is WaveFormat.VCD and (first, end) != (0, samples):
        trim_vcd(raw, req.path, marker, first, end)
    else:
        shutil.copyfile(raw, req.path)
    return req.path


#: The module (and file) that dumps an Icarus testbench's waveform.
ICARUS_DUMP = "fbagen_wave"


@dataclass(frozen=True)
class IcarusDump:
    """What an Icarus run needs to dump its waveform: an extra root module, vvp's options."""

    files: dict
    vvp_args: tuple[str, ...]
    target: Path | None
    dump_name: str | None

    def collect(self, directory: Path) -> None:
        """Move the dump out of the build ``directory`` to the target (if there is one)."""
        if self.target is not None and (directory / self.dump_name).is_file():
            shutil.move(str(directory / self.dump_name), str(self.target))


def icarus_dump(tb_module: str, wave) -> IcarusDump:
    """The dump of testbench ``tb_module`` for ``wave`` (``(path, format)`` or None):
    ``$dumpfile``/``$dumpvars(0, tb_module)`` in a module of its own, ``vvp -fst`` for FST."""
    if wave is None:
        return IcarusDump({}, (), None, None)
    path, fmt = wave
    name = f"wave.{fmt.value}"
    text = (f"// fbagen: the waveform of {tb_module} (fbagen cosim --wave)\n"
            f"module {ICARUS_DUMP};\n    initial begin\n        $dumpfile(\"{name}\");\n"
            f"        $dumpvars(0, {tb_module});\n    end\nendmodule\n")
    return IcarusDump({f"{ICARUS_DUMP}.v": text}, ("-fst",) if fmt is WaveFormat.FST else (),
                      Path(path), name)
