"""CoefficientBank: the register map's semantics in the Amaranth simulator."""

import inspect

import pytest
from amaranth.sim import Simulator

from fbagen.fixed.coefbank import (MAGIC, MAP_VERSION, Register, active_address, coefficients,
                                   set_id, shadow_address)
from fbagen.hdl.bank import CoefficientBank
from fbagen_tests_hdl_support import register_access
from fbagen.hdl.protocol import Result


async def access(ctx, bank, addr, data=None):
    """One access on the bank's register port: ``(result, rdata)``, its timing checked."""
    return await register_access(ctx, bank.reg, addr, data)


async def read(ctx, bank, addr):
    res, v = await access(ctx, bank, addr)
    assert res is Result.OK, f"read of 0x{addr:03X}: {res!r}"
    return v


async def sample(ctx, bank):
    ctx.set(bank.sample, 1)
    await ctx.tick()
    ctx.set(bank.sample, 0)


def simulate(bank, body):
    sim = Simulator(bank)
    sim.add_clock(1e-8)
    sim.add_testbench(body)
    sim.run()


def signed32(v):
    return v - (1 << 32) if v & (1 << 31) else v


@pytest.fixture(scope="module")
def dp(hardware):
    return hardware[1].datapath


def test_constructor_messages(dp):
    with pytest.raises(TypeError, match=r"^datapath must be a Datapath, not str$"):
        CoefficientBank(datapath="dp")
    params = list(inspect.signature(CoefficientBank.__init__).parameters.values())[1:]
    assert [(p.name, p.kind) for p in params] == [("datapath", inspect.Parameter.KEYWORD_ONLY)]


def test_reads_after_reset(dp):
    bank = CoefficientBank(datapath=dp)
    codes = coefficients(dp)
    neg = next(i for i, c in enumerate(codes) if c < 0)

    async def tb(ctx):
        assert await read(ctx, bank, Register.MAGIC) == MAGIC
        assert await read(ctx, bank, Register.VERSION) == MAP_VERSION | len(codes) << 16
        assert await read(ctx, bank, Register.CONTROL) == 0
        assert await read(ctx, bank, Register.STATUS) == 0
        for r in (Register.ACTIVE_ID, Register.SHADOW_ID):
            assert await read(ctx, bank, r) == set_id(codes)
        for i in (0, neg, len(codes) - 1):     # sign-extended to 32 bits
            assert signed32(await read(ctx, bank, shadow_address(i))) == codes[i]
            assert signed32(await read(ctx, bank, active_address(i))) == codes[i]
        assert [ctx.get(a) for a in bank.active] == list(codes)
        for _ in range(3):
            await sample(ctx, bank)
        assert await read(ctx, bank, Register.SAMPLE) == 3
        assert await read(ctx, bank, Register.COMMITS) == 0
        assert await read(ctx, bank, Register.REJECTS) == 0

    simulate(bank, tb)


def test_rejected_accesses_change_nothing_and_are_counted(dp):
    bank = CoefficientBank(datapath=dp)
    codes = coefficients(dp)
    n, bits = len(codes), bank.slots[0].bits

    async def tb(ctx):
        rejected = [
            (Register.MAGIC, 1, Result.READ_ONLY), (Register.SAMPLE, 5, Result.READ_ONLY),
            (Register.ACTIVE_ID, 5, Result.READ_ONLY), (active_address(0), 7, Result.READ_ONLY),
            (0x028, 1, Result.RANGE), (0x028, None, Result.RANGE),
            (shadow_address(n), 1, Result.RANGE), (active_address(n), None, Result.RANGE),
            (shadow_address(0) + 1, 1, Result.RANGE), (0xC00, None, Result.RANGE),
            (shadow_address(0), 1 << (bits - 1), Result.RANGE),           # does not fit
            (shadow_address(0), -(1 << (bits - 1)) - 1, Result.RANGE),
        ]
        for addr, data, want in rejected:
            res, v = await access(ctx, bank, addr, data)
            assert (res, v) == (want, 0), hex(addr)
        ctx.set(bank.reject, 1)                 # a front end's rejected frame
        await ctx.tick()
        ctx.set(bank.reject, 0)
        assert await read(ctx, bank, Register.REJECTS) == len(rejected) + 1
        assert await read(ctx, bank, Register.MAGIC) == MAGIC
        assert signed32(await read(ctx, bank, shadow_address(0))) == codes[0]
        assert signed32(await read(ctx, bank, active_address(0))) == codes[0]
        # The widest codes that fit are accepted.
        for v in ((1 << (bits - 1)) - 1, -(1 << (bits - 1))):
            assert await access(ctx, bank, shadow_address(0), v) == (Result.OK, 0)
            assert signed32(await read(ctx, bank, shadow_address(0))) == v
        assert await read(ctx, bank, Register.REJECTS) == len(rejected) + 1

    simulate(bank, tb)


def test_commit_takes_effect_at_the_sample_boundary(dp):
    bank = CoefficientBank(datapath=dp)
    codes = coefficients(dp)
    new = list(codes)
    new[0], new[-1] = -new[0] or 1, new[-1] // 2 + 3
    sid = set_id(new)

    async def tb(ctx):
        for _ in range(4):
            await sample(ctx, bank)
        for i in (0, len(new) - 1):
            assert await access(ctx, bank, shadow_address(i), new[i]) == (Result.OK, 0)
        assert await access(ctx, bank, Register.SHADOW_ID, sid) == (Result.OK, 0)
        assert await access(ctx, bank, Register.CONTROL, 0) == (Result.OK, 0)   # no commit bit
        assert await read(ctx, bank, Register.STATUS) == 0
        assert await access(ctx, bank, Register.CONTROL, 1) == (Result.OK, 0)
        assert await read(ctx, bank, Register.STATUS) == 1 and ctx.get(bank.pending)
        # Pending: the shadow set, its id and CONTROL are busy; reads go on.
        for addr, data in ((shadow_address(1), 5), (Register.SHADOW_ID, 1),
                           (Register.CONTROL, 1)):
            assert await access(ctx, bank, addr, data) == (Result.BUSY, 0)
        assert signed32(await read(ctx, bank, shadow_address(1))) == codes[1]
        # Nothing is active before the sample boundary ...
        await ctx.tick().repeat(5)
        assert [ctx.get(a) for a in bank.active] == list(codes)
        assert await read(ctx, bank, Register.ACTIVE_ID) == set_id(codes)
        assert signed32(await read(ctx, bank, active_address(0))) == codes[0]
        # ... the whole set is, from the edge that ends the boundary cycle.
        ctx.set(bank.sample, 1)
        assert [ctx.get(a) for a in bank.active] == list(codes)
        await ctx.tick()
        ctx.set(bank.sample, 0)
        assert [ctx.get(a) for a in bank.active] == new
        assert await read(ctx, bank, Register.STATUS) == 0
        assert await read(ctx, bank, Register.COMMITS) == 1
        assert await read(ctx, bank, Register.COMMIT_SAMPLE) == 4     # the 5th sample
        assert await read(ctx, bank, Register.SAMPLE) == 5
        assert await read(ctx, bank, Register.ACTIVE_ID) == sid
        assert signed32(await read(ctx, bank, active_address(0))) == new[0]
        assert await read(ctx, bank, Register.REJECTS) == 3
        # Writable again; a sample without a pending commit commits nothing.
        assert await access(ctx, bank, shadow_address(1), 5) == (Result.OK, 0)
        await sample(ctx, bank)
        assert [ctx.get(a) for a in bank.active] == new
        assert await read(ctx, bank, Register.COMMITS) == 1
        assert await read(ctx, bank, Register.COMMIT_SAMPLE) == 4

    simulate(bank, tb)
