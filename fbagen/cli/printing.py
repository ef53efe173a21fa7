"""What the commands print: JSON objects and the text lines of a description."""

from __future__ import annotations

import json

import numpy as np

__all__ = ["emit", "print_core", "print_top"]


def emit(obj: dict) -> None:
    """Print ``obj`` as one JSON object (sorted keys; numpy values as Python values)."""
    print(json.dumps(obj, indent=2, sort_keys=True, default=_jsonable))


def _jsonable(v):
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, complex):
        return [v.real, v.imag]
    raise TypeError(type(v).__name__)


def print_core(d: dict) -> None:
    """The core's description (``<module>.json``) in two lines."""
    arch = d["architecture"] + (f", {d['lanes']} lanes" if d["architecture"] == "serial" else "")
    print(f"module {d['module']} ({arch}): latency {d['latency_cycles']} cycles "
          f"({d['latency_s'] * 1e9:.0f} ns at {d['clock_hz'] / 1e6:g} MHz), one sample per "
          f"{d['interval_cycles']} cycles at most; analog {d['delay']['analog_delay_s']:g} s + "
          f"digital = {d['delay']['total_delay_s']:.9g} s")


def print_top(d: dict) -> None:
    """The top level's description (``fbagen_top.json``) in two lines."""
    lat, p = d["latency"], d["latency"]["parts"]
    print(f"module {d['module']} for {d['board']} ({d['part']}): CNV to DAC update "
          f"{lat['cycles']} cycles = {lat['ns']:.0f} ns at {d['clock_hz'] / 1e6:g} MHz "
          f"(ADC {p['adc']['cnv_to_data_cycles']} + core {p['core']['latency_cycles']} + DAC "
          f"{p['dac']['data_to_ldac_cycles']}); analog {d['delay']['analog_delay_s']:g} s + "
          f"digital = {d['delay']['total_delay_s']:.9g} s")
    t = d["telemetry"]
    print(f"telemetry: UART {t['baud'] / 1e6:g} Mbaud, {t['frame_bytes']}-byte frame every "
          f"{t['decimation']} samples; AXI4-Stream tdata every sample")
