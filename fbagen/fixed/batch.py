"""The batch bit-true engine: the datapath on numpy ``int64`` arrays, many runs at once.

Every node holds one code per run (a leading batch axis). The operations are
the :class:`~fbagen.fixed.datapath.Datapath`'s, executed with the same
:func:`~fbagen.fixed.qformat.shift_round` and
:func:`~fbagen.fixed.qformat.overflow` as the integer interpreter
(:class:`~fbagen.fixed.bittrue.BitTrue`), so each run is bit-identical to it:
the same words, sticky flags and saturating counter.

``int64`` is exact only while no intermediate leaves it. Before running, the
engine bounds every product, sum and shifted value of every operation from
the formats (:func:`~fbagen.fixed.ranges.format_magnitude`): every node is
brought into its format (saturated or wrapped) each sample, so these bounds
hold for any input, over-range shocks included. If one reaches ``2**63`` the
engine refuses with :class:`BatchRefused`, naming the node and the width it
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

:func:`run_batch_loop` closes the loop with the truth plant vectorised over
the batch (one plant for all runs, or one per run), exactly as
:func:`~fbagen.fixed.loop.run_fixed_loop` does for one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..model.truth import TruthPlant, drive_terms, plant_step_terms
from .bittrue import COUNTER_BITS, lock_nodes
from .datapath import Datapath, Dot, Gate, Integrate, Requant, Select, Supervise
from .qformat import Overflow, overflow, shift_round
from .ranges import format_magnitude

__all__ = ["BatchRefused", "Compiler", "kernel", "compile_datapath", "BatchBitTrue",
           "BatchCodes", "BatchRun",
           "run_batch", "run_batch_loop", "INT64_LIMIT"]

#: Every intermediate must stay below this magnitude (``int64`` holds ``-2**63 .. 2**63 - 1``).
INT64_LIMIT = 1 << 63

#: A compiled operation: reads and writes the rows of ``env`` (``int64``,
#: ``(nodes, batch)``, one row per node slot); returns the out-of-range mask,
#: or ``None`` if the operation cannot hit a range.
SampleFn = Callable[[list], "np.ndarray | None"]


class BatchRefused(ValueError):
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


class BatchBitTrue:
    """A batch of bit-true controllers, one per run, stepped together.

    Parameters
    ----------
    datapath : Datapath
    batch : int
        Number of runs.
    input_magnitude : int, optional
        The largest ``|code|`` the input will carry (default: the input
        node's format).

    Raises
    ------
    BatchRefused
        If an intermediate can leave ``int64`` or an op type has no kernel.
    """

    def __init__(self, datapath: Datapath, batch: int, *, input_magnitude: int | None = None):
        if isinstance(batch, bool) or not isinstance(batch, (int, np.integer)) or batch < 1:
            raise ValueError(f"batch must be a positive integer, not {batch!r}")
        dp = datapath
        flag_ops = dp.flag_ops()
        if len(flag_ops) > 63:        # flag bit k is 1 << k; bit 63 is int64's sign
            raise BatchRefused(f"batch engine: {len(flag_ops)} status flags do not fit an int64 "
                               f"word (at most 63); run the interpreter (fbagen.fixed.bittrue)",
                               node=dp.ops[flag_ops[-1]].dst, width=len(flag_ops),
                               op_type="status")
        self.dp, self.batch = dp, int(batch)
        self._prog, cx = compile_datapath(dp, int(input_magnitude or 0))
        #: ``{node: signed width of the widest intermediate of its operation}`` (all <= 64).
        self.widths = dict(cx.widths)
        self._flag_names = dp.saturating_ops()
        self._inputs = [cx.slot(n) for n in dp.inputs]
        self._state_slots = [cx.slot(n.name) for n in dp.states()]
        self._update_dst = [cx.slot(s) for s, _ in dp.updates]
        self._update_src = [cx.slot(src) for _, src in dp.updates]
        self._dac = cx.slot(dp.output("dac"))
        self._accel = cx.slot(dp.output("accel"))
        lock = lock_nodes(dp)
        self._lock = None if lock is None else (cx.slot(lock[0]), cx.slot(lock[1]))
        self._n_nodes = len(dp.nodes)
        # Op k's hits go to row _flag_row[k] (its flag bit); an op without a flag has none.
        row = {k: i for i, k in enumerate(flag_ops)}
        self._flag_row = [row.get(k) for k in range(len(self._prog))]
        self._flag_bits = np.array([1 << i for i in range(len(flag_ops))], dtype=np.int64)
        self.reset()

    def reset(self) -> None:
        """Every state to zero, status cleared, in every run."""
        self.env = np.zeros((self._n_nodes, self.batch), dtype=np.int64)
        self.flags = np.zeros(self.batch, dtype=np.int64)
        self.count = np.zeros(self.batch, dtype=np.int64)
        self.events = np.zeros((len(self._flag_bits), self.batch), dtype=np.int64)
        self._hits = np.zeros((len(self._flag_bits), self.batch), dtype=np.int64)

    def states(self) -> np.ndarray:
        """The state registers' codes, ``(batch, states)`` in :meth:`Datapath.states` order."""
        return self.env[self._state_slots].T.copy()

    def step(self, adc: np.ndarray, hits_out: np.ndarray | None = None
             ) -> tuple[np.ndarray, np.ndarray]:
        """One sample of every run.

        ``adc`` is ``(batch,)`` codes (one input) or ``(inputs, batch)``.
        Returns the DAC and accel words, ``(batch,)`` each: views that the
        next step overwrites. :attr:`flags` and :attr:`count` are updated in place.
        ``hits_out`` (zeros, ``(flags, batch)``) receives the sample's events per flagged node.
        """
        env, hits = self.env, self._hits
        env[self._inputs] = adc
        for run, row in zip(self._prog, self._flag_row):
            hit = run(env)
            if hit is not None and row is not None:
                hits[row] = hit
        if hits.any():           # the status, once per sample for every op
            if hits_out is not None:
                hits_out[...] = hits
            self.flags |= self._flag_bits @ hits
            self.events += hits
            np.minimum(self.count + hits.sum(axis=0), (1 << COUNTER_BITS) - 1, out=self.count)
            hits[:] = 0
        env[self._update_dst] = env[self._update_src]      # simultaneously (a copy first)
        return env[self._dac], env[self._accel]

    @property
    def lock(self) -> np.ndarray:
        """The status word's lock state (the supervisor's register, 0 without one), ``(batch,)``."""
        return self.env[self._lock[0]] if self._lock else np.zeros(self.batch, dtype=np.int64)

    @property
    def lock_losses(self) -> np.ndarray:
        """The status word's loss-of-lock counter (0 without a supervisor), ``(batch,)``."""
        return self.env[self._lock[1]] if self._lock else np.zeros(self.batch, dtype=np.int64)

    def event_counts(self) -> dict[str, np.ndarray]:
        """Saturation events per node so far, ``{node: (batch,) counts}``."""
        return dict(zip(self._flag_names, self.events))


@dataclass(frozen=True, eq=False)
class BatchCodes:
    """The words of an open-loop batch run, ``(batch, samples)`` each."""

    dac: np.ndarray
    accel: np.ndarray
    flags: np.ndarray
    count: np.ndarray
    lock: np.ndarray           #: the status word's lock state after each sample
    lock_losses: np.ndarray    #: and its loss-of-lock counter


def _codes_array(name: str, a, ndim: int = 2) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim != ndim or not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{name} must be a {ndim}-d integer array (batch, samples), "
                         f"not {arr.dtype} of shape {arr.shape}")
    return arr.astype(np.int64)


def run_batch(dp: Datapath, adc: np.ndarray) -> BatchCodes:
    """Run the controller open loop on ADC codes ``adc[b, k]`` from reset.

    Raises
    ------
    BatchRefused
        As :class:`BatchBitTrue`.
    """
    if len(dp.inputs) != 1:
        raise ValueError(f"run_batch supports one input node, not {len(dp.inputs)}")
    codes = _codes_array("adc", adc)
    batch, n = codes.shape
    eng = BatchBitTrue(dp, batch, input_magnitude=int(np.abs(codes).max(initial=0)))
    cols = codes.T.copy()
    out = {k: np.empty((n, batch), dtype=np.int64)
           for k in ("dac", "accel", "flags", "count", "lock", "lock_losses")}
    for k in range(n):
        out["dac"][k], out["accel"][k] = eng.step(cols[k])
        out["flags"][k], out["count"][k] = eng.flags, eng.count
        out["lock"][k], out["lock_losses"][k] = eng.lock, eng.lock_losses
    return BatchCodes(**{k: v.T for k, v in out.items()})


@dataclass(frozen=True, eq=False)
class BatchRun:
    """A batch of closed-loop bit-true runs: each row is one :class:`~fbagen.fixed.loop.FixedRun`.

    Attributes
    ----------
    adc, dac, accel, flags, count, lock, lock_losses : ndarray of int64, (batch, samples)
        ADC codes in, DAC and accel words out, the sticky flags, the
        saturation counter, the lock state and the loss-of-lock counter after
        each sample (the status word's fields).
    x : ndarray of float, (batch, samples)
        The true displacement ``X(k)``.
    event_names : tuple of str
        The saturating nodes, in op order (flag bit ``k`` is ``event_names[k]``).
    events : ndarray of int64, (batch, len(event_names))
        Saturation events per node over each run.
    state_names : tuple of str
    final_states : ndarray of int64, (batch, states)
        The controller's state registers after the last sample.
    states : ndarray of int64, (batch, samples, states), or None
        The state registers before each sample (as :attr:`FixedRun.states`),
        with ``record_states``: the lock state and its counters among them.
    node_hits : ndarray of bool, (batch, samples, len(event_names)), or None
        With ``record_hits``: which nodes saturated in each sample (the events
        of a sample are its row's sum, uncapped by the counter).
    """

    adc: np.ndarray
    dac: np.ndarray
    accel: np.ndarray
    flags: np.ndarray
    count: np.ndarray
    lock: np.ndarray
    lock_losses: np.ndarray
    x: np.ndarray
    event_names: tuple[str, ...]
    events: np.ndarray
    state_names: tuple[str, ...]
    final_states: np.ndarray
    states: np.ndarray | None = None
    node_hits: np.ndarray | None = None

    @property
    def batch(self) -> int:
        """Number of runs."""
        return self.adc.shape[0]

    def events_of(self, b: int) -> dict[str, int]:
        """Run ``b``'s saturation events per node (as :attr:`FixedRun.events`)."""
        return {name: int(c) for name, c in zip(self.event_names, self.events[b])}


def _float_array(name: str, a, shape: tuple[int, ...]) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, not {arr.shape}")
    return arr


def _per_run(values: list):
    """One float if every run has the same value (to the bit), else a ``(batch,)`` array."""
    first = values[0].hex()
    return values[0] if all(v.hex() == first for v in values) else np.array(values, dtype=float)


def _plant_terms(plants: Sequence[TruthPlant]):
    """``phi``, ``gam_old``, ``gam_new``, ``psi0``, ``psi1`` as nested lists of components."""
    out = []
    for attr in ("phi", "gam_old", "gam_new", "psi0", "psi1"):
        mats = [getattr(p, attr) for p in plants]
        rows, cols = mats[0].shape
        out.append([[_per_run([float(m[i, j]) for m in mats]) for j in range(cols)]
                    for i in range(rows)])
    return out


def run_batch_loop(dp: Datapath, truth: TruthPlant | Sequence[TruthPlant], adc_lsb: float,
                   adc_bits: int, dac_lsb: float, f0: np.ndarray, f1: np.ndarray,
                   noise: np.ndarray | None = None, x0: np.ndarray | None = None,
                   block: int = 4096, *,
                   adc_override: tuple[np.ndarray, np.ndarray] | None = None,
                   record_states: bool = False, record_hits: bool = False,
                   progress: Callable[[int, int], object] | None = None) -> BatchRun:
    """Run a batch of bit-true closed loops against the truth plant (one axis).

    Row ``b`` of the result equals :func:`~fbagen.fixed.loop.run_fixed_loop`
    on ``truth[b]``, ``f0[b]``, ``f1[b]``, ``noise[b]``, ``x0[b]`` word for
    word and bit for bit (``x`` too).

    Parameters
    ----------
    dp : Datapath
        One controller for every run.
    truth : TruthPlant or sequence of TruthPlant
        One plant for every run, or one per run (delays may differ).
    adc_lsb, adc_bits, dac_lsb
        The converters, as for :func:`~fbagen.fixed.loop.run_fixed_loop`.
    f0, f1 : ndarray, (batch, samples)
        The acceleration at the start and the end of each period, per run.
    noise : ndarray, (batch, samples), optional
        ADC noise in displacement units.
    x0 : ndarray, (batch, 2) or (2,), optional
        Initial plant state ``[X, X']``.
    block : int
        Samples of the plant's drive term computed at a time (memory).
    adc_override : (ndarray of bool, ndarray of int), each (batch, samples), optional
        ``(mask, code)``: where ``mask[b, k]``, run ``b``'s ADC returns
        ``code[b, k]`` whatever ``X`` (a stuck or railed converter), as for
        :func:`~fbagen.fixed.loop.run_fixed_loop`.
    record_states : bool
        Keep the state registers before every sample (:attr:`BatchRun.states`).
    record_hits : bool
        Keep each sample's saturation events per node (:attr:`BatchRun.node_hits`).
    progress : callable, optional
        Called as ``progress(done, total)`` every 10 000 samples (of every run).

    Raises
    ------
    BatchRefused
        If the datapath cannot run exactly on ``int64`` (see :class:`BatchBitTrue`).
    """
    f0 = np.asarray(f0, dtype=float)
    if f0.ndim != 2:
        raise ValueError(f"f0 must have shape (batch, samples), not {f0.shape}")
    batch, n = f0.shape
    f1 = _float_array("f1", f1, (batch, n))
    v = np.zeros((batch, n)) if noise is None else _float_array("noise", noise, (batch, n))
    plants = [truth] * batch if isinstance(truth, TruthPlant) else list(truth)
    if len(plants) != batch:
        raise ValueError(f"truth must be one TruthPlant or {batch} (one per run), "
                         f"not {len(plants)}")
    if any(p.n_axes != 1 or p.phi.shape != (2, 2) for p in plants):
        raise ValueError("truth: the batch loop supports one-axis plants ([X, X']) only")
    if x0 is None:
        x = [np.zeros(batch), np.zeros(batch)]
    else:
        xa = np.broadcast_to(np.asarray(x0, dtype=float), (batch, 2))
        x = [xa[:, 0].copy(), xa[:, 1].copy()]
    top = 1 << (adc_bits - 1)
    mag = top
    if adc_override is not None:
        mask = np.asarray(adc_override[0], dtype=bool)
        forced = _codes_array("adc_override code", adc_override[1])
        if mask.shape != (batch, n) or forced.shape != (batch, n):
            raise ValueError(f"adc_override must be two arrays of shape {(batch, n)}, not "
                             f"{mask.shape} and {forced.shape}")
        mask_t, forced_t = np.ascontiguousarray(mask.T), np.ascontiguousarray(forced.T)
        mag = max(top, int(np.abs(forced[mask]).max(initial=0)))
    eng = BatchBitTrue(dp, batch, input_magnitude=mag)
    states = np.empty((n, len(eng._state_slots), batch), dtype=np.int64) \
        if record_states else None
    node_hits = np.zeros((n, len(eng._flag_bits), batch), dtype=bool) if record_hits else None
    phi, gam_old, gam_new, psi0, psi1 = _plant_terms(plants)
    lt = np.array([p.delay.samples for p in plants])
    depth = int(lt.max()) + 1
    # U(k) of run b is written to row (k + l_b) % depth, so that row k % depth holds
    # every run's U(k - l_b) and row (k + 1) % depth its U(k - l_b + 1): reads are rows.
    ring = np.zeros((depth, batch))
    runs = np.arange(batch)
    same_delay = bool((lt == lt[0]).all())
    rows = [(r + lt) % depth for r in range(depth)]
    out_i = {k: np.empty((n, batch), dtype=np.int64) for k in ("adc", "dac", "accel", "flags",
                                                                 "count", "lock", "lock_losses")}
    xs = np.empty((n, batch))
    f0t, f1t, vt = f0.T, f1.T, np.ascontiguousarray(v.T)
    for k0 in range(0, n, block):
        k1 = min(k0 + block, n)
        a0, a1 = np.ascontiguousarray(f0t[k0:k1]), np.ascontiguousarray(f1t[k0:k1])
        wx = drive_terms(psi0, psi1, [a0], [a1])        # per component, (samples, batch)
        for k in range(k0, k1):
            # adc_code: round half to even (as Python's round), clipped to the code range
            q = np.rint((x[0] + vt[k]) / adc_lsb)
            code = np.minimum(np.maximum(q, -top), top - 1).astype(np.int64)
            if adc_override is not None:
                code = np.where(mask_t[k], forced_t[k], code)
            if states is not None:
                states[k] = eng.env[eng._state_slots]
            dac, accel = eng.step(code, None if node_hits is None else node_hits[k])
            u = dac * dac_lsb
            if same_delay:
                ring[(k + int(lt[0])) % depth] = u
            else:
                ring[rows[k % depth], runs] = u
            u_old, u_new = ring[k % depth], ring[(k + 1) % depth]
            xs[k] = x[0]
            x = plant_step_terms(phi, gam_old, gam_new, x, [u_old], [u_new],
                                 [wx[0][k - k0], wx[1][k - k0]])
            out_i["adc"][k], out_i["dac"][k], out_i["accel"][k] = code, dac, accel
            out_i["flags"][k], out_i["count"][k] = eng.flags, eng.count
            out_i["lock"][k], out_i["lock_losses"][k] = eng.lock, eng.lock_losses
            if progress is not None and (k + 1) % 10_000 == 0:
                progress(k + 1, n)
    return BatchRun(**{k: a.T for k, a in out_i.items()}, x=xs.T,
                    event_names=tuple(dp.saturating_ops()), events=eng.events.T.copy(),
                    state_names=tuple(s.name for s in dp.states()), final_states=eng.states(),
                    states=None if states is None else states.transpose(2, 0, 1),
                    node_hits=None if node_hits is None else node_hits.transpose(2, 0, 1))
