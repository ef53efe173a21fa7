"""The converters' interface checks, once: the table the Python, C++ and Verilog models run.

Plain data, no Amaranth. Each :class:`TimingCheck` is one datasheet time
between two pin edges: the check's ``key``, the part, the datasheet
``symbol``, the ``limit`` (a field of the part in :mod:`fbagen.hdl.parts`, ns),
the edge it is measured ``since`` (the name of the model's state variable
holding that edge's cycle, the same in all three languages: ``_rise`` in
Python, ``m_rise`` in C++, ``adc_rise`` in Verilog), the event it is checked
``at`` (:data:`EVENTS`: the moments of the models' state machines) and the
message, where ``{}`` is the measured time. A violation reads::

    <part> <symbol> violated: <what with the measured ns>, needs >= <limit> ns

A check is skipped while its ``since`` edge has not been seen. The checks of
one event run in table order; the first violation is the error.

Each :class:`FormatCheck` is a frame-format or control-order rule (no time
limit): a message template with ``{name}`` fields, all integers.

The Python models (:mod:`fbagen.cosim.bfm`) and the timings of
:mod:`fbagen.hdl.parts` (their ``check``) run the table; the C++ header
(``hdl_templates/fbagen_bfm.h.j2``) and the Verilog models
(``hdl_templates/converter_models.v.j2``) are rendered from
:func:`fbagen.hdl.checks.template_context`. A new timing check at an existing event is one row
here and nothing else.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = ["TimingCheck", "FormatCheck", "TIMING_CHECKS", "FORMAT_CHECKS", "EVENTS",
           "timing_check", "checks_at", "format_check", "format_message"]


@dataclass(frozen=True)
class TimingCheck:
    """One datasheet time between two edges: measured ``since`` an edge, at least ``limit``."""

    key: str
    part: str
    symbol: str
    limit: str
    since: str
    at: str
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
    # key, part, symbol, limit (field of the part), since (edge), at (event), message
    # AD4003, 3-wire CS mode without busy indicator
    TimingCheck("adc_cyc", _A, "tCYC", "t_cyc_min_ns", "rise", "cnv_rise",
                "CNV rising edge {} after the previous one"),
    TimingCheck("adc_quiet2", _A, "tQUIET2", "t_quiet2_min_ns", "sck_fall", "cnv_rise_after_read",
                "CNV rising edge {} after the last SCK falling edge"),
    TimingCheck("adc_cnvh", _A, "tCNVH", "t_cnvh_min_ns", "rise", "cnv_fall",
                "CNV high for {}"),
    TimingCheck("adc_conv", _A, "tCONV", "t_conv_max_ns", "rise", "cnv_fall",
                "CNV falling edge {} after the CNV rising edge"),
    TimingCheck("adc_conv_sck", _A, "tCONV", "t_conv_max_ns", "rise", "sck_edge_converting",
                "SCK edge {} after the CNV rising edge"),
    TimingCheck("adc_en", _A, "tEN", "t_en_max_ns", "fall", "sck_rise_first",
                "first SCK rising edge {} after the CNV falling edge"),
    TimingCheck("adc_sckl", _A, "tSCKL", "t_sckl_min_ns", "sck_fall", "sck_rise_next",
                "SCK low for {}"),
    TimingCheck("adc_dsdo", _A, "tDSDO", "t_dsdo_max_ns", "sck_fall", "sck_rise_next",
                "SCK rising edge (SDO capture) {} after the SCK falling edge"),
    TimingCheck("adc_sck", _A, "tSCK", "t_sck_min_ns", "sck_rise", "sck_rise_next",
                "SCK period of {}"),
    TimingCheck("adc_sckh", _A, "tSCKH", "t_sckh_min_ns", "sck_rise", "sck_fall",
                "SCK high for {}"),
    # AD5791 write path
    TimingCheck("dac_t9", _D, "t9", "t9_data_hold_min_ns", "sclk_fall", "sdin_change_in_frame",
                "SDIN changed {} after the SCLK falling edge"),
    TimingCheck("dac_t6", _D, "t6", "t6_sync_high_min_ns", "sync_rise", "sync_fall",
                "SYNC high for {} between frames"),
    TimingCheck("dac_t4", _D, "t4", "t4_sync_setup_min_ns", "sync_fall", "sclk_fall_first",
                "first SCLK falling edge {} after the SYNC falling edge"),
    TimingCheck("dac_t1", _D, "t1", "t1_sclk_cycle_min_ns", "sclk_fall", "sclk_fall_next",
                "SCLK cycle of {}"),
    TimingCheck("dac_t2", _D, "t2", "t2_sclk_high_min_ns", "sclk_rise", "sclk_fall",
                "SCLK high for {}"),
    TimingCheck("dac_t8", _D, "t8", "t8_data_setup_min_ns", "sdin_change", "sclk_fall",
                "SDIN stable {} before the SCLK falling edge"),
    TimingCheck("dac_t3", _D, "t3", "t3_sclk_low_min_ns", "sclk_fall", "sclk_rise_in_frame",
                "SCLK low for {}"),
    TimingCheck("dac_t5", _D, "t5", "t5_sync_hold_min_ns", "sclk_fall", "sync_rise_in_frame",
                "SYNC rising edge {} after the last SCLK falling edge"),
    TimingCheck("dac_t11", _D, "t11", "t11_sync_to_ldac_min_ns", "sync_rise", "ldac_fall",
                "LDAC falling edge {} after the SYNC rising edge"),
    TimingCheck("dac_t10", _D, "t10", "t10_ldac_low_min_ns", "ldac_fall", "ldac_rise",
                "LDAC low for {}"),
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
                "{cycle} while SYNC is low, needs >= {t11_sync_to_ldac_min_ns} ns after the SYNC "
                "rising edge"),
    FormatCheck("dac_clamped_ldac", _D, "AD5791 control violated: LDAC falling edge in cycle "
                "{cycle} while OPGND/DACTRI clamp the output"),
)

#: Where the models run the timing checks: ``at`` of a check, and the model's moment.
EVENTS: dict[str, str] = {
    "cnv_rise": "AD4003: a CNV rising edge after an earlier conversion",
    "cnv_rise_after_read": "AD4003: the same, when SCK fell since the earlier CNV rising edge",
    "cnv_fall": "AD4003: a CNV falling edge",
    "sck_edge_converting": "AD4003: an SCK edge while CNV is high (converting)",
    "sck_rise_first": "AD4003: the first SCK rising edge of a read",
    "sck_rise_next": "AD4003: every later SCK rising edge of the read",
    "sck_fall": "AD4003: an SCK falling edge during a read",
    "sdin_change_in_frame": "AD5791: SDIN changes after an SCLK falling edge of the frame",
    "sync_fall": "AD5791: a SYNC falling edge",
    "sclk_fall_first": "AD5791: the first SCLK falling edge of a frame",
    "sclk_fall_next": "AD5791: every later SCLK falling edge of the frame",
    "sclk_fall": "AD5791: every SCLK falling edge of a frame (after the two above)",
    "sclk_rise_in_frame": "AD5791: an SCLK rising edge after a falling edge of the frame",
    "sync_rise_in_frame": "AD5791: the SYNC rising edge that ends a frame with SCLK edges",
    "ldac_fall": "AD5791: an LDAC falling edge",
    "ldac_rise": "AD5791: an LDAC rising edge",
}

_BY_KEY = {c.key: c for c in TIMING_CHECKS}
if not {c.at for c in TIMING_CHECKS} <= set(EVENTS):
    raise AssertionError("internal: a timing check names an unknown event")
_FORMAT_BY_KEY = {c.key: c for c in FORMAT_CHECKS}
if len(_BY_KEY) != len(TIMING_CHECKS) or len(_FORMAT_BY_KEY) != len(FORMAT_CHECKS):
    raise AssertionError("internal: duplicate check keys")


def timing_check(key: str) -> TimingCheck:
    """The timing check named ``key``."""
    return _BY_KEY[key]


def checks_at(part: str, event: str) -> tuple[str, ...]:
    """The keys of ``part``'s timing checks run at ``event``, in table order."""
    return tuple(c.key for c in TIMING_CHECKS if c.part == part and c.at == event)


def format_check(key: str) -> FormatCheck:
    """The format rule named ``key``."""
    return _FORMAT_BY_KEY[key]


def format_message(key: str, part, **values) -> str:
    """The text of format rule ``key`` for ``part`` with its fields filled in."""
    return format_check(key).constant(part).format(**values)


def _g(x: float) -> str:
    return f"{x:g}"
