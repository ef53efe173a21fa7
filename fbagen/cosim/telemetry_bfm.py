"""The telemetry line in a co-simulation: a strict UART receiver and the frames' decoder."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from .bfm_base import ProtocolError

__all__ = ["UartRxModel", "TelemetryFrame", "decode_telemetry"]


class UartRxModel:
    """A UART 8N1 receiver with ``divisor`` clock cycles per bit, LSB first, idle high.

    Strict: every cycle of a bit must show the same level (the transmitter is
    synchronous to the same clock), the start bit low and the stop bit high;
    otherwise :class:`ProtocolError`.

    Attributes
    ----------
    bytes : list of int
        The received bytes.
    starts : list of int
        The cycle each byte's start bit began.
    """

    def __init__(self, divisor: int):
        if isinstance(divisor, bool) or not isinstance(divisor, int) or divisor < 1:
            raise ValueError(f"divisor must be a positive integer, not {divisor!r}")
        self.divisor = divisor
        self.cycle = 0
        self.bytes: list[int] = []
        self.starts: list[int] = []
        self._start = None
        self._level = 1
        self._value = 0

    @property
    def busy(self) -> bool:
        """True while a byte is being received."""
        return self._start is not None

    def step(self, tx: int) -> None:
        """Advance one cycle with the line level ``tx``."""
        c, tx = self.cycle, int(bool(tx))
        self.cycle += 1
        if self._start is None:
            if not tx:
                self._start, self._level, self._value = c, 0, 0
            return
        k, phase = divmod(c - self._start, self.divisor)
        if phase == 0:
            self._level = tx
            if k == 9 and not tx:
                raise ProtocolError(f"UART framing error: the stop bit of the byte starting in "
                                    f"cycle {self._start} is low")
            if 1 <= k <= 8:
                self._value |= tx << (k - 1)
        elif tx != self._level:
            raise ProtocolError(f"UART bit {k} of the byte starting in cycle {self._start} "
                                f"changed mid-bit in cycle {c}")
        if k == 9 and phase == self.divisor - 1:
            self.bytes.append(self._value)
            self.starts.append(self._start)
            self._start = None


@dataclass(frozen=True)
class TelemetryFrame:
    """One decoded telemetry frame."""

    sequence: int
    accel: int
    status: int
    cycle: int          # start bit of its sync byte


def decode_telemetry(data: Sequence[int], starts: Sequence[int], *, accel_width: int,
                     status_width: int) -> list[TelemetryFrame]:
    """Split received bytes into frames (see :mod:`fbagen.hdl.telemetry`).

    Raises ProtocolError if a frame does not begin with 0xA5 or the bytes end
    mid-frame.
    """
    na, ns_ = -(-accel_width // 8), -(-status_width // 8)
    size = 2 + na + ns_
    if len(data) % size:
        raise ProtocolError(f"telemetry: {len(data)} bytes are not a whole number of "
                            f"{size}-byte frames")
    out = []
    for i in range(0, len(data), size):
        f = data[i:i + size]
        if f[0] != 0xA5:
            raise ProtocolError(f"telemetry: frame at byte {i} starts with {f[0]:#04x}, "
                                f"needs 0xa5")
        accel = int.from_bytes(bytes(f[2:2 + na]), "little", signed=True)
        status = int.from_bytes(bytes(f[2 + na:]), "little")
        out.append(TelemetryFrame(f[1], accel, status, starts[i]))
    return out
