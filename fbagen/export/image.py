"""A coefficient set as the board takes it: the register image and the UART command frames.

:func:`command_bytes` is the byte stream ``fbagen send`` writes and the
co-simulation feeds into UART RX: every SHADOW[i] write in slot order, the
SHADOW_ID write, then the commit (CONTROL bit 0), each one command frame
(:mod:`fbagen.hdl.protocol`). :func:`register_image` is the same set as data
(slot, address, code, register word), for ``register_image.json`` and the C
header :func:`image_header` renders.
"""

from __future__ import annotations

from ..fixed.coefbank import (COMMIT_BIT, Register, Slot, set_words, shadow_address)
from ..hdl.protocol import write_frame

__all__ = ["command_frames", "command_bytes", "register_image"]


def command_frames(values, set_id: int) -> tuple[bytes, ...]:
    """The command frames that load and commit a set, in the order they are sent."""
    frames = [write_frame(shadow_address(i), w) for i, w in enumerate(set_words(values))]
    frames.append(write_frame(Register.SHADOW_ID, int(set_id) & 0xFFFF_FFFF))
    frames.append(write_frame(Register.CONTROL, 1 << COMMIT_BIT))
    return tuple(frames)


def command_bytes(values, set_id: int) -> bytes:
    """The UART byte stream that loads ``values`` (slot order), sets SHADOW_ID and commits."""
    return b"".join(command_frames(values, set_id))


def register_image(slots: tuple[Slot, ...], values, set_id: int) -> dict:
    """The set as JSON-serialisable data: one row per slot, and the identifier."""
    values = tuple(int(v) for v in values)
    if len(values) != len(slots):
        raise ValueError(f"a coefficient set must have {len(slots)} codes, not {len(values)}")
    words = set_words(values)
    return {"set_id": int(set_id) & 0xFFFF_FFFF,
            "shadow_id_address": int(Register.SHADOW_ID),
            "control_address": int(Register.CONTROL), "commit": 1 << COMMIT_BIT,
            "slots": [{"slot": s.index, "address": shadow_address(s.index), "dst": s.dst,
                       "src": s.src, "bits": s.bits, "coef_frac": s.coef_frac, "code": v,
                       "word": w} for s, v, w in zip(slots, values, words)]}
