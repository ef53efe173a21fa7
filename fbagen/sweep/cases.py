"""A sweep file's cases: the grid times the seeded draws, each with its cache key.

Draw ``i`` of every random axis comes from ``numpy.random.default_rng([seed, i])``,
so a case's values depend on its index only: they do not change with the
number of workers, the order results arrive in, or ``sweep.draws`` (raising it
adds cases and keeps the old ones, and their cache entries).
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..config.sweep import Distribution, ParamOp, RandomSpec, SweepSpec, Uncertainty

__all__ = ["Case", "expand", "design_key", "case_key", "CACHE_VERSION"]

#: Bump when a case's figures change meaning: old cache entries are then ignored.
CACHE_VERSION = 1


@dataclass(frozen=True)
class Case:
    """One sweep case.

    Attributes
    ----------
    case_id : int
        Its index, from 0, in expansion order (grid, then draws).
    draw : int
        Its Monte Carlo draw (0 without random axes).
    parameters : tuple of (key, op, value)
        The design-file overrides, in sweep-file order.
    uncertainty : tuple of (Uncertainty, float)
        The true plant's offsets (every kind, 0 when not swept).
    """

    case_id: int
    draw: int
    parameters: tuple[tuple[str, ParamOp, Any], ...]
    uncertainty: tuple[tuple[Uncertainty, float], ...]

    def offset(self, u: Uncertainty) -> float:
        """The value of uncertainty ``u`` in this case."""
        return dict(self.uncertainty)[u]


def _draw(r: RandomSpec, rng: np.random.Generator) -> float:
    if r.distribution is Distribution.UNIFORM:
        return float(rng.uniform(r.a, r.b))
    if r.distribution is Distribution.LOG_UNIFORM:
        return float(np.exp(rng.uniform(np.log(r.a), np.log(r.b))))
    if r.distribution is Distribution.NORMAL:
        return float(rng.normal(r.a, r.b))
    return float(rng.integers(int(r.a), int(r.b), endpoint=True))


def expand(spec: SweepSpec) -> list[Case]:
    """Every case of ``spec``, in case-id order."""
    axes = [*spec.parameters, *spec.uncertainties]
    grids = [a.values if a.values is not None else (None,) for a in axes]
    cases = []
    for point in itertools.product(*grids):
        for d in range(spec.draws):
            rng = np.random.default_rng([spec.seed, d])
            vals = [v if v is not None else _draw(a.random, rng) for a, v in zip(axes, point)]
            params = tuple((a.key, a.op, v) for a, v in zip(spec.parameters, vals))
            unc = {u: 0.0 for u in Uncertainty}
            for a, v in zip(spec.uncertainties, vals[len(spec.parameters):]):
                unc[a.name] = float(v)
            cases.append(Case(len(cases), d, params, tuple(unc.items())))
    return cases


def _digest(obj: Any) -> str:
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def design_key(spec: SweepSpec, case: Case) -> str:
    """The hash of a case's design: the design document and its parameters."""
    return _digest({"v": CACHE_VERSION, "design": spec.design_doc,
                    "parameters": [[k, op.value, v] for k, op, v in case.parameters]})


def case_key(spec: SweepSpec, case: Case) -> str:
    """The hash a case's result is cached under: its design, uncertainty and evaluation."""
    ev = spec.evaluate
    return _digest({"design": design_key(spec, case), "id": case.case_id,
                    "uncertainty": [[u.value, v] for u, v in case.uncertainty],
                    "evaluate": [ev.duration_s, ev.step_amplitude, ev.delay_margin_samples,
                                 ev.recovery]})
