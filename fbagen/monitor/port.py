"""Read the telemetry UART from a serial port (pyserial), for ``fbagen monitor --port``."""

from __future__ import annotations

import os
import time
from collections.abc import Callable

from ..errors import FbagenError

__all__ = ["read_port", "open_link", "PYSERIAL_MISSING"]

#: The error when pyserial is not installed.
PYSERIAL_MISSING = ("monitor: --port needs pyserial, which is not installed "
                    "(pip install 'pyserial>=3.5,<4')")


def read_port(port: str, baud: int, seconds: float,
              progress: Callable[[bytes, float], None] | None = None) -> bytes:
    """The bytes ``port`` delivers at ``baud`` (8N1) in ``seconds``.

    ``port`` is a device (``/dev/ttyUSB1``, ``COM3``) or a pyserial URL
    (``socket://host:port``, ``rfc2217://...``). Bytes that arrived before
    the port was opened are dropped.

    ``progress(data_so_far, elapsed_s)`` is called about once a second.

    Raises
    ------
    FbagenError
        If pyserial is missing or the port cannot be opened or read (one line).
    """
    try:
        # Optional dependency, only for --port: imported here so that --file works without it.
        import serial
    except ImportError:
        raise FbagenError(PYSERIAL_MISSING) from None
    try:
        ser = serial.serial_for_url(port, baudrate=baud, bytesize=8, parity="N", stopbits=1,
                                    timeout=0.1)
    except (serial.SerialException, OSError, ValueError) as exc:
        raise FbagenError(f"monitor: cannot open --port {port!r}: {_reason(exc)}") from None
    buf = bytearray()
    t0 = time.monotonic()
    last = t0
    try:
        with ser:
            ser.reset_input_buffer()
            while (now := time.monotonic()) - t0 < seconds:
                buf += ser.read(max(1, ser.in_waiting))
                if progress is not None and now - last >= 1.0:
                    last = now
                    progress(bytes(buf), now - t0)
    except (serial.SerialException, OSError) as exc:
        raise FbagenError(f"monitor: reading --port {port!r} failed: {_reason(exc)}") from None
    return bytes(buf)


def open_link(port: str, baud: int, command: str = "send"):
    """``port`` opened at ``baud`` (8N1) for both directions, its input flushed; reads wait
    at most 50 ms. The caller closes it (a pyserial ``Serial``, a context manager).

    Raises
    ------
    FbagenError
        If pyserial is missing or the port cannot be opened (one line).
    """
    try:
        # Optional dependency, only for a serial port: imported here so the rest works without.
        import serial
    except ImportError:
        raise FbagenError(PYSERIAL_MISSING.replace("monitor: --port", f"{command}: --port")
                          ) from None
    try:
        ser = serial.serial_for_url(port, baudrate=baud, bytesize=8, parity="N", stopbits=1,
                                    timeout=0.05, write_timeout=5.0)
        ser.reset_input_buffer()
    except (serial.SerialException, OSError, ValueError) as exc:
        raise FbagenError(f"{command}: cannot open --port {port!r}: {_reason(exc)}") from None
    return ser


def _reason(exc: Exception) -> str:
    """The operating system's reason (pyserial wraps it in a longer text), else the message."""
    errno = getattr(exc, "errno", None)
    return os.strerror(errno) if isinstance(errno, int) else " ".join(str(exc).split())
