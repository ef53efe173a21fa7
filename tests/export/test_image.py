"""The register image and the UART command frames of a coefficient set."""

from __future__ import annotations

import pytest

from fbagen.export.image import command_bytes, command_frames, register_image, register_writes
from fbagen.fixed.coefbank import Register, coefficient_slots
from fbagen.hdl.protocol import FRAME_BYTES, COMMAND_SYNC, Op, crc8


def _decode(frame: bytes) -> tuple[int, int, int]:
    assert len(frame) == FRAME_BYTES and frame[0] == COMMAND_SYNC
    assert crc8(frame[1:-1]) == frame[-1]
    return frame[1], int.from_bytes(frame[2:4], "little"), int.from_bytes(frame[4:8], "little")


def test_command_bytes_write_every_slot_then_the_id_then_commit():
    values, sid = (5, -1, 131071, -131072), 0xDEADBEEF
    data = command_bytes(values, sid)
    assert data == b"".join(command_frames(values, sid))
    frames = [data[i:i + FRAME_BYTES] for i in range(0, len(data), FRAME_BYTES)]
    assert [_decode(f) for f in frames] == [
        (Op.WRITE, 0x400, 5), (Op.WRITE, 0x404, 0xFFFF_FFFF), (Op.WRITE, 0x408, 131071),
        (Op.WRITE, 0x40C, 0xFFFE_0000), (Op.WRITE, Register.SHADOW_ID, 0xDEADBEEF),
        (Op.WRITE, Register.CONTROL, 1)]
    assert [_decode(f)[1:] for f in frames] == list(register_writes(values, sid))
    # a pinned frame: CRC-8/SMBUS over op..data
    assert frames[0].hex() == "5a5700040500000044"


def test_register_image_rows(runtime_retune):
    r = runtime_retune
    slots = coefficient_slots(r.datapath)
    img = register_image(slots, r.values, r.set_id)
    assert img["set_id"] == r.set_id
    rows = img["slots"]
    assert [row["code"] for row in rows] == list(r.values)
    assert [row["address"] for row in rows] == [0x400 + 4 * i for i in range(len(slots))]
    assert all(row["word"] == row["code"] & 0xFFFF_FFFF for row in rows)
    with pytest.raises(ValueError, match="must have 29 codes, not 2"):
        register_image(slots, (1, 2), 0)
