"""A cycle-stepped UART transmitter: the host's side of the command channel in a co-simulation.

:class:`UartTxModel` puts bytes on a line, 8N1, LSB first, ``divisor`` clock
cycles per bit, each byte's start bit right after the previous stop bit
(no idle time), from cycle ``start``; the line idles high before and after.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["UART_BITS", "UartTxModel", "line_cycles"]

#: Bits on the line per byte (start, 8 data, stop).
UART_BITS = 10


def line_cycles(n_bytes: int, divisor: int) -> int:
    """Cycles ``n_bytes`` bytes take on the line, back to back."""
    return n_bytes * UART_BITS * divisor


class UartTxModel:
    """The line level of ``data`` sent from cycle ``start`` (:meth:`level`)."""

    def __init__(self, data: Sequence[int], *, divisor: int, start: int = 0):
        if isinstance(divisor, bool) or not isinstance(divisor, int) or divisor < 1:
            raise ValueError(f"divisor must be a positive integer, not {divisor!r}")
        if isinstance(start, bool) or not isinstance(start, int) or start < 0:
            raise ValueError(f"start must be a non-negative integer, not {start!r}")
        self.data = bytes(data)
        self.divisor, self.start = divisor, start

    @property
    def end(self) -> int:
        """The first cycle after the last stop bit."""
        return self.start + line_cycles(len(self.data), self.divisor)

    def level(self, cycle: int) -> int:
        """The line in ``cycle``."""
        if not self.start <= cycle < self.end:
            return 1
        k, bit = divmod((cycle - self.start) // self.divisor, UART_BITS)
        if bit == 0:
            return 0
        if bit == UART_BITS - 1:
            return 1
        return self.data[k] >> (bit - 1) & 1
