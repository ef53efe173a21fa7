"""Typed stage results and their JSON form, in one place.

A result that crosses a module boundary is a frozen dataclass (like
python-control's ``TimeResponseData``), and :func:`jsonable` is the one
function that turns such results into the plain values of a JSON document:
``summary.json``, ``--json`` output and the files of ``fbagen build``.

A dataclass becomes an object with its fields as keys, in declaration order
(the writers sort the keys). A field made by :func:`not_in_json` is left out
of the document: data the stage carries for a later one (arrays, files) that
the document does not hold; one made by :func:`omitted_if_none` is there only
with a value. :class:`Record` gives a dataclass its
:meth:`~Record.as_json`; a result whose document names its figures otherwise
(``"DSP48E1"`` for a count of tiles) overrides it, and :func:`jsonable` uses that.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Record", "Document", "TemplateContext", "jsonable", "not_in_json",
           "omitted_if_none"]

#: A JSON document's top-level object, as a file of the output holds it (``fbagen_top.json``,
#: ``regmap.json``, ``results.json``): what :mod:`fbagen.export` writes and a later stage
#: (``monitor``, ``tune``) reads back. Results in memory are typed; a document is their
#: serialised form.
Document = dict[str, Any]

#: The variables a Jinja template renders from (``hdl_templates/``, with StrictUndefined).
TemplateContext = dict[str, Any]


_IF_SET = "only with a value"


def not_in_json(**kwargs) -> Any:
    """A :func:`dataclasses.field` that :func:`jsonable` leaves out of the document."""
    return dataclasses.field(metadata={"json": False}, **kwargs)


def omitted_if_none() -> Any:
    """A :func:`dataclasses.field`, ``None`` by default, that the document holds only when
    it has a value (a figure that only some kinds of result have)."""
    return dataclasses.field(default=None, metadata={"json": _IF_SET})


def _fields(obj) -> dict[str, Any]:
    out = {}
    for f in dataclasses.fields(obj):
        how, v = f.metadata.get("json", True), getattr(obj, f.name)
        if how is True or (how == _IF_SET and v is not None):
            out[f.name] = v
    return out


def jsonable(v: Any, *, finite: bool = True) -> Any:
    """``v`` as plain JSON values: dataclasses to objects, numpy to Python, enums to values.

    ``finite``: non-finite floats become ``None`` (valid, deterministic JSON);
    ``False`` keeps them (``json.dumps`` writes ``NaN``). Complex numbers become
    ``[real, imag]``, paths POSIX strings, tuples lists and mapping keys strings.
    """
    if dataclasses.is_dataclass(v) and not isinstance(v, type):
        own = getattr(type(v), "as_json", Record.as_json)
        if own is not Record.as_json:       # a result with its own JSON form
            return jsonable(v.as_json(), finite=finite)
        return {k: jsonable(x, finite=finite) for k, x in _fields(v).items()}
    if isinstance(v, dict):
        return {(k.value if isinstance(k, enum.Enum) else str(k)): jsonable(x, finite=finite)
                for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x, finite=finite) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist(), finite=finite)
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, enum.Enum):
        return v.value
    if isinstance(v, (np.integer, int)):
        return int(v)
    if isinstance(v, (np.floating, float)):
        return float(v) if math.isfinite(v) or not finite else None
    if isinstance(v, complex):
        return [jsonable(v.real, finite=finite), jsonable(v.imag, finite=finite)]
    if isinstance(v, Path):
        return v.as_posix()
    return v


class Record:
    """A typed result's JSON form (mix into a frozen dataclass).

    A subclass whose document names its figures otherwise overrides :meth:`as_json` and
    returns the mapping; :func:`jsonable` turns its values into JSON's, so that
    ``finite`` is honoured all the way down.
    """

    def as_json(self) -> dict[str, Any]:
        """The result as a JSON object (:func:`jsonable`)."""
        return jsonable(self)
