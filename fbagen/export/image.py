"""A coefficient set as the board takes it: the register image and the UART command frames.

:func:`command_bytes` is the byte stream ``fbagen send`` writes and the
co-simulation feeds into UART RX: every SHADOW[i] write in slot order, the
SHADOW_ID write, then the commit (CONTROL bit 0), each one command frame
(:mod:`fbagen.hdl.protocol`). :func:`register_image` is the same set as data
(slot, address, code, register word), for ``register_image.json`` and the C
header :func:`image_header` renders.
"""

from __future__ import annotations

import json

from ..fixed.coefbank import (COMMIT_BIT, Register, Slot, coefficient_slots, set_words,
                              shadow_address)
from ..fixed.retune import Retune
from ..hdl.protocol import write_frame
from ..records import Document
from .regmap import map_header

__all__ = ["IMAGE_JSON", "IMAGE_HEADER", "COMMANDS_BIN", "IMAGE_FORMAT", "register_writes",
           "command_frames", "command_bytes", "register_image", "tune_files"]

IMAGE_JSON = "register_image.json"
IMAGE_HEADER = "register_image.h"
COMMANDS_BIN = "commands.bin"
#: The ``format`` of ``register_image.json``.
IMAGE_FORMAT = "fbagen-register-image/1"


def register_writes(values, set_id: int) -> tuple[tuple[int, int], ...]:
    """The register writes ``(byte address, 32-bit word)`` that load and commit a set, in
    order (the same on AXI4-Lite and the UART)."""
    writes = [(shadow_address(i), w) for i, w in enumerate(set_words(values))]
    writes.append((int(Register.SHADOW_ID), int(set_id) & 0xFFFF_FFFF))
    writes.append((int(Register.CONTROL), 1 << COMMIT_BIT))
    return tuple(writes)


def command_frames(values, set_id: int) -> tuple[bytes, ...]:
    """The command frames that load and commit a set, in the order they are sent."""
    return tuple(write_frame(a, w) for a, w in register_writes(values, set_id))


def command_bytes(values, set_id: int) -> bytes:
    """The UART byte stream that loads ``values`` (slot order), sets SHADOW_ID and commits."""
    return b"".join(command_frames(values, set_id))


def register_image(slots: tuple[Slot, ...], values, set_id: int) -> Document:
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


def tune_files(r: Retune, rmap: dict, telemetry: dict | None = None) -> dict[str, bytes]:
    """``fbagen tune``'s files: ``register_image.json``, ``register_image.h``, ``commands.bin``.

    ``rmap`` is the build's register map (:func:`fbagen.export.regmap.register_map`);
    ``telemetry`` the build's telemetry frame format (``FrameFormat.as_json``), which
    ``fbagen send`` needs to find the acknowledgements between the frames (None for a
    build without the top level).
    """
    img = register_image(coefficient_slots(r.datapath), r.values, r.set_id)
    frames = command_frames(r.values, r.set_id)
    values = rmap["hardware"]["values"] or {}
    doc = {"format": IMAGE_FORMAT, "module": rmap["module"], "n_slots": rmap["n_slots"],
           "magic": rmap["magic"], "map_version": rmap["map_version"],
           "reset_set_id": rmap["reset_set_id"], **img,
           "changed_slots": r.changed, "criteria": r.criteria(),
           "commands": {"file": COMMANDS_BIN, "frames": len(frames),
                        "bytes": sum(map(len, frames))},
           "telemetry_baud": values.get("hdl.telemetry_baud"), "telemetry": telemetry}
    return {IMAGE_JSON: (json.dumps(doc, indent=2, sort_keys=True) + "\n").encode(),
            IMAGE_HEADER: map_header(rmap, img).encode(),
            COMMANDS_BIN: b"".join(frames)}
