"""The converters' interface checks, once: the table the Python, C++ and Verilog models run.

Plain data, no Amaranth. Each :class:`TimingCheck` is one datasheet time
between two pin edges: the check's ``key`` (what the models call it by), the
part, the datasheet ``symbol``, the ``limit`` (a field of the part in
:mod:`fbagen.hdl.parts`, ns), the edge it is measured ``since`` (the name of
the model's state variable holding that edge's cycle, the same in all three
languages: ``_rise`` in Python, ``m_rise`` in C++, ``adc_rise`` in Verilog)
and the message, where ``{}`` is the measured time. A violation reads::

    <part> <symbol> violated: <what with the measured ns>, needs >= <limit> ns

Each :class:`FormatCheck` is a frame-format or control-order rule (no time
limit): a message template with ``{name}`` fields, all integers.

The Python models (:mod:`fbagen.cosim.bfm`) look the checks up here; the C++
header (``hdl_templates/fbagen_bfm.h.j2``) and the Verilog testbench
(``hdl_templates/top_tb.v.j2``) are rendered from :func:`template_context`.
Adding a timing check is one row here plus one call where the state machine
sees the edge (``self._check(key, c)``, ``check(key, c)``, ``{{ check(key) }}``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from .parts import AD4003, AD5791, cycles

__all__ = ["TimingCheck", "FormatCheck", "TIMING_CHECKS", "FORMAT_CHECKS", "timing_check",
           "format_check", "template_context", "format_message"]


@dataclass(frozen=True)
class TimingCheck:
    """One datasheet time between two edges: measured ``since`` an edge, at least ``limit``."""

    key: str
    part: str
    symbol: str
    limit: str
    since: str
    what: str

    def message(self, got_ns: str, limit_ns: str) -> str:
        """The violation's text, the measured and the required ns as ``%g`` text."""
        return (f"{self.part} {self.symbol} violated: {self.what.format(got_ns + ' ns')}, "
                f"needs >= {limit_ns} ns")


@dataclass(frozen=True)
class FormatCheck:
    """A frame-format or control-order rule: ``text`` has ``{field}`` integer fields.

    A field that names a limit of the part (``{t11_sync_to_ldac_min_ns}``, ending
    in ``_ns``) is that limit's ns (``%g``), filled in when the message is made
    or rendered; the other fields are the model's integers.
    """

    key: str
    part: str
    text: str

    def constant(self, part) -> str:
        """``text`` with the part's limits filled in; the other fields stay."""
        return re.sub(r"{(\w+_ns)}", lambda m: _g(getattr(part, m.group(1))), self.text)

    def fields(self, part) -> tuple[str, ...]:
        """The integer fields of ``text``, in order."""
        return tuple(re.findall(r"{(\w+)}", self.constant(part)))


_A, _D = "AD4003", "AD5791"

#: Every timing check of the converter models.
TIMING_CHECKS: tuple[TimingCheck, ...] = (
    # AD4003, 3-wire CS mode without busy indicator
    TimingCheck("adc_cyc", _A, "tCYC", "t_cyc_min_ns", "rise",
                "CNV rising edge {} after the previous one"),
    TimingCheck("adc_quiet2", _A, "tQUIET2", "t_quiet2_min_ns", "sck_fall",
                "CNV rising edge {} after the last SCK falling edge"),
    TimingCheck("adc_cnvh", _A, "tCNVH", "t_cnvh_min_ns", "rise", "CNV high for {}"),
    TimingCheck("adc_conv", _A, "tCONV", "t_conv_max_ns", "rise",
                "CNV falling edge {} after the CNV rising edge"),
    TimingCheck("adc_conv_sck", _A, "tCONV", "t_conv_max_ns", "rise",
                "SCK edge {} after the CNV rising edge"),
    TimingCheck("adc_en", _A, "tEN", "t_en_max_ns", "fall",
                "first SCK rising edge {} after the CNV falling edge"),
    TimingCheck("adc_sckl", _A, "tSCKL", "t_sckl_min_ns", "sck_fall", "SCK low for {}"),
    TimingCheck("adc_dsdo", _A, "tDSDO", "t_dsdo_max_ns", "sck_fall",
                "SCK rising edge (SDO capture) {} after the SCK falling edge"),
    TimingCheck("adc_sck", _A, "tSCK", "t_sck_min_ns", "sck_rise", "SCK period of {}"),
    TimingCheck("adc_sckh", _A, "tSCKH", "t_sckh_min_ns", "sck_rise", "SCK high for {}"),
    # AD5791 write path
    TimingCheck("dac_t9", _D, "t9", "t9_data_hold_min_ns", "sclk_fall",
                "SDIN changed {} after the SCLK falling edge"),
    TimingCheck("dac_t6", _D, "t6", "t6_sync_high_min_ns", "sync_rise",
                "SYNC high for {} between frames"),
    TimingCheck("dac_t4", _D, "t4", "t4_sync_setup_min_ns", "sync_fall",
                "first SCLK falling edge {} after the SYNC falling edge"),
    TimingCheck("dac_t1", _D, "t1", "t1_sclk_cycle_min_ns", "sclk_fall", "SCLK cycle of {}"),
    TimingCheck("dac_t2", _D, "t2", "t2_sclk_high_min_ns", "sclk_rise", "SCLK high for {}"),
    TimingCheck("dac_t8", _D, "t8", "t8_data_setup_min_ns", "sdin_change",
                "SDIN stable {} before the SCLK falling edge"),
    TimingCheck("dac_t3", _D, "t3", "t3_sclk_low_min_ns", "sclk_fall", "SCLK low for {}"),
    TimingCheck("dac_t5", _D, "t5", "t5_sync_hold_min_ns", "sclk_fall",
                "SYNC rising edge {} after the last SCLK falling edge"),
    TimingCheck("dac_t11", _D, "t11", "t11_sync_to_ldac_min_ns", "sync_rise",
                "LDAC falling edge {} after the SYNC rising edge"),
    TimingCheck("dac_t10", _D, "t10", "t10_ldac_low_min_ns", "ldac_fall", "LDAC low for {}"),
)

#: Every frame-format and control-order rule of the converter models.
FORMAT_CHECKS: tuple[FormatCheck, ...] = (
    FormatCheck("adc_short_read", _A, "AD4003 frame violated: {pulses} SCK pulses read the "
                "conversion of cycle {rise}, needs {bits}"),
    FormatCheck("adc_long_read", _A, "AD4003 frame violated: SCK pulse {pulses} in the read of "
                "the conversion of cycle {rise}, needs {bits}"),
    FormatCheck("dac_long_frame", _D, "AD5791 frame violated: SCLK falling edge {falls} while "
                "SYNC was low, needs {frame_bits}"),
    FormatCheck("dac_short_frame", _D, "AD5791 frame violated: {falls} SCLK falling edges while "
                "SYNC was low, needs {frame_bits}"),
    FormatCheck("dac_clamped_write", _D, "AD5791 control violated: DAC register written in "
                "cycle {cycle} while OPGND/DACTRI clamp the output; write the control register "
                "first"),
    FormatCheck("dac_ldac_in_frame", _D, "AD5791 t11 violated: LDAC falling edge in cycle "
                "{cycle} while SYNC is low, needs >= {t11_sync_to_ldac_min_ns} ns after the SYNC rising "
                "edge"),
    FormatCheck("dac_clamped_ldac", _D, "AD5791 control violated: LDAC falling edge in cycle "
                "{cycle} while OPGND/DACTRI clamp the output"),
)

_BY_KEY = {c.key: c for c in TIMING_CHECKS}
_FORMAT_BY_KEY = {c.key: c for c in FORMAT_CHECKS}
if len(_BY_KEY) != len(TIMING_CHECKS) or len(_FORMAT_BY_KEY) != len(FORMAT_CHECKS):
    raise AssertionError("internal: duplicate check keys")


def timing_check(key: str) -> TimingCheck:
    """The timing check named ``key``."""
    return _BY_KEY[key]


def format_check(key: str) -> FormatCheck:
    """The format rule named ``key``."""
    return _FORMAT_BY_KEY[key]


def format_message(key: str, part, **values) -> str:
    """The text of format rule ``key`` for ``part`` with its fields filled in."""
    return format_check(key).constant(part).format(**values)


def _g(x: float) -> str:
    return f"{x:g}"


def _parts(adc: AD4003 | None, dac: AD5791 | None) -> dict:
    return {_A: adc or AD4003(), _D: dac or AD5791()}


def template_context(clock_hz: float, adc: AD4003 | None = None,
                     dac: AD5791 | None = None) -> dict:
    """What the C++ and Verilog templates render the checks from.

    ``checks``: per timing check ``key, part, symbol, since, what, limit`` (the
    part's field), ``ns`` (the limit as ``%g`` text), ``ns_value`` (float),
    ``cycles`` (:func:`~fbagen.hdl.parts.cycles` at ``clock_hz``) and
    ``param`` (a Verilog localparam name). ``limits``: the distinct limits
    ``{part: [{field, ns, ns_value, cycles, param}]}``. ``formats``: per
    format rule ``key, part, text, fields``, with ``printf`` (the text with
    ``%0d`` for each field) and ``cpp`` (a C++ string expression, each field a
    variable of that name).
    """
    parts = _parts(adc, dac)
    limits: dict = {_A: [], _D: []}
    seen: dict = {}
    for c in TIMING_CHECKS:
        if (c.part, c.limit) in seen:
            continue
        t = float(getattr(parts[c.part], c.limit))
        lim = {"field": c.limit, "ns": _g(t), "ns_value": t, "cycles": cycles(t, clock_hz),
               "param": f"{'ADC' if c.part == _A else 'DAC'}_{c.limit.upper()}"}
        seen[(c.part, c.limit)] = lim
        limits[c.part].append(lim)
    checks = [{"key": c.key, "part": c.part, "symbol": c.symbol, "since": c.since,
               "what": c.what, **seen[(c.part, c.limit)], "limit": c.limit}
              for c in TIMING_CHECKS]
    formats = []
    for f in FORMAT_CHECKS:
        text = f.constant(parts[f.part])
        pieces = re.split(r"{(\w+)}", text)
        cpp = " + ".join(f'"{p}"' if i % 2 == 0 else f"std::to_string({p})"
                         for i, p in enumerate(pieces) if p)
        formats.append({"key": f.key, "part": f.part, "text": text,
                        "fields": f.fields(parts[f.part]),
                        "printf": re.sub(r"{\w+}", "%0d", text), "cpp": cpp})
    return {"checks": checks, "limits": limits, "formats": formats,
            "check_by_key": {c["key"]: c for c in checks},
            "format_by_key": {f["key"]: f for f in formats}}
