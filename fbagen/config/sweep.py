"""The sweep file: which design-file keys and plant uncertainties ``fbagen sweep`` varies.

A sweep file has up to four parts (every key optional unless said)::

    [sweep]
    draws = 64            # Monte Carlo draws (required with a random axis)
    seed = 1              # the draws' seed

    [evaluate]
    duration_s = 0.02     # the bit-true closed-loop step run of each case
    step_amplitude = 2.5  # default: the design file's analysis.step_amplitude
    delay_margin_samples = 3   # the largest delay offset searched; 0: skip the search
    recovery = true       # a small subset of the overload grid per case (recovery_ms)

    [[parameter]]         # a design-file key
    key = "mpc.q_state"
    op = "scale"          # "set" (default: the value replaces the file's) or "scale"
    values = [1.0, 0.1]   # a grid axis ...
    # random = { distribution = "log_uniform", low = 0.01, high = 1.0 }   # ... or draws

    [[uncertainty]]       # the true plant differs from the design plant
    name = "delay_samples"   # or natural_frequency_pct, damping_pct, gain_pct
    random = { distribution = "uniform", low = -2.0, high = 2.0 }

The cases are the Cartesian product of every grid axis (parameters first, in
file order) times ``draws``; every draw samples all random axes. Only the
loader of this module and the CLI read TOML; errors name the key, what is
wrong and what is allowed, like a design file's.
"""

from __future__ import annotations

import copy
import enum
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ConfigError
from .loader import parse_config
from .schema import DesignConfig
from .table import Table, TomlTable, is_finite, read_toml, show

__all__ = ["ParamOp", "Uncertainty", "Distribution", "RandomSpec", "ParameterAxis",
           "UncertaintyAxis", "EvaluateSpec", "SweepSpec", "parse_sweep", "load_sweep",
           "override", "MAX_CASES"]

#: The most cases one sweep file may declare.
MAX_CASES = 100_000


class ParamOp(str, enum.Enum):
    """How a parameter value applies to the design file's key."""

    SET = "set"        # replaces it
    SCALE = "scale"    # multiplies it (a number, or every number of a list)


class Uncertainty(str, enum.Enum):
    """How the true plant differs from the design plant."""

    DELAY_SAMPLES = "delay_samples"                  # true delay - design delay, samples
    NATURAL_FREQUENCY_PCT = "natural_frequency_pct"  # sqrt(K/M), damping ratio kept
    DAMPING_PCT = "damping_pct"                      # damping ratio
    GAIN_PCT = "gain_pct"                            # 1/M: the transfer function's numerator

    @property
    def is_pct(self) -> bool:
        """Whether values are percent changes (which must stay above -100)."""
        return self is not Uncertainty.DELAY_SAMPLES


class Distribution(str, enum.Enum):
    """The random draws of an axis."""

    UNIFORM = "uniform"            # low, high
    LOG_UNIFORM = "log_uniform"    # low, high > 0
    NORMAL = "normal"              # mean, std
    INTEGERS = "integers"          # low .. high inclusive, integers


@dataclass(frozen=True)
class RandomSpec:
    """A random axis: ``distribution`` with ``a, b`` (low/high or mean/std)."""

    distribution: Distribution
    a: float
    b: float

    @property
    def support(self) -> tuple[float, float]:
        """The smallest and largest value a draw can take."""
        if self.distribution is Distribution.NORMAL:
            return (-math.inf, math.inf) if self.b > 0 else (self.a, self.a)
        return self.a, self.b


@dataclass(frozen=True)
class ParameterAxis:
    """A design-file key, varied over ``values`` (a grid) or ``random`` draws."""

    key: str
    op: ParamOp
    values: tuple[Any, ...] | None
    random: RandomSpec | None

    @property
    def column(self) -> str:
        """Its column in the results (``scale:mpc.q_state``, ``set:observer.mu_step_std``)."""
        return f"{self.op.value}:{self.key}"


@dataclass(frozen=True)
class UncertaintyAxis:
    """A plant uncertainty, over ``values`` (a grid) or ``random`` draws."""

    name: Uncertainty
    values: tuple[float, ...] | None
    random: RandomSpec | None


@dataclass(frozen=True)
class EvaluateSpec:
    """What each case runs: the bit-true step and the delay-margin search."""

    duration_s: float = 0.02
    step_amplitude: float | None = None        # None: the design file's
    delay_margin_samples: int = 3
    recovery: bool = True                      # the overload subset (fbagen.sweep.evaluate)


@dataclass(frozen=True, eq=False)
class SweepSpec:
    """A validated sweep file, with the design document it varies.

    ``design_doc`` is the design file's parsed TOML (never mutated), so each
    case can apply its parameters and run the design file's own validation.
    """

    parameters: tuple[ParameterAxis, ...]
    uncertainties: tuple[UncertaintyAxis, ...]
    draws: int
    seed: int
    evaluate: EvaluateSpec
    design_doc: dict
    design_name: str
    base_dir: Path
    sweep_name: str

    @property
    def has_random(self) -> bool:
        """Whether any axis is drawn at random."""
        return any(a.random is not None for a in (*self.parameters, *self.uncertainties))

    @property
    def n_cases(self) -> int:
        """Grid points times draws."""
        n = self.draws
        for a in (*self.parameters, *self.uncertainties):
            if a.values is not None:
                n *= len(a.values)
        return n


# --------------------------------------------------------------------- parameters

def _lookup(doc: dict, key: str) -> tuple[dict, str] | None:
    """The table holding ``key`` (``a.b.c``) in ``doc`` and the last name; None if a
    table on the way is missing or is not a table."""
    parts = key.split(".")
    t = doc
    for p in parts[:-1]:
        t = t.get(p) if isinstance(t, dict) else None
        if not isinstance(t, dict):
            return None
    return t, parts[-1]


def _scaled(v: Any, s: float) -> Any:
    if isinstance(v, list):
        return [_scaled(x, s) for x in v]
    return v * s


def override(doc: TomlTable, key: str, op: ParamOp, value: Any) -> TomlTable:
    """A copy of the design document ``doc`` with ``key`` set to or scaled by ``value``."""
    out = copy.deepcopy(doc)
    where = _lookup(out, key)
    if where is None:        # checked when the sweep file is loaded
        raise ConfigError(f"{key} is not a key of the design file")
    t, last = where
    t[last] = value if op is ParamOp.SET else _scaled(t[last], float(value))
    return out


def _scalable(v: Any) -> bool:
    if isinstance(v, list):
        return bool(v) and all(_scalable(x) for x in v)
    return is_finite(v)


def _random(t: Table, k: str) -> RandomSpec:
    r = t.table(k)
    names = [d.value for d in Distribution]
    dist = Distribution(r.string("distribution", choices=names))
    if dist is Distribution.NORMAL:
        a, b = r.number("mean"), r.number("std", nonneg=True)
    else:
        a, b = r.number("low"), r.number("high")
        if not a <= b:
            raise ConfigError(f"{r.key('high')} must be at least {r.key('low')} ({a:g}), "
                              f"not {show(b)}")
        if dist is Distribution.LOG_UNIFORM and not a > 0:
            raise ConfigError(f"{r.key('low')} must be positive for a log_uniform draw, "
                              f"not {show(a)}")
        if dist is Distribution.INTEGERS and not (a.is_integer() and b.is_integer()):
            raise ConfigError(f"{r.key('low')} and {r.key('high')} must be integers for "
                              f"integers draws, not {show(a)} and {show(b)}")
    r.finish()
    return RandomSpec(dist, a, b)


def _values_or_random(t: Table, numeric: bool) -> tuple[tuple | None, RandomSpec | None]:
    if t.has("values") == t.has("random"):
        t.used.update(("values", "random"))
        raise ConfigError(f"{t.path} must give either {t.key('values')} (a grid) or "
                          f"{t.key('random')} (draws), not "
                          + ("both" if t.has("values") else "neither"))
    if t.has("random"):
        return None, _random(t, "random")
    if numeric:
        return tuple(float(x) for x in t.vector("values", what="a non-empty list of numbers")), \
            None
    v = t.get("values")
    if not isinstance(v, list) or not v:
        raise t.error("values", "a non-empty list of values for the key", v)
    return tuple(v), None


def _check_value(doc: dict, base_dir: Path, name: str, ax: ParameterAxis, where: str,
                 value: Any) -> None:
    """Refuse a grid value the design file's own validation refuses."""
    try:
        parse_config(override(doc, ax.key, ax.op, value), base_dir, name)
    except ConfigError as exc:
        raise ConfigError(f"{where} = {show(value)} makes the design file invalid: "
                          f"{exc}") from None


def _parameter(t: Table, doc: dict, base_dir: Path, name: str) -> ParameterAxis:
    key = t.string("key", what='a dotted design-file key like "mpc.q_state"')
    op = ParamOp(t.string("op", "set", choices=[o.value for o in ParamOp]))
    where = _lookup(doc, key)
    exists = where is not None and where[1] in where[0]
    if where is None or (op is ParamOp.SCALE and not exists):
        raise ConfigError(f"{t.key('key')} must name a key of the design file"
                          + (" (op = \"scale\" multiplies its value)" if where else "")
                          + f", not {show(key)}")
    if key.split(".")[0] == "scenario":
        raise ConfigError(f"{t.key('key')} must name a key outside [[scenario]], not {show(key)}")
    if op is ParamOp.SCALE and not _scalable(where[0][where[1]]):
        raise ConfigError(f"{t.key('key')} must name a number or a list of numbers for "
                          f"op = \"scale\", not {show(key)} (= {show(where[0][where[1]])})")
    values, rnd = _values_or_random(t, numeric=op is ParamOp.SCALE)
    t.finish()
    ax = ParameterAxis(key, op, values, rnd)
    if values is not None:
        for j, v in enumerate(values):
            _check_value(doc, base_dir, name, ax, f"{t.key('values')}[{j}]", v)
    return ax    # a random value the design file refuses is that case's refusal


def _uncertainty(t: Table) -> UncertaintyAxis:
    names = [u.value for u in Uncertainty]
    name = Uncertainty(t.string("name", choices=names))
    values, rnd = _values_or_random(t, numeric=True)
    t.finish()
    if name.is_pct:
        # a normal draw below -100 % is that case's refusal; its mean must be above
        lo = min(values) if values is not None else \
            rnd.a if rnd.distribution is Distribution.NORMAL else rnd.support[0]
        if not lo > -100:
            what = t.key("values") if values is not None else t.key("random")
            raise ConfigError(f"{what} must keep {name.value} above -100 (percent), "
                              f"not {show(lo)}")
    return UncertaintyAxis(name, values, rnd)


def _evaluate(t: Table) -> EvaluateSpec:
    d = EvaluateSpec()
    dur = t.number("duration_s", d.duration_s, positive=True)
    if dur > 1.0:
        raise ConfigError(f"evaluate.duration_s must be at most 1 s (a bit-true run per "
                          f"case), not {show(dur)}")
    amp = t.number("step_amplitude", positive=True) if t.has("step_amplitude") else None
    margin = t.integer("delay_margin_samples", d.delay_margin_samples, lo=0, hi=20)
    recovery = t.boolean("recovery", d.recovery)
    t.finish()
    return EvaluateSpec(dur, amp, margin, recovery)


def parse_sweep(data: dict, design_doc: dict, base_dir: Path = Path("."),
                design_name: str = "design", sweep_name: str = "sweep") -> SweepSpec:
    """Validate a parsed sweep document against the design document it varies."""
    parse_config(design_doc, base_dir, design_name)      # the design file itself first
    top = Table(data, "")
    s = top.table("sweep", required=False)
    seed = s.integer("seed", 0, lo=0)
    draws_given = s.has("draws")
    draws = s.integer("draws", 1, lo=1, hi=MAX_CASES)
    s.finish()
    ev = _evaluate(top.table("evaluate", required=False))
    params, uncs = [], []
    for group, out in (("parameter", params), ("uncertainty", uncs)):
        raw = top.get(group, [])
        if not isinstance(raw, list) or not all(isinstance(x, dict) for x in raw):
            raise ConfigError(f"{group} must be an array of tables ([[{group}]]), "
                              f"not {show(raw)}")
        for i, x in enumerate(raw):
            t = Table(x, f"{group}[{i}]")
            out.append(_parameter(t, design_doc, base_dir, design_name) if group == "parameter"
                       else _uncertainty(t))
    top.finish()
    keys: dict = {}
    for i, a in enumerate(params):
        if a.key in keys:
            raise ConfigError(f"parameter[{i}].key must differ from parameter[{keys[a.key]}]"
                              f".key, not {show(a.key)} again")
        keys[a.key] = i
    seen: dict = {}
    for i, u in enumerate(uncs):
        if u.name in seen:
            raise ConfigError(f"uncertainty[{i}].name must differ from uncertainty[{seen[u.name]}]"
                              f".name, not {show(u.name.value)} again")
        seen[u.name] = i
    spec = SweepSpec(tuple(params), tuple(uncs), draws, seed, ev, design_doc, design_name,
                     base_dir, sweep_name)
    if spec.has_random and not draws_given:
        raise ConfigError("sweep.draws is missing (it must be a positive integer: an axis "
                          "is drawn at random)")
    if not spec.has_random and draws != 1:
        raise ConfigError(f"sweep.draws must be 1 when no axis is drawn at random (give an "
                          f"axis a random table), not {draws}")
    if spec.n_cases > MAX_CASES:
        raise ConfigError(f"the sweep must have at most {MAX_CASES} cases (grid points x "
                          f"sweep.draws), not {spec.n_cases}")
    return spec


def load_sweep(path: str | Path, design: str | Path) -> tuple[SweepSpec, DesignConfig]:
    """Read and validate a sweep file and the design file it varies."""
    dp, sp = Path(design), Path(path)
    doc = read_toml(dp, f"design file {str(dp)!r}")
    cfg = parse_config(doc, dp.parent, dp.stem)
    data = read_toml(sp, f"sweep file {str(sp)!r}")
    return parse_sweep(data, doc, dp.parent, dp.stem, sp.stem), cfg
