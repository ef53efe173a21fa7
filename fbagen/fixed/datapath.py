"""The one description of the integer controller datapath.

A :class:`Datapath` is a list of operations over named nodes, each with a
:class:`~fbagen.fixed.qformat.QFormat`. Per sample, the operations run in
order, reading the input, the states (as they were at the start of the
sample) and nodes computed earlier; then every state takes its update. The
bit-true model (:mod:`fbagen.fixed.bittrue`) executes this list on integers,
the linear interpreter (:mod:`fbagen.fixed.linear`) executes it on reals with
injected rounding errors for the analysis, and the HDL generator translates it.

Rounding and overflow are never re-implemented here: the semantics of every
operation are written in terms of :func:`~fbagen.fixed.qformat.shift_round`
and :func:`~fbagen.fixed.qformat.overflow`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from .qformat import Overflow, QFormat, Rounding

__all__ = ["NodeKind", "NodeRole", "Node", "Dot", "Integrate", "Requant", "Gate", "Select",
           "Supervise", "LockState", "Op", "Datapath", "op_sources", "op_results",
           "node_readers"]


class NodeKind(enum.Enum):
    """Role of a node in the datapath."""

    INPUT = "input"      #: the ADC code
    STATE = "state"      #: a register that holds its value across samples
    COMB = "comb"        #: computed within a sample


class NodeRole(enum.Enum):
    """What a node is in the controller (how the analysis finds it, never by name)."""

    ADC = "adc"                          #: the ADC code
    MEASUREMENT = "measurement"          #: the ADC code the controller uses (gated at the rails)
    ESTIMATE = "estimate"                #: an observer state (X, X', mu1 predicted)
    ESTIMATE_NEXT = "estimate_next"      #: its update
    BUFFER = "buffer"                    #: a delay-buffer slot (a past increment)
    INCREMENT = "increment"              #: the new increment dU = T0 U_hat
    INTEGRATOR = "integrator"            #: U(k - 1)
    INTEGRATOR_NEXT = "integrator_next"  #: U(k), saturated at the DAC range
    APPLIED_INCREMENT = "applied"        #: U(k) - U(k - 1), what the buffer records
    DAC = "dac"                          #: the DAC code
    ACCEL = "accel"                      #: the measured-acceleration word
    ESTIMATE_INIT = "estimate_init"      #: an observer state re-initialised from the measurement
    LOCK_STATE = "lock_state"            #: the supervisor's state (:class:`LockState`)
    LOSSES = "losses"                    #: the loss-of-lock counter
    DAC_HISTORY = "dac_history"          #: a past DAC code D(k - d), a delay-line slot
    DIFFERENCE = "difference"            #: a state ``a - b`` kept for the rows that read both


class LockState(enum.IntEnum):
    """The lock supervisor's states (the code of its state register)."""

    LOCKED = 0    #: the linear controller runs
    ACQUIRE = 1   #: the coil is held, the observer follows the measurement, waiting to engage


@dataclass(frozen=True)
class Node:
    """A named value: ``physical = code * 2**-fmt.frac_bits * unit``."""

    name: str
    fmt: QFormat
    kind: NodeKind
    unit: float
    unit_name: str
    role: NodeRole | None = None


@dataclass(frozen=True)
class Dot:
    """``dst = overflow(base + shift_round(sum(c_i * src_i), ...), dst.fmt)``.

    Each product ``c_i * src_i`` carries ``f_src_i + coef_fracs[i]`` fraction
    bits; the products are aligned (left-shifted, exact) to the largest of
    these, ``F``, summed exactly, and the sum is rounded once to the
    destination's fraction. ``base`` (the delta form ``x' = x + ...``) has the
    destination's format and is added exactly after the rounding.

    Attributes
    ----------
    coefs : tuple of int
        Integer coefficients; ``coefs[i] * 2**-coef_fracs[i]`` is the
        coefficient in destination units per source unit.
    coef_fracs : tuple of int
        Per-coefficient fraction bits (a per-term exponent: a free shift in
        hardware).
    coef_bits : int
        Signed width every coefficient fits (the multiplier's coefficient port).
    """

    dst: str
    srcs: tuple[str, ...]
    coefs: tuple[int, ...]
    coef_fracs: tuple[int, ...]
    coef_bits: int
    base: str | None
    rounding: Rounding
    overflow: Overflow
    float_coefs: tuple[float, ...] = field(default=(), compare=False)


@dataclass(frozen=True)
class Integrate:
    """The integrator with anti-windup: ``dst = sat(state + src)``, ``delta = dst - state``.

    ``src`` and ``state`` share ``dst``'s fraction; saturation is at ``dst``'s
    format, which is the DAC range at the integrator's resolution. With
    ``hold``, ``dst = hold_value`` (no saturation event) while the node
    ``hold`` is non-zero; ``delta`` is then the increment actually applied.
    """

    dst: str
    state: str
    src: str
    delta: str
    hold: str | None = None
    hold_value: str | None = None


@dataclass(frozen=True)
class Requant:
    """``dst = overflow(shift_round(src, f_src - f_dst), dst.fmt)``."""

    dst: str
    src: str
    rounding: Rounding
    overflow: Overflow


@dataclass(frozen=True)
class Gate:
    """Measurement gating: a code at a rail of its converter is not a measurement.

    ``railed = src <= src.min_code + margin or src >= src.max_code - margin``;
    ``dst = overflow(shift_round(alt, f_alt - f_dst), dst.fmt, SATURATE)`` (the
    prediction) when railed, else ``dst = src``. ``dst`` has ``src``'s format.
    The operation's hit (its status flag and the event counter) is ``railed``.
    A gate that reads only the input and states is evaluated as the input is
    registered (no latency in the core).
    """

    dst: str
    src: str
    alt: str
    margin: int
    rounding: Rounding


@dataclass(frozen=True)
class Select:
    """``dst = a if cond != 0 else b``; ``a`` and ``b`` are nodes in ``dst``'s format or codes."""

    dst: str
    cond: str
    a: str | int
    b: str | int


@dataclass(frozen=True)
class Supervise:
    """One step of the lock supervisor: a two-state machine over integer counters.

    From this sample's facts, with ``railed`` as in :class:`Gate` (the code
    within ``margin`` of a rail of ``adc``'s format) and ``saturated`` the node
    ``dac_src`` at a rail of its format::

        LOCKED:  count' = min(count + 1, detect) if saturated else 0
                 lost when count' == detect: state' = ACQUIRE, count' = 0,
                 losses' = min(losses + 1, losses.max_code)
                 else, when not saturated:
                 u_hold' = u_hold + ((u - u_hold) >> ema_shift)
        ACQUIRE: count' = min(count + 1, hold_min)
                 engage when count' == hold_min, not railed and |adc| <= engage_codes:
                 state' = LOCKED, count' = 0
        hold = state'  (1: the observer is re-initialised from the measurement)

    A railed ADC alone is not a loss of lock: the :class:`Gate` predicts
    through it; a DAC saturated for ``detect`` samples is.
    Every other register keeps its value. ``u_hold`` (the slow average of the
    integrator while locked, in its format) is what the coil holds in ACQUIRE.
    Its status flag (and one event of the counter) is a loss of lock.
    """

    adc: str
    dac_src: str
    u: str
    state: str
    count: str
    losses: str
    u_hold: str
    state_next: str
    count_next: str
    losses_next: str
    u_hold_next: str
    hold: str
    margin: int
    detect: int
    hold_min: int
    engage_codes: int
    ema_shift: int

    @property
    def dst(self) -> str:
        """Its first result, the next state (the name the schedule and the analysis use)."""
        return self.state_next

    @property
    def results(self) -> tuple[str, ...]:
        """The nodes it writes."""
        return (self.state_next, self.count_next, self.losses_next, self.u_hold_next, self.hold)

    @property
    def sources(self) -> tuple[str, ...]:
        """The nodes it reads."""
        return (self.adc, self.dac_src, self.u, self.state, self.count, self.losses,
                self.u_hold)


Op = Dot | Integrate | Requant | Gate | Select | Supervise


def op_sources(op) -> tuple[str, ...]:
    """Every node an operation reads."""
    if isinstance(op, Dot):
        return tuple(op.srcs) + ((op.base,) if op.base is not None else ())
    if isinstance(op, Integrate):
        hold = (op.hold, op.hold_value) if op.hold is not None else ()
        return (op.state, op.src) + hold
    if isinstance(op, Gate):
        return (op.src, op.alt)
    if isinstance(op, Select):
        return (op.cond,) + tuple(v for v in (op.a, op.b) if isinstance(v, str))
    if isinstance(op, Supervise):
        return op.sources
    return (op.src,)


def node_readers(dp: "Datapath", node: str, *, updates: bool = True) -> int:
    """How many things read ``node``: operations, outputs and (``updates``) state updates."""
    return (sum(node in op_sources(op) for op in dp.ops)
            + sum(n == node for _, n in dp.outputs)
            + (sum(src == node for _, src in dp.updates) if updates else 0))


def op_results(op) -> tuple[str, ...]:
    """Every node an operation writes."""
    if isinstance(op, Supervise):
        return op.results
    return (op.dst, op.delta) if isinstance(op, Integrate) else (op.dst,)


@dataclass(frozen=True)
class Datapath:
    """Nodes, the operations of one sample, and the state updates.

    Attributes
    ----------
    nodes : tuple of Node
    ops : tuple of Op
        Executed in order each sample.
    updates : tuple of (state, source)
        At the end of the sample every ``state`` takes the value of ``source``
        (simultaneously); the delay buffer is a chain of such updates.
    inputs : tuple of str
        The ADC-code node(s).
    outputs : dict-like tuple of (role, node)
        ``("dac", ...)``, ``("accel", ...)``.
    differences : tuple of (str, str, str)
        ``(d, a, b)``: the state ``d`` (role :attr:`NodeRole.DIFFERENCE`) is always
        ``a - b`` (in its format; it is updated from their next values).
    """

    nodes: tuple[Node, ...]
    ops: tuple[Op, ...]
    updates: tuple[tuple[str, str], ...]
    inputs: tuple[str, ...]
    outputs: tuple[tuple[str, str], ...]
    differences: tuple[tuple[str, str, str], ...] = ()

    def consistent(self, state: dict[str, int]) -> dict[str, int]:
        """``state`` (codes) with every difference state set from its two states."""
        out = dict(state)
        for d, a, b in self.differences:
            f = self.fmt(d).frac_bits
            out[d] = (out[a] << (f - self.fmt(a).frac_bits)) - \
                (out[b] << (f - self.fmt(b).frac_bits))
        return out

    def node(self, name: str) -> Node:
        """The node called ``name``."""
        for n in self.nodes:
            if n.name == name:
                return n
        raise KeyError(name)

    def fmt(self, name: str) -> QFormat:
        """The format of a node."""
        return self.node(name).fmt

    def with_role(self, role: NodeRole) -> tuple[str, ...]:
        """Names of the nodes with a role, in declaration order."""
        return tuple(n.name for n in self.nodes if n.role is role)

    def the(self, role: NodeRole) -> str:
        """The one node with a role (``ValueError`` if there is not exactly one)."""
        names = self.with_role(role)
        if len(names) != 1:
            raise ValueError(f"datapath has {len(names)} nodes with role {role.value!r}, not 1")
        return names[0]

    def states(self) -> tuple[Node, ...]:
        """The state nodes, in declaration order."""
        return tuple(n for n in self.nodes if n.kind is NodeKind.STATE)

    def output(self, role: str) -> str:
        """The node that carries an output role (``"dac"``, ``"accel"``)."""
        return dict(self.outputs)[role]

    def saturating_ops(self) -> tuple[str, ...]:
        """Nodes whose operation can hit its range (for the status flags), in op order.

        A :class:`Gate`'s flag is its source at a rail; :class:`Supervise`'s is
        a loss of lock (each loss is one event of the counter); a
        :class:`Select` never saturates.
        """
        return tuple(self.ops[k].dst for k in self.flag_ops())

    def flag_ops(self) -> tuple[int, ...]:
        """Indices of the operations with a status flag (:meth:`saturating_ops`), in op order.

        Not a :class:`Select`, nor the re-initial values of the estimates
        (used only while acquiring; they carry no status event), nor the update of
        a difference state (exact and within its format by construction).
        """
        upd = dict(self.updates)
        exact = {upd[d] for d, _, _ in self.differences}
        return tuple(k for k, op in enumerate(self.ops)
                     if not isinstance(op, Select) and op.dst not in exact
                     and self.node(op.dst).role is not NodeRole.ESTIMATE_INIT)

    def acc_frac(self, op: Dot) -> int:
        """Fraction bits of a :class:`Dot`'s accumulator."""
        return max(self.fmt(s).frac_bits + cf for s, cf in zip(op.srcs, op.coef_fracs))

    def is_exact(self, op: Dot) -> bool:
        """Whether a :class:`Dot` never rounds: no product has a bit below the destination's LSB.

        (E.g. a difference of two nodes with at most the destination's fraction bits.)
        """
        f = self.fmt(op.dst).frac_bits
        for s, c, cf in zip(op.srcs, op.coefs, op.coef_fracs):
            c = int(c)
            if c and self.fmt(s).frac_bits + cf - ((c & -c).bit_length() - 1) > f:
                return False
        return True
