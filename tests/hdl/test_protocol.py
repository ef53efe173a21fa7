"""The UART command channel's byte protocol."""

import pytest

from fbagen.hdl.protocol import (ACK_SYNC, COMMAND_SYNC, FRAME_BYTES, Ack, Op, Result, crc8,
                                 decode_ack, encode_ack, read_frame, write_frame)


def test_crc8_check_value():
    # The catalogue check value of CRC-8/SMBUS (poly 0x07, init 0).
    assert crc8(b"123456789") == 0xF4


def test_write_frame_layout():
    frame = write_frame(0x404, -2)
    assert len(frame) == FRAME_BYTES
    assert frame[0] == COMMAND_SYNC and frame[1] == Op.WRITE
    assert frame[2:4] == bytes([0x04, 0x04])
    assert frame[4:8] == bytes([0xFE, 0xFF, 0xFF, 0xFF])
    assert frame[8] == crc8(frame[1:8])


def test_read_frame_has_zero_data():
    frame = read_frame(0x018)
    assert frame[1] == Op.READ and frame[4:8] == bytes(4)


def test_ack_round_trip():
    frame = encode_ack(Result.BUSY, 0x400, 0x1234)
    assert frame[0] == ACK_SYNC
    assert decode_ack(frame) == Ack(Result.BUSY, 0x400, 0x1234)


def test_ack_crc_mismatch_is_refused():
    frame = bytearray(encode_ack(Result.OK, 8, 1))
    frame[5] ^= 1
    with pytest.raises(ValueError, match="acknowledgement CRC mismatch"):
        decode_ack(bytes(frame))


def test_address_out_of_range_is_refused():
    with pytest.raises(ValueError, match=r"^addr must be an integer from 0 to 65535, not 65536$"):
        write_frame(0x10000, 0)
