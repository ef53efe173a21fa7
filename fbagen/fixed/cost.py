"""The resource model of a datapath: DSP48E1 tiles per multiply, then LUT and FF.

A DSP48E1 multiplies a 25-bit signed ``A`` port by an 18-bit signed ``B`` port.
A wider signed product is split into chunks of the wide operand: unsigned
low chunks of ``port - 1`` bits (a zero-extended chunk is a signed
``port``-bit operand) and a signed top chunk, each chunk one multiply,
summed with the shifts of their positions (exact). Yosys's ``synth_xilinx``
(``mul2dsp``) splits a ``$mul`` itself, but always puts the wider operand on
the ``A`` port and splits both: a 31-bit node times a 22-bit coefficient takes
2 x 2 = 4 tiles (:func:`yosys_tiles`). Putting the 31-bit node on the ``B``
port instead (17 + 14 bits) and the coefficient on ``A`` takes 2
(:func:`mul_plan`), and a top chunk of at most :data:`LUT_CHUNK_BITS` bits is
a constant multiplexer in LUTs rather than a tile. The HDL
(:mod:`fbagen.hdl.dsp`) builds exactly the chunks :func:`mul_plan` chooses,
so the model's tile count is the one Yosys reports; the LUT and FF figures
are a first-order model (one LUT per adder bit, one FF per register bit) that
``fbagen quantize`` and the build show next to Yosys's counts.

A coefficient ``+-2**k`` is a shift (``+-1`` a wire): no multiplier. A
coefficient's trailing zeros are a free shift, so its width is that of its
odd part.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from ..records import Record
from .chains import delay_chains
from .datapath import Datapath, Dot

__all__ = ["PORT_A", "PORT_B", "LUT_CHUNK_BITS", "MULT18_PORT", "Multiplier", "Leaf", "leaf_plan",
           "max_leaves", "lane_widths", "XC7_PRODUCT_NS", "XC7_LOGIC_SHARE", "xc7_adder_ns",
           "stage_ns", "PART_CAPACITY", "Chunk", "MulPlan",
           "signed_width", "odd_part", "yosys_tiles", "mul_plan", "free_coef_bits",
           "shift_classes", "Cost", "parallel_cost", "serial_cost",
           "MultiplyRow", "multiply_table"]

#: Signed widths of the DSP48E1 multiplier ports (Xilinx UG479, "7 Series DSP48E1 Slice").
PORT_A = 25
PORT_B = 18
#: A top chunk of at most this many bits is multiplied in LUTs (a 4-way constant mux).
LUT_CHUNK_BITS = 2
#: The signed width of both ports of the Lattice ECP5 multiplier (MULT18X18D; Lattice
#: FPGA-TN-02205, "ECP5 and ECP5-5G sysDSP Usage Guide").
MULT18_PORT = 18


class Multiplier(enum.Enum):
    """The hard multiplier the HDL splits its products for.

    The split never changes a product's value (every split is an exact
    identity), only which register holds which part of it. The cost model
    counts DSP48E1 tiles, the Xilinx figure; :func:`leaf_plan` gives the
    pipeline leaves of either.
    """

    #: Xilinx 7 series DSP48E1 (25 x 18 signed): every chunk of :func:`mul_plan` (a
    #: tile, or a few bits in LUTs) is a registered leaf (the tile's M/P register).
    DSP48E1 = "DSP48E1"
    #: Lattice ECP5 MULT18X18D (18 x 18 signed, no cascade adder that Yosys uses): both
    #: operands are split into 18-bit chunks and every chunk product is a registered leaf.
    MULT18X18D = "MULT18X18D"

#: Device capacities ``(LUT, FF, DSP48E1)``: Xilinx DS180, "7 Series FPGAs Data Sheet:
#: Overview", Table 1 (Artix-7); the temperature/voltage grade suffix (``i``, ``l``) does
#: not change them.
PART_CAPACITY: dict[str, tuple[int, int, int]] = {
    "xc7a35t": (20_800, 41_600, 90),
    "xc7a50t": (32_600, 65_200, 120),
    "xc7a75t": (47_200, 94_400, 180),
    "xc7a100t": (63_400, 126_800, 240),
    "xc7a200t": (134_600, 269_200, 740),
}


def signed_width(v: int) -> int:
    """Bits of the narrowest two's-complement word holding ``v``."""
    return (v.bit_length() if v >= 0 else (-v - 1).bit_length()) + 1


def odd_part(c: int) -> tuple[int, int]:
    """``(odd, k)`` with ``c == odd << k`` (``(0, 0)`` for 0)."""
    if c == 0:
        return 0, 0
    k = (c & -c).bit_length() - 1
    return c >> k, k


def _pieces(w: int, port: int) -> int:
    """Signed chunks of ``port`` bits a ``w``-bit signed operand splits into."""
    return 1 if w <= port else 1 + math.ceil((w - port) / (port - 1))


def yosys_tiles(a_bits: int, b_bits: int) -> int:
    """DSP48E1 tiles Yosys ``mul2dsp`` uses for one signed ``a x b`` ``$mul``.

    The wider operand goes on the 25-bit port; each is split into chunks
    (24 + 24 + ... on A, 17 + 17 + ... on B) and every pair is a tile.
    """
    a, b = max(a_bits, b_bits), min(a_bits, b_bits)
    return _pieces(a, PORT_A) * _pieces(b, PORT_B)


@dataclass(frozen=True)
class Chunk:
    """Bits ``[lo, lo + width)`` of the data operand, multiplied on their own.

    ``signed``: the top chunk (sign-extended); the others are zero-extended.
    ``dsp``: multiplied in a DSP48E1 (else a constant multiplexer in LUTs).
    """

    lo: int
    width: int
    signed: bool
    dsp: bool


@dataclass(frozen=True)
class MulPlan:
    """How one ``data x coefficient`` product is built, and what it costs.

    Attributes
    ----------
    port : int
        The DSP port the data chunks go to (:data:`PORT_A` or :data:`PORT_B`);
        0 for a shift (no multiplier).
    chunks : tuple of Chunk
    tiles : int
        DSP48E1 tiles (Yosys's count for these chunks).
    lut : int
        Model LUTs of the LUT chunks (the chunk sums are in the DSP48E1 post-adders).
    """

    data_bits: int
    coef_bits: int
    port: int
    chunks: tuple[Chunk, ...]
    tiles: int
    lut: int


def _chunks(w: int, port: int, lut_top: bool) -> tuple[Chunk, ...] | None:
    """Unsigned low chunks of ``port - 1`` bits and a signed top chunk (``None``: no such split)."""
    if w <= port:
        return None if lut_top else (Chunk(0, w, True, True),)
    if lut_top:
        n = math.ceil((w - LUT_CHUNK_BITS) / (port - 1))
        if w - n * (port - 1) < 1:
            return None
    else:
        n = math.ceil((w - port) / (port - 1))
    low = tuple(Chunk(i * (port - 1), port - 1, False, True) for i in range(n))
    return low + (Chunk(n * (port - 1), w - n * (port - 1), True, not lut_top),)


def mul_plan(data_bits: int, coef_bits: int) -> MulPlan:
    """The cheapest split of a signed ``data_bits x coef_bits`` product: tiles, then LUT.

    ``coef_bits`` is the signed width of the coefficient's odd part; 2 or less
    (``+-1``, so ``+-2**k`` overall) is a shift.
    """
    if coef_bits <= 2:
        return MulPlan(data_bits, coef_bits, 0, (Chunk(0, data_bits, True, False),), 0, 0)
    whole = (Chunk(0, data_bits, True, True),)
    best = ((yosys_tiles(data_bits, coef_bits), 0),
            MulPlan(data_bits, coef_bits, PORT_A, whole, yosys_tiles(data_bits, coef_bits), 0))
    for port in (PORT_A, PORT_B):
        for lut_top in (False, True):
            chunks = _chunks(data_bits, port, lut_top)
            if chunks is None:
                continue
            tiles = sum(yosys_tiles(c.width + (not c.signed), coef_bits)
                        for c in chunks if c.dsp)
            # The chunk sums go to the DSP48E1 post-adders (the 17-bit shift cascade,
            # the C port); a LUT chunk is a gated copy of the coefficient per bit.
            lut = sum(c.width * (coef_bits + 1) for c in chunks if not c.dsp)
            key = (tiles, lut)
            if key < best[0]:
                best = (key, MulPlan(data_bits, coef_bits, port, chunks, tiles, lut))
    return best[1]


@dataclass(frozen=True)
class Leaf:
    """One registered part of a product: ``data chunk x coefficient chunk``.

    ``coef``: the coefficient's chunk, or ``None`` for the whole coefficient.
    """

    data: Chunk
    coef: Chunk | None = None


def leaf_plan(data_bits: int, coef_bits: int, multiplier: Multiplier) -> tuple[Leaf, ...]:
    """The registered leaves of a signed ``data_bits x coef_bits`` product.

    A shift (``coef_bits <= 2``) is one leaf; on the DSP48E1 every chunk of
    :func:`mul_plan` is a leaf; on the MULT18X18D every pair of 18-bit chunks
    is a leaf. The chunk sums are then adder-tree levels of their own (Yosys
    would build them in LUTs after the DSP's output anyway, in the
    multiply's cycle).
    """
    plan = mul_plan(data_bits, coef_bits)
    if plan.port == 0 or multiplier is Multiplier.DSP48E1:
        return tuple(Leaf(c) for c in plan.chunks)
    return tuple(Leaf(d, c) for d in _chunks(data_bits, MULT18_PORT, False)
                 for c in _chunks(coef_bits, MULT18_PORT, False))


def max_leaves(data_bits: int, coef_bits: int) -> int:
    """The most leaves of a product over every :class:`Multiplier` (the schedule's count)."""
    return max(len(leaf_plan(data_bits, coef_bits, m)) for m in Multiplier)


def lane_widths(data_bits: list[int], coef_bits: list[int]) -> tuple[int, int]:
    """``(data, coefficient)`` widths of a serial lane's multiplier for these terms.

    The coefficient takes every bit the multiplier holds for free
    (:func:`free_coef_bits`), and the data as many bits as it holds for no more
    tiles or LUTs: the lane's operands are pre-shifted into them (exact).
    """
    wd, wc = max(data_bits), max(max(coef_bits), 3)
    free = free_coef_bits(wd, wc)
    base = mul_plan(wd, free)
    wmax = wd
    while wmax < 2 * PORT_A and (mul_plan(wmax + 1, free).tiles, mul_plan(wmax + 1, free).lut) \
            <= (base.tiles, base.lut):
        wmax += 1
    return wmax, free


def free_coef_bits(data_bits: int, coef_bits: int) -> int:
    """The widest coefficient a ``data_bits x coef_bits`` multiplier takes for no more tiles."""
    tiles = mul_plan(data_bits, coef_bits).tiles
    w = coef_bits
    while w < 2 * PORT_A and mul_plan(data_bits, w + 1).tiles <= tiles:
        w += 1
    return w


def shift_classes(terms: list[tuple[int, int]]) -> dict[tuple[int, int], int]:
    """The fewest shifts that serve terms ``(shift, spare)``; ``{term: its class shift}``.

    A term may use any class ``c`` with ``shift - spare <= c <= shift``: its
    coefficient is pre-shifted by ``shift - c`` bits (exact), which its spare
    coefficient bits hold. Stabbing the intervals at their right ends, in
    order of the right end, gives the fewest classes.
    """
    points: list[int] = []
    for s, sp in sorted(set(terms), key=lambda t: (t[0], -t[1])):
        if not points or points[-1] < s - sp:
            points.append(s)
    return {(s, sp): max(p for p in points if s - sp <= p <= s) for s, sp in set(terms)}


@dataclass(frozen=True)
class Cost(Record):
    """Model resources of a core: DSP48E1 tiles, then LUT and FF."""

    tiles: int
    lut: int
    ff: int
    multipliers: int

    def as_json(self) -> dict[str, int]:
        """The JSON form: the counts under the names of the parts' resources."""
        return {"DSP48E1": self.tiles, "LUT": self.lut, "FF": self.ff,
                "multipliers": self.multipliers}


def _terms(op: Dot, dp: Datapath):
    """``(src, odd coefficient, its width, data width)`` of every non-zero product."""
    for src, c in zip(op.srcs, op.coefs):
        if c:
            odd, _ = odd_part(int(c))
            yield src, odd, signed_width(odd), dp.fmt(src).width


@dataclass(frozen=True)
class MultiplyRow(Record):
    """One product of the datapath: its data and coefficient widths, its DSP48E1 tiles and the
    data operand's port (0: the 25-bit A port)."""

    node: str
    source: str
    data_bits: int
    coef_bits: int
    tiles: int
    data_port: int


def multiply_table(dp: Datapath, naive: bool = False) -> tuple[MultiplyRow, ...]:
    """One row per product: its data and coefficient widths and its tiles.

    ``naive``: the tiles Yosys uses for a plain ``$mul`` of the full
    coefficient code (the core before :mod:`fbagen.hdl.dsp`).
    """
    rows = []
    for op in dp.ops:
        if not isinstance(op, Dot):
            continue
        for src, c in zip(op.srcs, op.coefs):
            if not c:
                continue
            odd, _ = odd_part(int(c))
            wd, wc = dp.fmt(src).width, signed_width(odd)
            if naive:
                tiles = 0 if abs(odd) == 1 else yosys_tiles(wd, signed_width(int(c)))
                port = 0
            else:
                plan = mul_plan(wd, wc)
                tiles, port = plan.tiles, plan.port
            rows.append(MultiplyRow(op.dst, src, wd, wc, tiles, port))
    return tuple(rows)


def _spans(op: Dot, dp: Datapath) -> list[tuple[int, int]]:
    """Bit span ``[lo, hi)`` of every aligned product of a Dot (below ``lo`` it is zero)."""
    acc = dp.acc_frac(op) if op.srcs else 0
    out = []
    for src, c, cf in zip(op.srcs, op.coefs, op.coef_fracs):
        if c:
            odd, k = odd_part(int(c))
            lo = acc - dp.fmt(src).frac_bits - cf + k
            out.append((lo, lo + dp.fmt(src).width + signed_width(odd) - 1))
    return out


def _coef_widths(op: Dot) -> list[int]:
    """Signed widths of the odd parts of a Dot's non-zero coefficients."""
    return [signed_width(odd_part(int(c))[0]) for c in op.coefs if c]


def _tree_luts(spans: list[tuple[int, int]]) -> tuple[int, tuple[int, int]]:
    """LUTs of the pairwise adder tree (one per bit where both operands have bits)."""
    lut, level = 0, list(spans)
    while len(level) > 1:
        nxt = []
        for i in range(0, len(level) - 1, 2):
            (a0, a1), (b0, b1) = level[i], level[i + 1]
            lut += max(a1, b1) - max(a0, b0) + 1
            nxt.append((min(a0, b0), max(a1, b1) + 1))
        if len(level) % 2:
            nxt.append(level[-1])
        level = nxt
    return lut, (level[0] if level else (0, 1))


def _finish_luts(op: Dot, dp: Datapath, span: tuple[int, int]) -> int:
    """Rounding adder, tie detection, the base adder and the saturation of one Dot."""
    dst = dp.fmt(op.dst)
    drop = (dp.acc_frac(op) if op.srcs else 0) - dst.frac_bits
    kept = max(span[1] - max(drop, span[0]), 1)
    return kept + max(drop, 0) // 6 + (dst.width if op.base else 0) + kept // 3 + dst.width


def _other_luts(dp: Datapath) -> int:
    """Integrate, Requant and the status word: a few adders and comparators each."""
    return sum(3 * dp.fmt(op.dst).width for op in dp.ops if not isinstance(op, Dot)) + 40


def parallel_cost(dp: Datapath, naive: bool = False) -> Cost:
    """The parallel core: one multiplier per distinct ``(source, coefficient)`` product."""
    seen: dict = {}
    lut = ff = 0
    for op in dp.ops:
        if not isinstance(op, Dot):
            continue
        terms = list(_terms(op, dp))
        for src, odd, wc, wd in terms:
            key = (src, abs(odd))
            if key in seen:
                continue
            if naive:
                c = next(int(c) for s, c in zip(op.srcs, op.coefs) if s == src)
                seen[key] = (0 if abs(odd) == 1 else yosys_tiles(wd, signed_width(c)), 0)
            else:
                plan = mul_plan(wd, wc)
                seen[key] = (plan.tiles, plan.lut)
            ff += wd + wc
        spans = _spans(op, dp)
        tree, span = _tree_luts(spans)
        # pipeline registers after every tree level, and the destination register
        lut += tree + _finish_luts(op, dp, span)
        ff += tree + dp.fmt(op.dst).width
    tiles = sum(t for t, _ in seen.values())
    lut += sum(x for _, x in seen.values())
    mults = sum(1 for t, _ in seen.values() if t)
    return Cost(tiles, lut + _other_luts(dp), ff + sum(n.fmt.width for n in dp.nodes), mults)


def serial_cost(dp: Datapath, lanes: int = 1, naive: bool = False) -> Cost:
    """The serial core: ``lanes`` multipliers as wide as the widest operand and coefficient."""
    terms = [t for op in dp.ops if isinstance(op, Dot) for t in _terms(op, dp)]
    if not terms:
        return Cost(0, 0, sum(n.fmt.width for n in dp.nodes), 0)
    wd = max(t[3] for t in terms)
    if naive:
        wc = max(signed_width(int(c)) for op in dp.ops if isinstance(op, Dot)
                 for c in op.coefs if c)
        tiles, mlut = yosys_tiles(wd, wc), 0
    else:
        wc = max(t[2] for t in terms)
        plan = mul_plan(wd, max(wc, 3))
        tiles, mlut = plan.tiles, plan.lut
    # A delay chain in distributed RAM (fbagen.fixed.chains) is one operand input;
    # its words are RAM32M (6 bits of 32 rows in 4 LUTs) or RAM64M (3 of 64), per lane.
    chains = delay_chains(dp, lanes)
    key = {x: c.key for c in chains for x in c.members}
    sources = len({key.get(t[0], t[0]) for t in terms})
    ram_lut = sum(4 * math.ceil(dp.fmt(c.head).width / (6 if c.depth <= 32 else 3))
                  for c in chains)
    ram_ff = sum(dp.fmt(x).width for c in chains for x in c.members)
    dots = [op for op in dp.ops if isinstance(op, Dot) and _spans(op, dp)]
    spans = {id(op): _tree_luts(_spans(op, dp))[1] for op in dots}
    lo = min(sp[0] for sp in spans.values())
    acc = max(sp[1] for sp in spans.values()) - lo + 1
    free = free_coef_bits(wd, max(wc, 3))
    shifts = len(set(shift_classes([(sp_lo, free - w) for op in dots
                                    for (sp_lo, _), w in zip(_spans(op, dp), _coef_widths(op))
                                    ]).values()))
    prod = wd + wc
    # One output stage serves every Dot (fbagen.hdl.serial): the widest Dot's
    # rounding and saturation, and a multiplexer of the bases.
    finish = max(_finish_luts(op, dp, spans[id(op)]) for op in dots) + \
        max(dp.fmt(op.dst).width for op in dots)
    # operand multiplexer (a LUT6 selects 4 inputs), coefficient ROM, the shift
    # multiplexer, the accumulator, and the shared rounding and saturation
    lut = lanes * (mlut + wd * math.ceil(sources / 4) + wc * 2 + ram_lut
                   + (prod + 20) * math.ceil(shifts / 4) + acc) + finish + _other_luts(dp)
    ff = lanes * (2 * wd + 2 * wc + prod + acc) + sum(n.fmt.width for n in dp.nodes) - ram_ff
    return Cost(lanes * tiles, lut, ff, lanes)


#: The slowest multiply stage of the pipelined cores in Yosys's xc7 timing arcs
#: (``cells_sim.v``, logic only): a product on two cascaded DSP48E1 tiles with their input
#: registers, CLK->PCOUT 3.194 ns + PCIN->P 1.025 ns (measured on the hardware example).
XC7_PRODUCT_NS = 4.219
#: The share of the clock period a core's xc7 logic-only path may take: the rest is left for
#: the routing the estimate does not count (about as much again on a 7-series part).
XC7_LOGIC_SHARE = 0.5


def xc7_adder_ns(bits: int) -> float:
    """A ``bits``-wide CARRY4 adder between registers in Yosys's xc7 arcs: a LUT and the first
    carry (0.53 ns), 0.114 ns per further 4 bits, the last sum (0.334 ns)."""
    return 0.53 + 0.114 * max(math.ceil(bits / 4) - 1, 0) + 0.334


def stage_ns(dp: Datapath, serial: bool, lanes: int = 1) -> float:
    """The model's longest register-to-register path of a pipelined core (xc7, logic only).

    Every stage holds one multiply or one adder (:mod:`fbagen.hdl.schedule`), so
    the path is the slower of a product (:data:`XC7_PRODUCT_NS`) and the widest
    adder: a Dot's aligned sum (its accumulator, on a serial lane).
    """
    dots = [op for op in dp.ops if isinstance(op, Dot) and _spans(op, dp)]
    if not dots:
        return 0.0
    bits = max(hi - lo + 1 for op in dots for lo, hi in [_tree_luts(_spans(op, dp))[1]])
    if serial and lanes > 1:
        bits += math.ceil(math.log2(lanes))
    return max(XC7_PRODUCT_NS, xc7_adder_ns(bits))
