"""The UART command channel's byte protocol (host to board, and the board's acknowledgements).

The one description both the HDL (:mod:`fbagen.hdl.uart_rx`, the telemetry
sender) and the host tools (``fbagen send``, the co-simulation drivers) use.
Lines are 8N1, LSB first, at the telemetry's baud rate.

Command (host to board), :data:`FRAME_BYTES` bytes::

    0x5A | op | addr (2 bytes, little-endian) | data (4 bytes, little-endian) | crc

``op`` is :class:`Op` (``W`` write, ``R`` read); ``addr`` is a byte address of
the register map (:mod:`fbagen.fixed.coefbank`); ``crc`` is :func:`crc8` of
the 7 bytes from ``op`` to the last data byte. A commit is a write of 1 to
CONTROL. A frame whose bytes stop for more than :data:`TIMEOUT_BYTES` byte
times is truncated. Bytes before a sync byte are skipped.

Acknowledgement (board to host), sent on the telemetry line between
telemetry frames, one per command frame received (:data:`FRAME_BYTES` bytes)::

    0x5C | result | addr (2 bytes) | data (4 bytes) | crc

``result`` is :class:`Result`; ``addr`` and ``data`` echo the command (for a
read, ``data`` is the register's value; after a CRC error or a truncation
both are 0); ``crc`` is :func:`crc8` of the 7 bytes from ``result`` on.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

__all__ = ["COMMAND_SYNC", "ACK_SYNC", "FRAME_BYTES", "TIMEOUT_BYTES", "CRC_POLY", "Op",
           "Result", "Ack", "crc8", "encode_command", "encode_ack", "decode_ack",
           "write_frame", "read_frame"]

#: First byte of a command frame.
COMMAND_SYNC = 0x5A
#: First byte of an acknowledgement frame.
ACK_SYNC = 0x5C
#: Bytes per command and per acknowledgement frame.
FRAME_BYTES = 9
#: A command frame whose next byte does not start within this many byte times is truncated.
TIMEOUT_BYTES = 4
#: CRC-8 polynomial (x^8 + x^2 + x + 1, "CRC-8/SMBUS"), initial value 0, no reflection.
CRC_POLY = 0x07


class Op(enum.IntEnum):
    """The command frame's operation byte."""

    WRITE = ord("W")
    READ = ord("R")


class Result(enum.IntEnum):
    """The acknowledgement's result byte."""

    OK = 0
    CRC = 1          #: the frame's CRC did not match
    TRUNCATED = 2    #: the frame stopped before its last byte
    BUSY = 3         #: a write while a commit is pending
    RANGE = 4        #: the address is not in the register map
    READ_ONLY = 5    #: a write to a read-only register
    BAD_OP = 6       #: the operation byte is neither ``W`` nor ``R``


@dataclass(frozen=True)
class Ack:
    """A decoded acknowledgement."""

    result: Result
    addr: int
    data: int


def crc8(data: bytes) -> int:
    """CRC-8 of ``data``: polynomial :data:`CRC_POLY`, initial 0, MSB first, no final XOR."""
    crc = 0
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ CRC_POLY) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


def _body(first: int, addr: int, data: int) -> bytes:
    if not 0 <= addr <= 0xFFFF:
        raise ValueError(f"addr must be an integer from 0 to 65535, not {addr!r}")
    return bytes([first]) + addr.to_bytes(2, "little") + (int(data) & 0xFFFF_FFFF).to_bytes(
        4, "little")


def encode_command(op: Op, addr: int, data: int = 0) -> bytes:
    """The command frame of one register access (``data`` is masked to 32 bits)."""
    body = _body(Op(op), addr, data)
    return bytes([COMMAND_SYNC]) + body + bytes([crc8(body)])


def write_frame(addr: int, data: int) -> bytes:
    """The command frame that writes ``data`` to ``addr``."""
    return encode_command(Op.WRITE, addr, data)


def read_frame(addr: int) -> bytes:
    """The command frame that reads ``addr``."""
    return encode_command(Op.READ, addr, 0)


def encode_ack(result: Result, addr: int, data: int) -> bytes:
    """The acknowledgement frame (what the board sends; for models and tests)."""
    body = _body(Result(result), addr, data)
    return bytes([ACK_SYNC]) + body + bytes([crc8(body)])


def decode_ack(frame: bytes) -> Ack:
    """Decode one acknowledgement frame.

    Raises
    ------
    ValueError
        If the frame is not :data:`FRAME_BYTES` bytes, does not start with
        :data:`ACK_SYNC`, or its CRC does not match.
    """
    frame = bytes(frame)
    if len(frame) != FRAME_BYTES or frame[0] != ACK_SYNC:
        raise ValueError(f"an acknowledgement must be {FRAME_BYTES} bytes starting with "
                         f"0x{ACK_SYNC:02X}, not {frame.hex()}")
    if crc8(frame[1:-1]) != frame[-1]:
        raise ValueError(f"acknowledgement CRC mismatch in {frame.hex()}")
    return Ack(Result(frame[1]), int.from_bytes(frame[2:4], "little"),
               int.from_bytes(frame[4:8], "little"))
