"""Simulation-only clock gating of the top's idle sub-instances, exact by a fixed-point argument.

The Verilated top spent ~80 % of its time evaluating the controller core's
datapath at every clock edge, although the core works ~33 of the 1000 cycles of a
sample period and holds its state for the rest. :func:`gate` gives chosen
sub-instances of the top module a clock of their own, ``gclk_<inst>``, and exports
what the harness (``hdl_templates/verilator_top.cpp.j2``) needs to decide, edge by
edge, whether that instance's edge can be left out. Only the evaluation is cut:
every pin is driven and checked at every cycle as before, and every register
outside the gated instances sees every edge.

Why skipping is exact
---------------------
The gated instance is a synchronous module: every register of it (of its own
module and of all its sub-modules, memory words included) is assigned only by
non-blocking assignments in ``always @(posedge clk)`` blocks, and everything else
in it is combinational (``assign``, ``always @*``: Amaranth has no latches), a
function of its registers and of its input ports. The parse refuses anything it
cannot read as that (another clock or edge, a blocking assignment in a clocked
block, an ``initial`` block that does more than set memory words, an instance on
another clock); a refused instance stays on ``clk``. So its state after an edge is
``F(s, i)``, with ``s`` the state and ``i`` the input ports at that edge, and
nothing else. The wrapper keeps, at
every edge the instance does get, a copy ``p`` of the state before the edge
and ``e`` of the inputs at the edge; then

* ``state_same`` (``gate_<inst>_state``): the state now equals ``p``, that is
  ``F(p, e) = p``: the last edge was a fixed point;
* ``inputs_same`` (``gate_<inst>_inputs``): the inputs now equal ``e``.

With both, the coming edge computes ``F(s, i) = F(p, e) = p = s``: it changes
no register, so leaving it out changes nothing, and the instance's
combinational outputs (functions of ``s`` and ``i``) are the same either way.
A skipped edge updates neither ``p`` nor ``e``, so the argument holds for the
next edge again; the first edge after any change of an input is evaluated.
``gate_<inst>_primed`` is low until the instance's first edge (the reset
cycle), which is never skipped. Rising together with ``clk`` in one ``eval``,
``gclk_<inst>`` is the same edge in Verilog's semantics (every ``<=`` samples
before any updates). The two ``same`` words are top-level outputs so that
Verilator evaluates ``state_same`` only when the instance's own clock fires.

The edits keep every line of the DUT in its place (the lint waivers name lines):
the instance's ``.clk(clk)`` becomes ``.clk(gclk_<inst>)`` on its line, and the
port joins the module header's last line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ...errors import DesignError

__all__ = ["GatedInstance", "Gating", "gate"]

_NAME = r"(?:\\\S+|[A-Za-z_][A-Za-z0-9_$]*)"
_MODULE = re.compile(rf"^module ({_NAME})\s*\(", re.M)
_DECL = re.compile(rf"^  (input|output|inout|wire|reg)(?: signed)?(?: \[(\d+):(\d+)\])? "
                   rf"({_NAME})\s*(?:=[^;]*)?;$")
_ALWAYS = re.compile(r"^  always @\((.*?)\)( begin)?\n", re.M)
_LHS = re.compile(rf"^\s*(?:if \(.*\)\s*)?({_NAME})\s*(?:\[.*\])?\s*<=")
_BLOCKING = re.compile(r"[^=<>!]=[^=]")
_MEMORY = re.compile(rf"^  reg(?: signed)?(?: \[(\d+):(\d+)\])? ({_NAME})\s*\[(\d+):(\d+)\];$",
                     re.M)
_INITIAL = re.compile(r"^  initial begin\n((?:    .*\n)*?)  end\n", re.M)
_MEMORY_INIT = re.compile(rf"^    ({_NAME})\s*\[\d+\] = [0-9]+'[hdb][0-9a-fA-F_]+;$")
_INSTANCE = re.compile(rf"^  ({_NAME})\s+({_NAME}) \(\n((?:    \..*\n)*)  \);$", re.M)
_CONN = re.compile(rf"^    \.({_NAME})\s*\((.*?)\s*\),?$")


@dataclass(frozen=True)
class GatedInstance:
    """One gated sub-instance of the DUT: its clock input and state words (wrapper names)."""

    name: str            # the instance name in the DUT
    clock: str           # the wrapper input that clocks it: gclk_<name>
    primed: str          # wrapper output: the instance has had its first edge
    state_same: str      # wrapper output: the state equals the copy of the last edge
    inputs_same: str     # wrapper output: the inputs equal the copy of the last edge
    flops: int           # registers in its state
    bits: int            # their bits


@dataclass(frozen=True)
class Gating:
    """The DUT's Verilog with gated instances, and the wrapper's extra ports and logic."""

    verilog: str                       # the DUT, edited (same lines)
    instances: tuple[GatedInstance, ...]
    skipped: tuple[tuple[str, str], ...]  # (instance, why) of those left on clk
    ports: tuple[tuple[str, str], ...]  # (direction, name) of the wrapper's extra ports
    body: str                          # the wrapper's extra declarations and logic


def _modules(verilog: str) -> dict[str, str]:
    """Module name (escaped names without the backslash) -> its text."""
    out = {}
    heads = list(_MODULE.finditer(verilog))
    for m in heads:
        end = verilog.find("\nendmodule", m.start())
        if end < 0:
            raise DesignError(f"module {m.group(1)} has no endmodule")
        out[_plain(m.group(1))] = verilog[m.start():end + 1]
    return out


def _plain(name: str) -> str:
    return name[1:] if name.startswith("\\") else name


def _ref(name: str) -> str:
    """A name as a Verilog identifier in a hierarchical reference: escaped, always (Amaranth
    escapes the names that are SystemVerilog keywords, such as ``sequence``)."""
    return f"\\{name} "


def _conns(text: str) -> dict[str, str]:
    """Port name -> connected expression, of an instance's connection lines."""
    out = {}
    for ln in text.splitlines():
        m = _CONN.match(ln)
        if m is None:
            raise DesignError(f"cannot read the instance connection {ln.strip()!r}")
        out[_plain(m.group(1))] = m.group(2)
    return out


def _decls(text: str) -> dict[str, tuple[str, int]]:
    out = {}
    for ln in text.splitlines():
        m = _DECL.match(ln)
        if m:
            kind, hi, lo, name = m.group(1), m.group(2), m.group(3), _plain(m.group(4))
            width = 1 if hi is None else abs(int(hi) - int(lo)) + 1
            if kind in ("input", "output", "inout") or name not in out:
                out[name] = (kind if kind in ("input", "output", "inout") else
                             out.get(name, (kind, 0))[0], width)
    return out


def _state(modules: dict[str, str], module: str, path: str) -> list[tuple[str, int]]:
    """``(hierarchical path, width)`` of every register and memory word under ``module``.

    Raises
    ------
    DesignError
        If a module in the subtree has state the gate does not model: a block clocked by
        anything but ``posedge clk``, a blocking assignment in a clocked block, an
        ``initial`` block that does more than set memory words.
    """
    text = modules.get(module)
    if text is None:
        raise DesignError(f"no module {module!r} in the Verilog")
    decls = _decls(text)
    memories = {_plain(m.group(3)): (m.group(1), m.group(2), int(m.group(4)), int(m.group(5)))
                for m in _MEMORY.finditer(text)}
    targets: list[str] = []
    for m in _ALWAYS.finditer(text):
        if m.group(1) == "*":
            continue
        if m.group(1) != "posedge clk":
            raise DesignError(f"module {module} has a block clocked by {m.group(1)}")
        rest = text[m.end():]
        body = rest[:rest.index("\n  end\n") + 1] if m.group(2) else rest[:rest.index("\n") + 1]
        for ln in body.splitlines():
            if _BLOCKING.search(ln.replace("<=", "").replace("==", "").replace("!=", "")):
                raise DesignError(f"module {module}: a blocking assignment in a clocked block")
            if "<=" in ln:
                lhs = _LHS.match(ln)
                if lhs is None:
                    raise DesignError(f"module {module}: cannot read {ln.strip()!r}")
                if _plain(lhs.group(1)) not in targets:
                    targets.append(_plain(lhs.group(1)))
    for m in _INITIAL.finditer(text):
        for ln in m.group(1).splitlines():
            init = _MEMORY_INIT.match(ln)
            if init is None or _plain(init.group(1)) not in memories:
                raise DesignError(f"module {module}: an initial block sets {ln.strip()!r}")
    if len(_INITIAL.findall(text)) != len(re.findall(r"^\s*initial\b", text, re.M)):
        raise DesignError(f"module {module}: an initial block the gate cannot read")
    out = []
    for name in targets:
        ref = f"{path}.{_ref(name)}"
        if name in memories:
            hi, lo, a, b = memories[name]
            width = 1 if hi is None else abs(int(hi) - int(lo)) + 1
            out += [(f"{ref}[{i}]", width) for i in range(min(a, b), max(a, b) + 1)]
        elif name in decls:
            out.append((ref, decls[name][1]))
        else:
            raise DesignError(f"module {module}: no declaration of register {name}")
    for inst in _INSTANCE.finditer(text):
        conns = _conns(inst.group(3))
        if conns.get("clk") != "clk":
            raise DesignError(f"instance {inst.group(2)} in {module} is not clocked by clk")
        out += _state(modules, _plain(inst.group(1)), f"{path}.{_ref(_plain(inst.group(2)))}")
    return out


def gate(verilog: str, dut: str, instances: tuple[str, ...] = ("core",),
         *, path: str = "dut") -> Gating:
    """Gate ``instances`` of module ``dut`` in ``verilog`` (the DUT's wrapper calls it ``path``).

    An instance that is missing, or whose subtree has state the argument above does not
    cover, stays on ``clk`` (every edge evaluated) and is listed in ``skipped``.

    Raises
    ------
    DesignError
        If no instance can be gated.
    """
    modules = _modules(verilog)
    top = modules.get(dut)
    if top is None:
        raise DesignError(f"no module {dut} in the Verilog")
    found = {_plain(m.group(2)): m for m in _INSTANCE.finditer(top)}
    edited = top
    gated, ports, body, skipped = [], [], [], []
    for name in instances:
        m = found.get(name)
        if m is None:
            skipped.append((name, f"module {dut} has no instance {name}"))
            continue
        module = _plain(m.group(1))
        conns = list(_conns(m.group(3)).items())
        try:
            if dict(conns).get("clk") != "clk":
                raise DesignError(f"instance {name} of {dut} is not clocked by clk")
            state = _state(modules, module, f"{path}.{_ref(name)}")
        except DesignError as exc:
            skipped.append((name, str(exc)))
            continue
        decls = _decls(modules[module])
        inputs = [(f"{path}.{_ref(name)}.{_ref(p)}", decls[p][1]) for p, _ in conns
                  if p != "clk" and decls.get(p, ("",))[0] == "input"]
        clk, tag = f"gclk_{name}", f"gate_{name}"
        inst_text = m.group(0)
        new = inst_text.replace("    .clk(clk),", f"    .clk({clk}),", 1)
        if new == inst_text:
            new = inst_text.replace("    .clk(clk)\n", f"    .clk({clk})\n", 1)
        edited = edited.replace(inst_text, new, 1)
        body.append(f"  // {name}: {len(state)} registers, {sum(w for _, w in state)} bits "
                    f"(fbagen/cosim/backends/verilator_gate.py)")
        body.append(f"  input {clk};")
        for suffix in ("primed", "state", "inputs"):
            body.append(f"  output {tag}_{suffix};")
        body.append(f"  reg {tag}_primed = 1'b0;")
        body.append(f"  always @(posedge {clk}) {tag}_primed <= 1'b1;")
        for kind, words in (("state", state), ("inputs", inputs)):
            terms = []
            for i, (ref, width) in enumerate(words):
                copy = f"{tag}_{kind[0]}{i}"
                rng = f"[{width - 1}:0] " if width > 1 else ""
                body.append(f"  reg {rng}{copy} = {width}'d0;")
                body.append(f"  always @(posedge {clk}) {copy} <= {ref};")
                terms.append(f"({copy} == {ref})")
            expr = " & ".join(terms) or "1'b1"
            body.append(f"  assign {tag}_{kind} = {expr};")
        ports += [("input", clk), *(("output", f"{tag}_{s}") for s in
                                    ("primed", "state", "inputs"))]
        gated.append(GatedInstance(name, clk, f"{tag}_primed", f"{tag}_state",
                                   f"{tag}_inputs", len(state), sum(w for _, w in state)))
    if not gated:
        raise DesignError("no instance to gate: " + "; ".join(w for _, w in skipped))
    # The new clock ports join the header on its last line: no line moves.
    head_end = edited.index(");")
    extra = "".join(f", {g.clock}" for g in gated)
    decl = "".join(f" input {g.clock};" for g in gated)
    edited = edited[:head_end] + extra + ");" + decl + edited[head_end + 2:]
    text = verilog.replace(top, edited, 1)
    return Gating(text, tuple(gated), tuple(skipped), tuple(ports), "\n".join(body) + "\n")
