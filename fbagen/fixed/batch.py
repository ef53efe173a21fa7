"""The batch engine's compiler: each datapath operation as a numpy ``int64`` kernel.

Every node holds one code per run (a leading batch axis). The operations are
the :class:`~fbagen.fixed.datapath.Datapath`'s, executed with the same
:func:`~fbagen.fixed.qformat.shift_round` and
:func:`~fbagen.fixed.qformat.overflow` as the integer interpreter
(:class:`~fbagen.fixed.bittrue.BitTrue`), so each run is bit-identical to it:
the same words, sticky flags and saturating counter.

``int64`` is exact only while no intermediate leaves it. Before running, the
compiler bounds every product, sum and shifted value of every operation from
the formats (:func:`~fbagen.fixed.ranges.format_magnitude`): every node is
brought into its format (saturated or wrapped) each sample, so these bounds
hold for any input, over-range shocks included. If one reaches ``2**63`` it
refuses with :class:`BatchRefused`, naming the node and the width it
needs; the caller runs the interpreter instead. It also refuses an operation
type it has no kernel for.

Kernels exist for every operation of the supervised design: ``Dot``,
``Requant``, ``Integrate`` (with its hold), ``Gate``, ``Select`` and
``Supervise`` (both branches of the state machine computed, then selected
per run). Only the flagged operations (:meth:`Datapath.flag_ops`) own a
status bit, as in the interpreter.

Adding an operation type is one function registered with :func:`kernel`:
given the op and a :class:`Compiler`, it declares the bounds of its
intermediates (:meth:`Compiler.need`) and returns the sample function.
The engine that steps the compiled program, open loop and in closed loop with
the truth plant, is :mod:`fbagen.fixed.batch_engine`.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .datapath import Datapath, Dot, Gate, Integrate, Requant, Select, Supervise
from .loops import EngineRefused
from .qformat import Overflow, overflow, shift_round
from .ranges import format_magnitude

__all__ = ["BatchRefused", "Compiler", "kernel", "compile_datapath", "INT64_LIMIT"]

#: Every intermediate must stay below this magnitude (``int64`` holds ``-2**63 .. 2**63 - 1``).
INT64_LIMIT = 1 << 63

#: A compiled operation: reads and writes the rows of ``env`` (``int64``,
#: ``(nodes, batch)``, one row per node slot); returns the out-of-range mask,
#: or ``None`` if the operation cannot hit a range.
SampleFn = Callable[[list], "np.ndarray | None"]


class BatchRefused(EngineRefused):
    """The batch engine cannot run this datapath exactly; run the interpreter.

    Attributes
    ----------
    node : str
        The destination of the operation refused.
    width : int or None
        The signed width its widest intermediate needs (``None`` for an
        operation type without a kernel).
    op_type : str
        The operation's type name.
    """

    def __init__(self, message: str, *, node: str, width: int | None, op_type: str):
        super().__init__(message)
        self.node, self.width, self.op_type = node, width, op_type


_KERNELS: dict[type, Callable] = {}


def kernel(op_type: type):
    """Register ``fn(op, compiler) -> SampleFn`` as the batch kernel of ``op_type``."""
    def register(fn):
        _KERNELS[op_type] = fn
        return fn
    return register


class Compiler:
    """What a kernel needs from the datapath: slots, bounds, and the width check.

    Parameters
    ----------
    dp : Datapath
    magnitudes : dict
        ``{node: largest |code|}`` for nodes that can leave their format (the
        inputs, states fed from a wider node); every other node is bounded by
        its format (:func:`~fbagen.fixed.ranges.format_magnitude`).
    """

    def __init__(self, dp: Datapath, magnitudes: dict[str, int]):
        self.dp = dp
        self.slots = {n.name: i for i, n in enumerate(dp.nodes)}
        self.magnitudes = dict(magnitudes)
        self._op: object = None
        #: ``{node: signed width of its widest intermediate}``, filled as ops compile.
        self.widths: dict[str, int] = {}

    def slot(self, name: str) -> int:
        """The index of node ``name`` in the environment."""
        return self.slots[name]

    def magnitude(self, name: str) -> int:
        """The largest ``|code|`` node ``name`` can carry."""
        return self.magnitudes.get(name, format_magnitude(self.dp.fmt(name)))

    def produces(self, name: str, bound: int) -> None:
        """Declare a node the current op writes without bringing it into its format.

        (Every op's ``dst`` is assumed to be brought into its format.)
        """
        self.need(bound)
        self.magnitudes[name] = max(self.magnitude(name), bound)

    def need(self, bound: int) -> None:
        """Declare that an intermediate of the current op reaches ``|value| <= bound``.

        Raises
        ------
        BatchRefused
            If ``bound`` does not fit ``int64``.
        """
        op = self._op
        width = int(bound).bit_length() + 1
        self.widths[op.dst] = max(self.widths.get(op.dst, 0), width)
        if bound >= INT64_LIMIT:
            raise BatchRefused(
                f"batch engine: node {op.dst!r} needs a {width}-bit intermediate, beyond "
                f"int64 (64 bits); run the interpreter (fbagen.fixed.bittrue)",
                node=op.dst, width=width, op_type=type(op).__name__)

    def compile(self, op) -> SampleFn:
        """The sample function of one operation (its kernel, after the width check)."""
        fn = _KERNELS.get(type(op))
        if fn is None:
            raise BatchRefused(
                f"batch engine: no kernel for operation type {type(op).__name__!r} "
                f"(node {getattr(op, 'dst', '?')!r}); run the interpreter (fbagen.fixed.bittrue)",
                node=getattr(op, "dst", "?"), width=None, op_type=type(op).__name__)
        self._op = op
        return fn(op, self)


#: Passes over the op list to bound the states (each pass feeds the updates back).
_BOUND_PASSES = 8


def compile_datapath(dp: Datapath, input_magnitude: int) -> tuple[list, Compiler]:
    """Compile every op, with node bounds closed over the state updates.

    A state takes its update source's code each sample, so its bound is the
    larger of its format's and its source's; the op list is compiled again
    until no bound grows (two passes when every update source fits its state,
    as :func:`~fbagen.fixed.quantize.build_datapath` builds them).

    Raises
    ------
    BatchRefused
        An intermediate beyond ``int64``, an op type without a kernel, or a
        state whose bound still grows after the passes.
    """
    mags = {n: max(format_magnitude(dp.fmt(n)), input_magnitude) for n in dp.inputs}
    for _ in range(_BOUND_PASSES):
        cx = Compiler(dp, mags)
        prog = [cx.compile(op) for op in dp.ops]
        new = dict(cx.magnitudes)
        for state, src in dp.updates:
            new[state] = max(cx.magnitude(state), cx.magnitude(src))
        if new == mags:
            return prog, cx
        grown = next(n for n in new if new[n] != mags.get(n))
        mags = new
    raise BatchRefused(f"batch engine: node {grown!r} has no static bound (a state update "
                       f"feeds back and grows it); run the interpreter (fbagen.fixed.bittrue)",
                       node=grown, width=None, op_type="update")


def _overflow_bound(cx: Compiler, bound: int, dst: str, mode: Overflow) -> None:
    """Declare what :func:`overflow` computes on a value bounded by ``bound``."""
    if mode is Overflow.WRAP:
        fmt = cx.dp.fmt(dst)
        cx.need(bound + format_magnitude(fmt))          # code - lo
        cx.need(1 << fmt.width)                         # the modulus
    cx.need(bound)


def _shift_bound(bound: int, shift: int) -> int:
    """A bound on :func:`shift_round` of a value bounded by ``bound`` (and on its sum)."""
    return bound << -shift if shift <= 0 else bound + (1 << (shift - 1))


@kernel(Dot)
def _dot(op: Dot, cx: Compiler) -> SampleFn:
    dp = cx.dp
    acc_frac = dp.acc_frac(op)
    slots = [cx.slot(s) for s in op.srcs]
    first, last = min(slots), max(slots) + 1
    coefs = [0] * (last - first)          # over the slots first..last-1 (0 for the others)
    total = 0
    for i, s, c, cf in zip(slots, op.srcs, op.coefs, op.coef_fracs):
        c <<= acc_frac - dp.fmt(s).frac_bits - cf         # the exact alignment
        coefs[i - first] += c
        cx.need(abs(coefs[i - first]))
        total += abs(c) * cx.magnitude(s)                 # bounds every partial sum
    cx.need(total)
    dst = dp.fmt(op.dst)
    shift = acc_frac - dst.frac_bits
    r = _shift_bound(total, shift)
    cx.need(r)
    r = (r >> max(shift, 0)) + 1
    base = None if op.base is None else cx.slot(op.base)
    if base is not None:
        r += cx.magnitude(op.base)
    _overflow_bound(cx, r, op.dst, op.overflow)
    d, rnd, mode = cx.slot(op.dst), op.rounding, op.overflow
    cvec = np.array(coefs, dtype=np.int64)

    def run(env):
        # The exact int64 sum (einsum's integer loop is faster here than matmul's).
        r = shift_round(np.einsum("k,kb->b", cvec, env[first:last]), shift, rnd)
        if base is not None:
            r = r + env[base]
        env[d], hit = overflow(r, dst, mode)
        return hit
    return run


@kernel(Integrate)
def _integrate(op: Integrate, cx: Compiler) -> SampleFn:
    fmt = cx.dp.fmt(op.dst)
    _overflow_bound(cx, cx.magnitude(op.state) + cx.magnitude(op.src), op.dst, Overflow.SATURATE)
    if op.hold is not None:              # held: the hold value, not brought into the format
        cx.produces(op.dst, cx.magnitude(op.hold_value))
    cx.produces(op.delta, cx.magnitude(op.dst) + cx.magnitude(op.state))
    d, st, src, delta = cx.slot(op.dst), cx.slot(op.state), cx.slot(op.src), cx.slot(op.delta)
    if op.hold is None:
        def run(env):
            env[d], hit = overflow(env[st] + env[src], fmt, Overflow.SATURATE)
            env[delta] = env[d] - env[st]
            return hit
        return run
    hold, value = cx.slot(op.hold), cx.slot(op.hold_value)

    def run_held(env):
        code, hit = overflow(env[st] + env[src], fmt, Overflow.SATURATE)
        held = env[hold] != 0
        env[d] = np.where(held, env[value], code)
        env[delta] = env[d] - env[st]
        return hit & ~held                # no saturation event while held
    return run_held


@kernel(Requant)
def _requant(op: Requant, cx: Compiler) -> SampleFn:
    dp = cx.dp
    dst = dp.fmt(op.dst)
    shift = dp.fmt(op.src).frac_bits - dst.frac_bits
    r = _shift_bound(cx.magnitude(op.src), shift)
    cx.need(r)
    _overflow_bound(cx, r, op.dst, op.overflow)
    d, src, rnd, mode = cx.slot(op.dst), cx.slot(op.src), op.rounding, op.overflow

    def run(env):
        env[d], hit = overflow(shift_round(env[src], shift, rnd), dst, mode)
        return hit
    return run


@kernel(Gate)
def _gate(op: Gate, cx: Compiler) -> SampleFn:
    dp = cx.dp
    dst, src_fmt = dp.fmt(op.dst), dp.fmt(op.src)
    shift = dp.fmt(op.alt).frac_bits - dst.frac_bits
    r = _shift_bound(cx.magnitude(op.alt), shift)
    cx.need(r)
    _overflow_bound(cx, r, op.dst, Overflow.SATURATE)
    lo, hi = src_fmt.min_code + op.margin, src_fmt.max_code - op.margin
    cx.need(max(abs(lo), abs(hi)))
    cx.produces(op.dst, cx.magnitude(op.src))            # not railed: the code itself
    d, src, alt, rnd = cx.slot(op.dst), cx.slot(op.src), cx.slot(op.alt), op.rounding

    def run(env):
        v = env[src]
        railed = (v <= lo) | (v >= hi)
        predicted = overflow(shift_round(env[alt], shift, rnd), dst, Overflow.SATURATE)[0]
        env[d] = np.where(railed, predicted, v)
        return railed
    return run


@kernel(Select)
def _select(op: Select, cx: Compiler) -> SampleFn:
    def operand(v):
        if isinstance(v, str):
            return cx.slot(v), None, cx.magnitude(v)
        cx.need(abs(int(v)))
        return None, int(v), abs(int(v))
    a_slot, a_code, a_mag = operand(op.a)
    b_slot, b_code, b_mag = operand(op.b)
    cx.produces(op.dst, max(a_mag, b_mag))               # no range: either operand as it is
    d, cond = cx.slot(op.dst), cx.slot(op.cond)

    def run(env):
        a = env[a_slot] if a_slot is not None else a_code
        b = env[b_slot] if b_slot is not None else b_code
        env[d] = np.where(env[cond] != 0, a, b)
        return None
    return run


@kernel(Supervise)
def _supervise(op: Supervise, cx: Compiler) -> SampleFn:
    """:func:`~fbagen.fixed.bittrue.supervise` on arrays: both branches, then selected."""
    dp = cx.dp
    if op.ema_shift < 0:
        raise BatchRefused(f"batch engine: node {op.dst!r}: ema_shift must be >= 0, not "
                           f"{op.ema_shift}; run the interpreter (fbagen.fixed.bittrue)",
                           node=op.dst, width=None, op_type="Supervise")
    adc_fmt, dac_fmt = dp.fmt(op.adc), dp.fmt(op.dac_src)
    lo, hi = adc_fmt.min_code + op.margin, adc_fmt.max_code - op.margin
    top = dp.fmt(op.losses).max_code
    detect, hold_min, engage = op.detect, op.hold_min, op.engage_codes
    for c in (lo, hi, detect, hold_min, engage, top):
        cx.need(abs(c))
    m = {n: cx.magnitude(n) for n in op.sources}
    cx.need(m[op.count] + 1)
    cx.need(m[op.losses] + 1)
    cx.need(m[op.u] + m[op.u_hold])                      # u - u_hold
    # A result is an input, a constant, or between them (the average lies between
    # u_hold and u): bounds that do not grow through the state updates.
    state_mag = max(m[op.state], 1)
    cx.produces(op.state_next, state_mag)
    cx.produces(op.hold, state_mag)
    cx.produces(op.count_next, max(abs(detect), abs(hold_min), m[op.count] - 1, 0))
    cx.produces(op.losses_next, max(m[op.losses], abs(top)))
    cx.produces(op.u_hold_next, max(m[op.u], m[op.u_hold]))
    srcs = [cx.slot(n) for n in op.sources]
    s_next, c_next, l_next, uh_next, hold = (cx.slot(n) for n in op.results)
    shift = min(op.ema_shift, 63)          # (|d| < 2**63: d >> 63 is Python's d >> any more)
    dlo, dhi = dac_fmt.min_code, dac_fmt.max_code

    def run(env):
        adc, dac, u, state, count, losses, u_hold = (env[i] for i in srcs)
        railed = (adc <= lo) | (adc >= hi)
        saturated = (dac <= dlo) | (dac >= dhi)
        locked = state == 0
        count_locked = np.where(saturated, np.minimum(count + 1, detect), 0)
        lost = locked & (count_locked == detect)
        count_acq = np.minimum(count + 1, hold_min)
        engaged = ~locked & (count_acq == hold_min) & ~railed & (np.abs(adc) <= engage)
        new_state = np.where(lost, 1, np.where(engaged, 0, state))
        new_count = np.where(lost | engaged, 0, np.where(locked, count_locked, count_acq))
        new_losses = np.where(lost, np.minimum(losses + 1, top), losses)
        average = locked & ~lost & ~saturated
        new_u_hold = np.where(average, u_hold + ((u - u_hold) >> shift), u_hold)
        env[s_next], env[c_next], env[l_next] = new_state, new_count, new_losses
        env[uh_next], env[hold] = new_u_hold, new_state
        return lost                        # a loss of lock: the flag, one event
    return run
