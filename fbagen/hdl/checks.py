"""The table of converter checks rendered for the C++ and Verilog models; the table itself.

The table (:data:`TIMING_CHECKS`, :data:`FORMAT_CHECKS`, :data:`EVENTS` and
their look-ups) is defined in :mod:`fbagen.hdl.check_table` and named here
too; :func:`template_context` fills in the parts' limits and the clock's
cycles for ``hdl_templates/fbagen_bfm.h.j2`` and
``hdl_templates/converter_models.v.j2``.
"""

from __future__ import annotations

import re

from ..records import TemplateContext
from .check_table import (_A, _D, EVENTS, FORMAT_CHECKS, TIMING_CHECKS, FormatCheck, TimingCheck,
                          _g, checks_at, format_check, format_message, timing_check)
from .parts import AD4003, AD5791, cycles

__all__ = ["TimingCheck", "FormatCheck", "TIMING_CHECKS", "FORMAT_CHECKS", "EVENTS",
           "timing_check", "checks_at", "format_check", "template_context", "format_message"]


def _parts(adc: AD4003 | None, dac: AD5791 | None) -> dict:
    return {_A: adc or AD4003(), _D: dac or AD5791()}


def template_context(clock_hz: float, adc: AD4003 | None = None,
                     dac: AD5791 | None = None) -> TemplateContext:
    """What the C++ and Verilog templates render the checks from.

    ``checks``: per timing check ``key, part, symbol, since, at, what, limit``
    (the part's field), ``ns`` (the limit as ``%g`` text), ``ns_value`` (float),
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
    checks = [{"key": c.key, "part": c.part, "symbol": c.symbol, "since": c.since, "at": c.at,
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
