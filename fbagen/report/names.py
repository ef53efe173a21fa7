"""The names of the measured quantities, defined once for every figure, table and line of text.

The reading of the accelerometer is the DAC output ``U`` aligned by the loop
delay of ``l`` samples (the paper's "phase compensation"). Its error is the
**measurement error** ``e(k) = F(k) - U(k-l)``, and the bandwidth is the lowest
frequency at which ``|e/F|`` reaches the analysis level (-10 dB). The paper
calls this error mu1 (its state ``mu1 = F - U(t - tau)``); at the sample
instant that state is ``F(k) - U(k-l-1)`` when ``tau = l T0``, so fbagen
names the reading's error ``e`` and keeps ``mu1`` for the state. The
observer's reading ``F_hat`` has the error ``F - F_hat``.

Each name exists in Unicode (figures, HTML, README) and in ASCII (the CLI).
"""

from __future__ import annotations

__all__ = ["ERROR", "ERROR_ASCII", "ERROR_DEF", "ERROR_DEF_ASCII", "RATIO", "RATIO_ASCII",
           "F_HAT_RATIO", "F_HAT_RATIO_ASCII", "bandwidth_name", "f_hat_bandwidth_name"]

#: The measurement error of the reading.
ERROR = "e = F − U(k−l)"
ERROR_ASCII = "e = F - U(k-l)"
#: Its definition, per sample.
ERROR_DEF = "e(k) = F(k) − U(k−l)"
ERROR_DEF_ASCII = "e(k) = F(k) - U(k-l)"
#: The relative error whose level defines the bandwidth.
RATIO = "|e/F|"
RATIO_ASCII = "|e/F|"
#: The relative error of the observer-corrected reading F_hat.
F_HAT_RATIO = "|(F − F̂)/F|"
F_HAT_RATIO_ASCII = "|(F - F_hat)/F|"


def bandwidth_name(level_db: float, ascii: bool = False) -> str:
    """``-10 dB bandwidth of |e/F|``."""
    minus = "-" if ascii else "−"
    return f"{format(level_db, 'g').replace('-', minus)} dB bandwidth of " \
           f"{RATIO_ASCII if ascii else RATIO}"


def f_hat_bandwidth_name(level_db: float, ascii: bool = False) -> str:
    """``-10 dB bandwidth of |(F - F_hat)/F|``."""
    minus = "-" if ascii else "−"
    return f"{format(level_db, 'g').replace('-', minus)} dB bandwidth of " \
           f"{F_HAT_RATIO_ASCII if ascii else F_HAT_RATIO}"
