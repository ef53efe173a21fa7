"""Telemetry: frame sizes and decimation, UART frames decoded by the model, AXI-Stream words."""

import numpy as np
import pytest
from amaranth.hdl import Fragment

from fbagen.cosim.bfm import UartRxModel, decode_telemetry, simulate
from fbagen.cosim.uart_bfm import split_line
from fbagen.hdl.protocol import Ack, Result, encode_ack
from fbagen.hdl.telemetry import Telemetry


def run_telemetry(tlm, samples, period):
    """One ``valid`` every ``period`` cycles from cycle 2; ``(rx, valid cycles, stream)``."""
    rx = UartRxModel(tlm.divisor)
    valids = {2 + k * period: s for k, s in enumerate(samples)}
    stream = []

    def per_cycle(ctx, c):
        rx.step(ctx.get(tlm.tx))
        if ctx.get(tlm.tvalid):
            stream.append((c, ctx.get(tlm.tdata)))
        accel, status = valids.get(c, (0, 0))
        ctx.set(tlm.valid, c in valids)
        ctx.set(tlm.accel, accel)
        ctx.set(tlm.status, status)

    n = max(valids) + tlm.frame_cycles * (1 + tlm.decimation) + 10
    simulate(tlm, n, per_cycle)
    return rx, sorted(valids), stream


def random_samples(rng, n, aw, sw):
    return [(int(rng.integers(-(1 << (aw - 1)), 1 << (aw - 1))), int(rng.integers(0, 1 << sw)))
            for _ in range(n)]


def test_sizes_and_default_decimation():
    tlm = Telemetry(accel_width=24, status_width=24, divisor=25, period=1000)
    Fragment.get(tlm, None)
    assert (tlm.frame_bytes, tlm.frame_cycles, tlm.decimation, tlm.tdata_width) == (8, 2000, 2, 48)
    t2 = Telemetry(accel_width=18, status_width=13, divisor=25, period=1000, decimation=5)
    Fragment.get(t2, None)
    assert (t2.frame_bytes, t2.decimation, t2.tdata_width) == (7, 5, 32)


@pytest.mark.parametrize("kwargs,message", [
    (dict(decimation=1), "decimation must be >= 2 (a 8-byte frame takes 2000 cycles, "
                         "1 periods are 1000), not 1"),
    (dict(divisor=1), "divisor must be an integer >= 2, not 1"),
    (dict(accel_width=0), "accel_width must be an integer >= 1, not 0"),
])
def test_constructor_messages(kwargs, message):
    with pytest.raises(ValueError) as e:
        Telemetry(**{"accel_width": 24, "status_width": 24, "divisor": 25, "period": 1000,
                     **kwargs})
    assert str(e.value) == message


@pytest.mark.parametrize("aw,sw,divisor,period", [(18, 12, 4, 100), (8, 8, 2, 40), (20, 17, 3, 90)])
def test_uart_frames_match_every_decimated_sample(aw, sw, divisor, period):
    tlm = Telemetry(accel_width=aw, status_width=sw, divisor=divisor, period=period)
    samples = random_samples(np.random.default_rng(aw), 4 * tlm.decimation, aw, sw)
    rx, valids, _ = run_telemetry(tlm, samples, period)
    frames = decode_telemetry(rx.bytes, rx.starts, accel_width=aw, status_width=sw)
    sent = list(range(0, len(samples), tlm.decimation))
    assert [f.sequence for f in frames] == list(range(len(sent)))
    assert [(f.accel, f.status) for f in frames] == [samples[k] for k in sent]
    assert [f.cycle for f in frames] == [valids[k] + tlm.tx_latency for k in sent]


def test_back_to_back_frames_when_the_frame_fills_the_decimated_period():
    tlm = Telemetry(accel_width=8, status_width=8, divisor=2, period=40)   # 80 cycles = 2 periods
    assert tlm.frame_cycles == tlm.decimation * 40
    samples = random_samples(np.random.default_rng(1), 8, 8, 8)
    rx, _, _ = run_telemetry(tlm, samples, 40)
    assert len(decode_telemetry(rx.bytes, rx.starts, accel_width=8, status_width=8)) == 4


def test_axi_stream_word_after_every_valid():
    aw, sw = 18, 12
    tlm = Telemetry(accel_width=aw, status_width=sw, divisor=4, period=100)
    samples = random_samples(np.random.default_rng(9), 5, aw, sw)
    _, valids, stream = run_telemetry(tlm, samples, 100)
    assert [c for c, _ in stream] == [v + 1 for v in valids]
    assert [w for _, w in stream] == [(a & ((1 << aw) - 1)) | s << aw for a, s in samples]


def test_acknowledgements_take_the_line_and_show_as_a_sequence_gap():
    aw, sw, div, period = 16, 8, 4, 200          # 5-byte frame = 200 cycles: back to back
    tlm = Telemetry(accel_width=aw, status_width=sw, divisor=div, period=period, acks=True)
    n = 12
    samples = random_samples(np.random.default_rng(3), n, aw, sw)
    acks = [(Result.OK, 0x400, 0x1234), (Result.BUSY, 0x8, 1)]
    offer = {3 * period + 50: 0, 3 * period + 51: 1}      # two acks, while a frame is on the line
    rx = UartRxModel(div)
    valids = {2 + k * period: s for k, s in enumerate(samples)}
    pending, taken = [], []

    def per_cycle(ctx, c):
        rx.step(ctx.get(tlm.tx))
        if c in offer:
            pending.append(acks[offer[c]])
        ctx.set(tlm.ack_valid, bool(pending))
        if pending:
            result, addr, data = pending[0]
            ctx.set(tlm.ack_result, result)
            ctx.set(tlm.ack_addr, addr)
            ctx.set(tlm.ack_data, data)
            if ctx.get(tlm.ack_ready):           # taken at the end of this cycle
                taken.append(c)
                pending.pop(0)
        accel, status = valids.get(c, (0, 0))
        ctx.set(tlm.valid, c in valids)
        ctx.set(tlm.accel, accel)
        ctx.set(tlm.status, status)

    simulate(tlm, 2 + n * period + tlm.frame_cycles, per_cycle)
    frames, got = split_line(rx.bytes, rx.starts, accel_width=aw, status_width=sw)
    assert [a for _, a in got] == [Ack(*a) for a in acks]
    assert bytes(rx.bytes[5 * 4:5 * 4 + 9]) == encode_ack(*acks[0])   # after frame 3, whole
    seqs = [f.sequence for f in frames]
    assert seqs == [0, 1, 2, 3] + seqs[4:] and len(seqs) < n
    gap = [s for s in range(n) if s not in seqs]
    assert gap and gap == list(range(4, 4 + len(gap)))   # one run of skipped frames
    assert [(f.accel, f.status) for f in frames] == [samples[s] for s in seqs]
    constant = Telemetry(accel_width=aw, status_width=sw, divisor=div, period=period)
    Fragment.get(constant, None)
    assert "ack_valid" not in constant.signature.members     # the constant top is unchanged
