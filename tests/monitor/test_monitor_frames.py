"""The telemetry decoder: the hardware's frames, gaps, resynchronisation, status and lock fields."""

import math
from dataclasses import replace

import numpy as np
import pytest

from fbagen.cosim.bfm import UartRxModel, simulate
from fbagen.hdl.protocol import Ack, Result, encode_ack
from fbagen.hdl.telemetry import SYNC_BYTE, Telemetry
from fbagen.monitor import FrameFormat, RunningStats, StatusField, analyse, decode_frames

FIELDS = (StatusField("flag a", 0, 1), StatusField("flag b", 1, 1), StatusField("count", 2, 10))


def fmt_of(tlm: Telemetry, fields=FIELDS, rate=1000.0) -> FrameFormat:
    return FrameFormat.from_layout(tlm.layout.as_json(), status_fields=fields, accel_lsb=0.5,
                                   accel_unit="g", frame_rate_hz=rate, baud=1e6)


def sent_by(tlm: Telemetry, samples, period: int) -> bytes:
    """The UART bytes the Amaranth Telemetry component sends for ``samples``."""
    rx = UartRxModel(tlm.divisor)
    valids = {2 + k * period: s for k, s in enumerate(samples)}

    def per_cycle(ctx, c):
        rx.step(ctx.get(tlm.tx))
        accel, status = valids.get(c, (0, 0))
        ctx.set(tlm.valid, c in valids)
        ctx.set(tlm.accel, accel)
        ctx.set(tlm.status, status)

    simulate(tlm, max(valids) + tlm.frame_cycles * (1 + tlm.decimation) + 10, per_cycle)
    return bytes(rx.bytes)


def encode(fmt: FrameFormat, seqs, accels, statuses) -> bytes:
    out = b""
    for s, a, st in zip(seqs, accels, statuses):
        out += (bytes([fmt.sync, s % 256]) + (a % (1 << 8 * fmt.accel_bytes)).to_bytes(
            fmt.accel_bytes, "little") + st.to_bytes(fmt.status_bytes, "little"))
    return out


def test_the_frames_the_hardware_sends_decode_with_its_own_layout():
    # 18-bit accel (3 bytes), 12-bit status (2 bytes): a 7-byte frame, every sample sent.
    tlm = Telemetry(accel_width=18, status_width=12, divisor=2, period=160)
    rng = np.random.default_rng(7)
    samples = [(int(rng.integers(-(1 << 17), 1 << 17)), int(rng.integers(0, 1 << 12)))
               for _ in range(12)]
    data = sent_by(tlm, samples, 160)
    fr = decode_frames(data, fmt_of(tlm))
    assert tlm.layout.frame_bytes == 7 and len(data) == 7 * 12
    assert (len(fr), fr.bad_frames, fr.partial_frames, fr.skipped_bytes) == (12, 0, 0, 0)
    np.testing.assert_array_equal(fr.sequence, np.arange(12))
    np.testing.assert_array_equal(fr.gaps, 0)
    np.testing.assert_array_equal(fr.accel_code, [a for a, _ in samples])
    np.testing.assert_array_equal(fr.accel, [a * 0.5 for a, _ in samples])
    np.testing.assert_array_equal(fr.status, [s for _, s in samples])
    np.testing.assert_array_equal(fr.fields["count"], [s >> 2 & 1023 for _, s in samples])
    np.testing.assert_array_equal(fr.fields["flag b"], [s >> 1 & 1 for _, s in samples])


def test_the_layout_is_the_components_frame():
    tlm = Telemetry(accel_width=26, status_width=36, divisor=25, period=1000)
    lay = tlm.layout.as_json()
    assert lay == {"sync": SYNC_BYTE, "sequence_bits": 8, "accel_bits": 26, "accel_bytes": 4,
                   "accel_offset": 2, "status_bits": 36, "status_bytes": 5, "status_offset": 6,
                   "frame_bytes": 11, "byte_order": "little", "accel_signed": True}
    assert tlm.layout.frame_bytes == tlm.frame_bytes
    tlm._MustUse__silence = True


FMT = FrameFormat(sync=0xA5, sequence_bits=8, accel_bits=20, accel_bytes=3, accel_offset=2,
                  status_bits=12, status_bytes=2, status_offset=5, frame_bytes=7,
                  status_fields=FIELDS, accel_lsb=2.0 ** -10, accel_unit="g",
                  frame_rate_hz=1000.0, baud=1e6)


def test_sequence_gaps_and_wrap():
    seqs = [250, 251, 252, 255, 0, 1, 5]           # 2 missing, wrap, 3 missing
    data = encode(FMT, seqs, [-1, 2, -3, 4, -5, 6, -(1 << 19)], [0, 1, 2, 3, 4, 5, 4095])
    fr = decode_frames(data, FMT)
    np.testing.assert_array_equal(fr.gaps, [0, 0, 0, 2, 0, 0, 3])
    np.testing.assert_array_equal(fr.index, [0, 1, 2, 5, 6, 7, 11])
    np.testing.assert_array_equal(fr.accel_code, [-1, 2, -3, 4, -5, 6, -(1 << 19)])
    assert fr.missing_frames == 5 and fr.bad_frames == 0
    assert fr.flags_set() == ["a", "b"] and fr.lock is None


def test_garbage_and_a_truncated_frame_are_skipped_and_counted():
    good = encode(FMT, range(10), range(100, 110), [0] * 10)
    # garbage with a sync byte in it before the first frame; frame 3 cut after 4 bytes;
    # two bytes of noise between frames 6 and 7; the capture ends 3 bytes into a frame.
    # Frame 6 goes with the noise after it: without a CRC a frame is only confirmed by the
    # next frame's sync byte, so a truncated frame is never taken for a whole one.
    data = (b"\x13\xa5\x00\x77" + good[:21] + good[21:25] + good[28:49] + b"\x00\xa5"
            + good[49:] + good[:3])
    fr = decode_frames(data, FMT)
    np.testing.assert_array_equal(fr.sequence, [0, 1, 2, 4, 5, 7, 8, 9])
    np.testing.assert_array_equal(fr.accel_code, [100, 101, 102, 104, 105, 107, 108, 109])
    np.testing.assert_array_equal(fr.gaps, [0, 0, 0, 1, 0, 1, 0, 0])
    assert (fr.bad_frames, fr.partial_frames, fr.skipped_bytes) == (4, 2, 4 + 4 + 7 + 2 + 3)
    assert fr.bytes_total == len(data)


def test_garbage_alone_gives_no_frame():
    rng = np.random.default_rng(3)
    data = bytes(rng.integers(0, 256, 500, dtype=np.uint8).tolist()).replace(b"\xa5", b"\x5a")
    fr = decode_frames(data + b"\xa5\x00", FMT)
    assert len(fr) == 0 and fr.bad_frames == 1 and fr.skipped_bytes == 502


def test_the_lock_state_and_loss_counter_fields_when_the_status_word_has_them():
    fields = FIELDS + (StatusField("lock", 12, 1), StatusField("lock_losses", 13, 8))
    fmt = replace(FMT, status_bits=21, status_bytes=3, frame_bytes=8, status_fields=fields)
    st = [0, 1 << 12 | 1 << 13, 1 << 13, 2 << 13]
    fr = decode_frames(encode(fmt, range(4), [0] * 4, st), fmt)
    np.testing.assert_array_equal(fr.lock, [0, 1, 0, 0])
    np.testing.assert_array_equal(fr.fields["lock_losses"], [0, 1, 1, 2])
    s = analyse(fr).as_json()
    assert s["lock"] == {"locked_at_end": True, "frames_unlocked": 1, "losses": 2}
    assert FrameFormat.from_dict(fmt.as_json()) == fmt


def test_a_field_outside_the_status_word_is_refused():
    with pytest.raises(ValueError) as e:
        replace(FMT, status_fields=(StatusField("lock", 12, 1),))
    assert str(e.value) == "status field 'lock' (bits 12..12) must lie within the 12-bit " \
                           "status word"


def test_running_statistics_are_exact_in_chunks():
    x = np.random.default_rng(1).normal(3.0, 2.0, 1001)
    st = RunningStats()
    for chunk in np.array_split(x, 7):
        st = st.update(chunk)
    assert st.n == 1001 and math.isclose(st.mean, x.mean(), rel_tol=1e-13)
    assert math.isclose(st.std, x.std(), rel_tol=1e-12)
    assert math.isclose(st.rms, np.sqrt(np.mean(x * x)), rel_tol=1e-12)
    assert (st.min, st.max) == (x.min(), x.max())


def test_white_noise_psd_level_and_allan_slope():
    # White noise of sigma (g) at fs: one-sided ASD sigma * sqrt(2 / fs); Allan ~ sigma/sqrt(m).
    fs, sigma, n = 1000.0, 1e-3, 1 << 14
    codes = np.round(np.random.default_rng(5).normal(0, sigma, n) * 2 ** 20).astype(int)
    fmt = replace(FMT, accel_bits=24, accel_bytes=4, status_offset=6, frame_bytes=8,
                  accel_lsb=2.0 ** -20, frame_rate_hz=fs)
    fr = decode_frames(encode(fmt, range(n), codes.tolist(), [0] * n), fmt)
    a = analyse(fr)
    level = np.median(a.asd_u[a.psd_f > 0])
    assert abs(level / (sigma * math.sqrt(2 / fs) * 1e6) - 1) < 0.1
    assert a.allan_tau_s[0] == 1 / fs
    assert abs(a.allan_dev[4] / a.allan_dev[0] * 4 - 1) < 0.15          # m = 16: 1/4
    assert a.allan_min == (a.allan_tau_s[-1], a.allan_dev[-1])


def test_command_acknowledgements_between_frames_are_counted_apart():
    # acks (0x5C, 9 bytes, CRC-8) interleaved with telemetry: no gap, no bad frame, no skip
    tele = [encode(FMT, [k], [k * 1000 - 3000], [k]) for k in range(6)]
    a1 = encode_ack(Result.OK, 0x400, 0xFFFF_FFFF)
    a2 = encode_ack(Result.BUSY, 0x008, 1)
    a3 = encode_ack(Result.OK, 0x018, 0xA5A5_A5A5)     # telemetry sync bytes inside an ack
    data = tele[0] + a1 + tele[1] + tele[2] + a2 + a3 + tele[3] + tele[4] + tele[5] + a1
    fr = decode_frames(data, FMT)
    assert (len(fr), fr.bad_frames, fr.partial_frames, fr.skipped_bytes) == (6, 0, 0, 0)
    np.testing.assert_array_equal(fr.gaps, 0)
    np.testing.assert_array_equal(fr.accel_code, [k * 1000 - 3000 for k in range(6)])
    assert [a for _, a in fr.acks] == [Ack(Result.OK, 0x400, 0xFFFF_FFFF),
                                       Ack(Result.BUSY, 0x008, 1),
                                       Ack(Result.OK, 0x018, 0xA5A5_A5A5),
                                       Ack(Result.OK, 0x400, 0xFFFF_FFFF)]
    assert [p for p, _ in fr.acks] == [7, 30, 39, 69]
    # an ack with a bad CRC is not one: it is garbage, and the frame before it (followed by
    # garbage) is skipped with it, as always
    bad = bytearray(a1)
    bad[-1] ^= 1
    fr = decode_frames(tele[0] + bytes(bad) + tele[1], FMT)
    assert (len(fr), len(fr.acks), fr.bad_frames, fr.skipped_bytes) == (1, 0, 1, 16)
