"""A :class:`~fbagen.fixed.datapath.Datapath` as JSON-serialisable data, and back.

The register map of a runtime build (:mod:`fbagen.export.regmap`) carries the
datapath it was built from, so ``fbagen tune`` recovers the hardware's exact
formats from the build directory alone. Every node and operation is written
field by field (enums as their values, formats as ``[int_bits, frac_bits,
signed]``); the float originals of the coefficients are not hardware and are
left out. :func:`datapath_from_record` inverts :func:`datapath_record`
exactly (floats round-trip through JSON's shortest repr).
"""

from __future__ import annotations

import dataclasses
import enum

from ..records import Document
from .datapath import (Datapath, Dot, Gate, Integrate, Node, NodeKind, NodeRole, Requant,
                       Select, Supervise)
from .qformat import Overflow, QFormat, Rounding

__all__ = ["RECORD_VERSION", "datapath_record", "datapath_from_record"]

#: Version of the record's layout.
RECORD_VERSION = 1

_OPS = {cls.__name__: cls for cls in (Dot, Integrate, Requant, Gate, Select, Supervise)}
_ENUMS = {"rounding": Rounding, "overflow": Overflow}


def _value(v):
    if isinstance(v, enum.Enum):
        return v.value
    if isinstance(v, tuple):
        return [_value(x) for x in v]
    return v


def _node(n: Node) -> dict:
    return {"name": n.name, "format": [n.fmt.int_bits, n.fmt.frac_bits, n.fmt.signed],
            "kind": n.kind.value, "unit": n.unit, "unit_name": n.unit_name,
            "role": None if n.role is None else n.role.value}


def _op(op) -> dict:
    out = {"op": type(op).__name__}
    for f in dataclasses.fields(op):
        if f.name != "float_coefs":
            out[f.name] = _value(getattr(op, f.name))
    return out


def datapath_record(dp: Datapath) -> Document:
    """``dp`` as plain data (JSON-serialisable)."""
    return {"version": RECORD_VERSION, "nodes": [_node(n) for n in dp.nodes],
            "ops": [_op(op) for op in dp.ops],
            "updates": [list(u) for u in dp.updates], "inputs": list(dp.inputs),
            "outputs": [list(o) for o in dp.outputs],
            "differences": [list(d) for d in dp.differences]}


def _op_from(d: dict):
    d = dict(d)
    cls = _OPS[d.pop("op")]
    kw = {}
    for f in dataclasses.fields(cls):
        if f.name not in d:
            continue
        v = d[f.name]
        if f.name in _ENUMS:
            v = _ENUMS[f.name](v)
        elif isinstance(v, list):
            v = tuple(v)
        kw[f.name] = v
    return cls(**kw)


def datapath_from_record(d: dict) -> Datapath:
    """The datapath of a :func:`datapath_record`.

    Raises
    ------
    ValueError
        If the record is of another version, or malformed.
    """
    if not isinstance(d, dict) or d.get("version") != RECORD_VERSION:
        raise ValueError(f"a datapath record must be version {RECORD_VERSION}, not "
                         f"{d.get('version') if isinstance(d, dict) else d!r}")
    try:
        nodes = tuple(Node(n["name"], QFormat(*n["format"]), NodeKind(n["kind"]), n["unit"],
                           n["unit_name"], None if n["role"] is None else NodeRole(n["role"]))
                      for n in d["nodes"])
        ops = tuple(_op_from(o) for o in d["ops"])
        return Datapath(nodes, ops, tuple(tuple(u) for u in d["updates"]),
                        tuple(d["inputs"]), tuple(tuple(o) for o in d["outputs"]),
                        tuple(tuple(x) for x in d["differences"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"a malformed datapath record: {exc!r}") from None
