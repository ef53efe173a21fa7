"""The cycle schedule of one sample, computed from the datapath alone.

Cycle 0 is the cycle in which ``adc_valid`` is high; the ADC code is
registered at its end, so the input node is visible from cycle 1, and every
state register holds its value from the previous sample. An operation
*starts* in the cycle it first reads its operands and is *ready* in the cycle
its result register is visible. In the commit cycle every operation is ready;
at its end the states take their updates and the status word is updated. The
core accepts the next sample from the cycle after the commit.

Per-operation latency, in cycles. Every stage holds at most one multiply or
one adder between registers (the clock's timing closure):

=====================  ===================================  ==============================
operation              parallel                             serial (``P`` lanes)
=====================  ===================================  ==============================
Dot, ``n`` terms       ``2 + ceil(log2 L) + 3``: the        ``ceil(n/P)`` issue cycles (operand
                       operand copies, the product leaves   registered; the cycle's operand
                       (``L`` of them over every term:      choice and coefficient from a
                       :func:`~fbagen.fixed.cost.           registered ROM), then 1 product
                       max_leaves`), adder-tree levels,     leaves, :attr:`Schedule.lane_levels`
                       round, base, saturate
                                                            leaf sums, 1 accumulate,
                                                            ``ceil(log2 P)`` lane sums, 1 round,
                                                            1 base, 1 saturate
Dot, no terms          1                                    1
Integrate              2: the saturated sum, then the       2
                       increment
Requant                1                                    1
Supervise              2: the average's step, then the      2
                       step
Gate on the input      0 (evaluated as the ADC code is      0
and states             registered: ready in cycle 1)
Gate, otherwise        1                                    1
=====================  ===================================  ==============================

The leaves are counted for the multiplier with the most of them
(:class:`~fbagen.fixed.cost.Multiplier`), so the schedule, the latency and the
delay budget are the same for every board; a core whose products have fewer
leaves has its sums early and holds them.

The serial lanes work on one Dot at a time, all lanes in step, in priority
order: first the operations the DAC code depends on, then the rest in datapath
order. Within a Dot the terms are issued in the order their sources become
ready, so a term that reads a node computed in this sample (``du_eff`` in a
fractional-delay design) goes last. So the latency from ``adc_valid`` to
``dac_valid`` is a fixed property of the datapath and the architecture.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..config import Architecture
from ..fixed import coefbank
from ..fixed.cost import lane_widths, max_leaves, odd_part, signed_width
from ..fixed.datapath import (Datapath, Dot, Gate, Integrate, NodeKind, Requant, Select,
                               Supervise, op_results, op_sources)
from ..fixed.qformat import Overflow, shift_round

__all__ = ["Term", "OpTiming", "Slot", "Schedule", "schedule", "dot_terms", "op_sources",
           "is_input_gate",
           "op_results", "node_ranges", "op_ranges", "dot_sum_range", "runtime_slots",
           "MAC_DEPTH", "check_datapath", "lane_levels", "dot_leaves"]

#: A term issued on a lane in cycle ``t`` is in the lane's accumulator from cycle
#: ``t + MAC_DEPTH + lane_levels`` (operand register, product leaves, the leaf sums,
#: accumulator).
MAC_DEPTH = 3


@dataclass(frozen=True)
class Term:
    """One product of a Dot: ``(coef * src) << shift`` at the accumulator's fraction.

    A runtime coefficient (``hdl.coefficients = "runtime"``) has the index of
    its register (``slot``, :mod:`fbagen.fixed.coefbank`) and its signed width
    ``bits``: ``coef`` is then only its reset code, and the product can take
    any code of the width.
    """

    src: str
    coef: int
    shift: int
    slot: int | None = None
    bits: int = 0

    @property
    def coef_range(self) -> tuple[int, int]:
        """The interval of the coefficient: the constant, or the slot's every code."""
        if self.slot is None:
            return self.coef, self.coef
        return -(1 << (self.bits - 1)), (1 << (self.bits - 1)) - 1

    def product_range(self, lo: int, hi: int) -> tuple[int, int]:
        """The interval of ``coef * src`` for ``src`` in ``[lo, hi]`` (before the shift)."""
        c_lo, c_hi = self.coef_range
        corners = (c_lo * lo, c_lo * hi, c_hi * lo, c_hi * hi)
        return min(corners), max(corners)


@dataclass(frozen=True)
class OpTiming:
    """When one operation reads its operands (``start``) and its results are visible (``ready``).

    ``early``: results visible before ``ready``, ``(node, cycle)`` (an
    Integrate's saturated sum, a cycle before its increment).
    """

    index: int
    dst: str
    start: int
    ready: int
    early: tuple[tuple[str, int], ...] = ()

    def ready_of(self, node: str) -> int:
        """The cycle from which the result ``node`` is visible."""
        return dict(self.early).get(node, self.ready)


@dataclass(frozen=True)
class Slot:
    """A term issued on a serial lane in a given cycle (``first``: it starts its Dot's sum)."""

    cycle: int
    lane: int
    op: int
    term: Term | None
    first: bool


@dataclass(frozen=True)
class Schedule:
    """The timing of one sample through the core.

    Attributes
    ----------
    ops : tuple of OpTiming
        In datapath order.
    slots : tuple of Slot
        Serial architecture: every lane's issue slots (``term is None`` pads a
        lane that has no term left in that cycle).
    dac_cycle, accel_cycle : int
        Cycles in which ``dac_valid`` and ``accel_valid`` are high.
    commit_cycle : int
        Cycle at whose end the states and the status word are updated.
    lane_levels : int
        Serial architecture: registered adder levels that sum a lane product's
        leaves (:func:`lane_levels`).
    """

    architecture: Architecture
    lanes: int
    ops: tuple[OpTiming, ...]
    slots: tuple[Slot, ...]
    dac_cycle: int
    accel_cycle: int
    commit_cycle: int
    lane_levels: int = 0

    @property
    def latency(self) -> int:
        """Cycles from the ``adc_valid`` cycle to the ``dac_valid`` cycle."""
        return self.dac_cycle

    @property
    def interval(self) -> int:
        """Fewest cycles from one ``adc_valid`` to the next that the core accepts."""
        return self.commit_cycle + 1

    def timing(self, dst: str) -> OpTiming:
        """The timing of the operation that writes ``dst``."""
        for t in self.ops:
            if t.dst == dst:
                return t
        raise KeyError(dst)


def runtime_slots(dp: Datapath) -> dict[int, tuple]:
    """``{op index: its coefficient slots}`` (:func:`fbagen.fixed.coefbank.coefficient_slots`)."""
    out: dict[int, list] = {}
    for s in coefbank.coefficient_slots(dp):
        out.setdefault(s.op, []).append(s)
    return {k: tuple(v) for k, v in out.items()}


def dot_terms(op: Dot, dp: Datapath, slots=None) -> tuple[Term, ...]:
    """The non-zero products of a Dot, each with its exact alignment shift.

    A coefficient is given as its odd part, its trailing zeros added to the
    shift (``(c * x) << s == ((c >> k) * x) << (s + k)`` exactly).

    With ``slots`` (the Dot's runtime coefficient slots, in term order) every
    coefficient is a register: one term per coefficient, zeros included, and
    no shortcut from the reset code.
    """
    acc_frac = dp.acc_frac(op) if op.srcs else 0
    if slots is not None:
        return tuple(Term(src, int(c), acc_frac - dp.fmt(src).frac_bits - cf, sl.index, sl.bits)
                     for src, c, cf, sl in zip(op.srcs, op.coefs, op.coef_fracs, slots))
    out = []
    for src, c, cf in zip(op.srcs, op.coefs, op.coef_fracs):
        if c != 0:      # the coefficient's trailing zeros join the (free) shift
            odd, k = odd_part(int(c))
            out.append(Term(src, odd, acc_frac - dp.fmt(src).frac_bits - cf + k))
    return tuple(out)


def check_datapath(dp: Datapath) -> None:
    """Refuse a datapath the core cannot realise; messages say what is wrong.

    Raises
    ------
    ValueError
        One input is required (one axis per core), ``"dac"`` and ``"accel"``
        outputs, and every operand must be the input, a state or a node written
        by an earlier operation.
    """
    if len(dp.inputs) != 1:
        raise ValueError(f"datapath.inputs must hold exactly one node (one axis per core), "
                         f"not {len(dp.inputs)}")
    roles = dict(dp.outputs)
    for role in ("dac", "accel"):
        if role not in roles:
            raise ValueError(f"datapath.outputs must include the role {role!r}, "
                             f"not only {sorted(roles)}")
    kinds = {n.name: n.kind for n in dp.nodes}
    known = {n for n, k in kinds.items() if k in (NodeKind.INPUT, NodeKind.STATE)}
    for k, op in enumerate(dp.ops):
        if not isinstance(op, (Dot, Integrate, Requant, Gate, Select, Supervise)):
            raise ValueError(f"datapath.ops[{k}] must be a Dot, Integrate, Requant, Gate, Select "
                             f"or Supervise, "
                             f"not {type(op).__name__}")
        if isinstance(op, Dot) and not len(op.srcs) == len(op.coefs) == len(op.coef_fracs):
            raise ValueError(f"datapath.ops[{k}] ({op.dst}) must have one coefficient and one "
                             f"exponent per source, not {len(op.srcs)} sources, "
                             f"{len(op.coefs)} coefficients and {len(op.coef_fracs)} exponents")
        for s in op_sources(op):
            if s not in known:
                raise ValueError(f"datapath.ops[{k}] ({op.dst}) must read the input, a state or "
                                 f"an earlier operation's result, not {s!r}")
        for d in op_results(op):
            if kinds.get(d) is not NodeKind.COMB:
                raise ValueError(f"datapath.ops[{k}] must write a comb node, not {d!r}")
            known.add(d)
    for state, src in dp.updates:
        if kinds.get(state) is not NodeKind.STATE:
            raise ValueError(f"datapath.updates must assign state nodes, not {state!r}")
        if src not in known:
            raise ValueError(f"datapath.updates must take a known node, not {src!r}")
    for role, node in dp.outputs:
        if node not in known:
            raise ValueError(f"datapath.outputs[{role!r}] must be a known node, not {node!r}")


def _dac_cone(dp: Datapath) -> set[int]:
    """Indices of the operations the DAC output depends on."""
    writer = {d: k for k, op in enumerate(dp.ops) for d in op_results(op)}
    need, todo = set(), [dp.output("dac")]
    while todo:
        n = todo.pop()
        k = writer.get(n)
        if k is None or k in need:
            continue
        need.add(k)
        todo.extend(op_sources(dp.ops[k]))
    return need


def is_input_gate(op, dp: Datapath) -> bool:
    """A :class:`Gate` on the input code and a state: evaluated as the code is registered."""
    if not isinstance(op, Gate):
        return False
    kinds = {n.name: n.kind for n in dp.nodes}
    return op.src in dp.inputs and kinds.get(op.alt) is NodeKind.STATE


def _tree_levels(n: int) -> int:
    return math.ceil(math.log2(n)) if n > 1 else 0


def _data_bits(lo: int, hi: int) -> int:
    """The signed width of an operand in ``[lo, hi]`` (as :func:`fbagen.hdl.dsp.as_signed`)."""
    w = max((-lo - 1).bit_length(), hi.bit_length()) + 1 if lo < 0 else \
        max(hi.bit_length(), 1) + 1
    return w


def _coef_bits(t: Term) -> int:
    return t.bits if t.slot is not None else signed_width(t.coef)


def dot_leaves(terms, rng: dict) -> int:
    """The product leaves of a parallel Dot's terms, for the multiplier with the most."""
    return sum(1 if t.slot is None and abs(t.coef) <= 1 else
               max_leaves(_data_bits(*rng[t.src]), max(_coef_bits(t), 3)) for t in terms)


def lane_levels(dp: Datapath, *, runtime: bool = False, rng: dict | None = None) -> int:
    """Registered levels that sum a serial lane product's leaves (every multiplier's fit).

    The lane multiplier is as wide as :func:`~fbagen.fixed.cost.lane_widths`
    makes it for every term of the datapath; ``rng`` is :func:`node_ranges`.
    """
    rng = node_ranges(dp, runtime=runtime) if rng is None else rng
    rt = runtime_slots(dp) if runtime else {}
    terms = [t for k, op in enumerate(dp.ops) if isinstance(op, Dot)
             for t in dot_terms(op, dp, rt.get(k) if runtime else None)]
    if not terms:
        return 0
    wd, wc = lane_widths([_data_bits(*rng[t.src]) for t in terms],
                         [_coef_bits(t) for t in terms])
    return _tree_levels(max_leaves(wd, wc))


def schedule(dp: Datapath, architecture: Architecture, lanes: int = 1, *,
             runtime: bool = False) -> Schedule:
    """The cycle schedule of ``dp`` on the given architecture (see the module docstring).

    ``runtime``: every coefficient is a register (:func:`dot_terms` with slots).
    """
    check_datapath(dp)
    rt = runtime_slots(dp) if runtime else {}
    rng = node_ranges(dp, runtime=runtime)
    levels = lane_levels(dp, runtime=runtime, rng=rng) \
        if architecture is Architecture.SERIAL else 0
    mac = MAC_DEPTH + levels + _tree_levels(lanes) + 3     # ... lane sums, round, base, sat
    ready = {dp.inputs[0]: 1}
    ready.update({n.name: 1 for n in dp.states()})
    timings: dict[int, OpTiming] = {}
    slots: list[Slot] = []
    cone = _dac_cone(dp)
    order = sorted(range(len(dp.ops)), key=lambda k: (k not in cone, k))
    # The cone is closed under dependencies and the other ops keep datapath order,
    # so this order respects every dependency.
    lane_free = 1
    for k in order:
        op = dp.ops[k]
        srcs_ready = max((ready[s] for s in op_sources(op)), default=1)
        terms = dot_terms(op, dp, rt.get(k) if runtime else None) if isinstance(op, Dot) else ()
        results = {d: None for d in op_results(op)}
        if is_input_gate(op, dp):
            lat, start = 1, 0
        elif isinstance(op, (Integrate, Supervise)):
            lat, start = 2, srcs_ready
            if isinstance(op, Integrate):       # the sum a cycle before its increment
                results[op.dst] = start + 1
        elif architecture is Architecture.PARALLEL or not terms:
            lat = (2 + _tree_levels(dot_leaves(terms, rng)) + 3) if terms else 1
            start = srcs_ready
        else:
            terms = tuple(sorted(terms, key=lambda t: ready[t.src]))
            n_slot = -(-len(terms) // lanes)
            base_ready = ready[op.base] if op.base is not None else 1
            start = max([lane_free] + [ready[t.src] - i // lanes for i, t in enumerate(terms)])
            lat = n_slot + mac - 1
            # The round stage chooses the base three cycles before ``ready``.
            start = max(start, base_ready - (lat - 3))
            for i in range(n_slot * lanes):
                term = terms[i] if i < len(terms) else None
                slots.append(Slot(start + i // lanes, i % lanes, k, term, i // lanes == 0))
            lane_free = start + n_slot
        timings[k] = OpTiming(k, op.dst, start, start + lat,
                              tuple((d, r) for d, r in results.items() if r is not None))
        for d in results:
            ready[d] = timings[k].ready_of(d)
    commit = max([t.ready for t in timings.values()] + [ready[s] for _, s in dp.updates]
                 + [ready[n] for _, n in dp.outputs])
    return Schedule(architecture, lanes, tuple(timings[k] for k in range(len(dp.ops))),
                    tuple(sorted(slots, key=lambda s: (s.cycle, s.lane))),
                    ready[dp.output("dac")], ready[dp.output("accel")], commit, levels)


def _clamp(lo: int, hi: int, fmt) -> tuple[int, int]:
    """The interval of ``overflow(v, fmt, SATURATE)`` for ``v`` in ``[lo, hi]``."""
    a, b = fmt.min_code, fmt.max_code
    return (min(max(lo, a), b), max(min(hi, b), a))


def _overflowed(lo: int, hi: int, fmt, mode) -> tuple[int, int]:
    if fmt.min_code <= lo and hi <= fmt.max_code:
        return lo, hi
    if mode is Overflow.SATURATE:
        return _clamp(lo, hi, fmt)
    return fmt.min_code, fmt.max_code


def dot_sum_range(op: Dot, dp: Datapath, rng: dict, slots=None) -> tuple[int, int]:
    """The interval of a Dot's exact, aligned sum of products (``slots``: runtime coefficients)."""
    lo = hi = 0
    for t in dot_terms(op, dp, slots):
        a, b = t.product_range(*rng[t.src])
        lo, hi = lo + (a << t.shift), hi + (b << t.shift)
    return lo, hi


def op_ranges(op, dp: Datapath, rng: dict, slots=None) -> dict[str, tuple[int, int]]:
    """The intervals of an operation's results, given its operands' intervals.

    ``slots``: a Dot's runtime coefficient slots (its coefficients take any code).
    """
    dst = dp.fmt(op.dst)
    if isinstance(op, Dot):
        lo, hi = dot_sum_range(op, dp, rng, slots)
        sh = (dp.acc_frac(op) if op.srcs else 0) - dst.frac_bits
        lo, hi = shift_round(lo, sh, op.rounding), shift_round(hi, sh, op.rounding)
        if op.base is not None:
            lo, hi = lo + rng[op.base][0], hi + rng[op.base][1]
        return {op.dst: _overflowed(lo, hi, dst, op.overflow)}
    if isinstance(op, Integrate):
        (sl, sh_), (rl, rh) = rng[op.state], rng[op.src]
        lo, hi = _clamp(sl + rl, sh_ + rh, dst)
        if op.hold is not None:
            lo, hi = min(lo, rng[op.hold_value][0]), max(hi, rng[op.hold_value][1])
        return {op.dst: (lo, hi), op.delta: (lo - sh_, hi - sl)}
    if isinstance(op, Select):
        vals = [rng[v] if isinstance(v, str) else (v, v) for v in (op.a, op.b)]
        return {op.dst: (min(v[0] for v in vals), max(v[1] for v in vals))}
    if isinstance(op, Supervise):
        return {r: (dp.fmt(r).min_code, dp.fmt(r).max_code) for r in op.results}
    if isinstance(op, Gate):
        shift = dp.fmt(op.alt).frac_bits - dst.frac_bits
        alt = _clamp(shift_round(rng[op.alt][0], shift, op.rounding),
                     shift_round(rng[op.alt][1], shift, op.rounding), dst)
        return {op.dst: (min(rng[op.src][0], alt[0]), max(rng[op.src][1], alt[1]))}
    shift = dp.fmt(op.src).frac_bits - dst.frac_bits
    lo = shift_round(rng[op.src][0], shift, op.rounding)
    hi = shift_round(rng[op.src][1], shift, op.rounding)
    return {op.dst: _overflowed(lo, hi, dst, op.overflow)}


def node_ranges(dp: Datapath, max_iter: int = 64, *, runtime: bool = False
                ) -> dict[str, tuple[int, int]]:
    """The interval every node's register must hold, for any input code.

    ``runtime``: for any code of every runtime coefficient, too (each Dot's
    coefficients are registers of their slot's width).

    Operation results are in their format (saturated or wrapped), except an
    Integrate's ``delta``, which is exact; a state holds its format and
    whatever its update source can take (the bit-true model stores the
    source's value unchanged), so the states are iterated to a fixed point.

    Raises
    ------
    ValueError
        If a state's interval grows without bound (an unsaturated feedback loop).
    """
    check_datapath(dp)
    rt = runtime_slots(dp) if runtime else {}
    rng = {n.name: (n.fmt.min_code, n.fmt.max_code)
           for n in dp.nodes if n.kind in (NodeKind.INPUT, NodeKind.STATE)}
    for _ in range(max_iter):
        cur = dict(rng)
        for k, op in enumerate(dp.ops):
            cur.update(op_ranges(op, dp, cur, rt.get(k) if runtime else None))
        changed = False
        for state, src in dp.updates:
            lo, hi = min(cur[state][0], cur[src][0]), max(cur[state][1], cur[src][1])
            if (lo, hi) != rng[state]:
                rng[state], changed = (lo, hi), True
        if not changed:
            return cur
    raise ValueError("datapath: a state's range grows without bound (an update chain with "
                     "no saturating operation)")
