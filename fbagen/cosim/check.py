"""Word-for-word comparison of a core's outputs with the bit-true model's.

Every sample's DAC code, measured-acceleration word, status flags and
counter, and the cycles at which ``dac_valid`` and ``accel_valid`` rose, are
compared exactly. The report names the first mismatching sample and node,
not only a count.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..fixed.bittrue import BitTrue, StatusField, check_schedule, unpack_status
from ..fixed.datapath import Datapath

__all__ = ["Vectors", "Mismatch", "Comparison", "bittrue_vectors", "compare"]


@dataclass(frozen=True, eq=False)
class Vectors:
    """One value per sample of every output word (int64 arrays; object arrays past 63 bits)."""

    adc: np.ndarray
    dac: np.ndarray
    accel: np.ndarray
    flags: np.ndarray
    count: np.ndarray
    #: The supervisor's state and loss-of-lock counter (zeros without a supervisor).
    lock: np.ndarray
    lock_losses: np.ndarray

    def __len__(self) -> int:
        return len(self.adc)

    @classmethod
    def of(cls, adc, dac, accel, flags, count, lock=None, lock_losses=None) -> "Vectors":
        """Vectors from any integer sequences (for example a :class:`FixedRun`'s arrays)."""
        zeros = [0] * len(adc)
        return cls(_ints(adc), _ints(dac), _ints(accel), _ints(flags), _ints(count),
                   _ints(zeros if lock is None else lock),
                   _ints(zeros if lock_losses is None else lock_losses))

    @classmethod
    def of_status(cls, layout: tuple[StatusField, ...], adc, dac, accel, status) -> "Vectors":
        """Vectors from whole status words, split by ``layout`` (:func:`status_layout`)."""
        f = [unpack_status(layout, w) for w in status]
        return cls.of(adc, dac, accel, *([d.get(k, 0) for d in f]
                                         for k in ("flags", "count", "lock", "lock_losses")))

    def status_fields(self) -> dict[str, np.ndarray]:
        """``{field: per-sample values}`` of the status word."""
        return {"flags": self.flags, "count": self.count, "lock": self.lock,
                "lock_losses": self.lock_losses}


def _ints(v) -> np.ndarray:
    """An int64 array, or an object array of Python ints for wider words (many flags)."""
    try:
        return np.asarray(v, dtype=np.int64)
    except OverflowError:
        return np.array([int(x) for x in v], dtype=object)


@dataclass(frozen=True)
class Mismatch:
    """The first disagreement: sample index, what differs, and both values."""

    sample: int
    node: str
    expected: int
    got: int

    def __str__(self) -> str:
        return (f"sample {self.sample}: {self.node} expected {self.expected}, "
                f"got {self.got}")


@dataclass(frozen=True)
class Comparison:
    """The result of :func:`compare`.

    Attributes
    ----------
    samples : int
    mismatches : int
        Samples on which any compared word differs.
    per_node : dict
        ``{word: samples on which it differs}``.
    first : Mismatch or None
    """

    samples: int
    mismatches: int
    per_node: dict
    first: Mismatch | None

    @property
    def bit_exact(self) -> bool:
        """True when no sample differs."""
        return self.mismatches == 0


def bittrue_vectors(dp: Datapath, adc, controls=None, schedule=(), *,
                    probation: int = 0) -> Vectors:
    """The bit-true model run from reset on the given ADC codes.

    ``controls``, one ``(valid, reset_cycles)`` per sample (see
    :mod:`fbagen.cosim.faults`), runs the model as a faulty core is run: a
    sample with ``reset_cycles`` > 0 starts from a fresh model (states, flags
    and counter zero); a sample with ``valid`` False is skipped (the model's
    state and status are unchanged) and repeats the last DAC code and
    acceleration word (0 before the first). Without ``controls`` every sample
    is valid and nothing resets.

    ``schedule`` is a coefficient-set schedule (runtime coefficients,
    :func:`fbagen.fixed.bittrue.run_schedule`): ``(k, values)`` loads the set
    before sample ``k``; a reset returns to the datapath's own set. ``probation``
    is the bank's PROBATION (:class:`~fbagen.fixed.bittrue.BitTrue`): a loss of
    lock inside a commit's window rolls it back, as the runtime core does.
    """
    bt = BitTrue(dp, probation=probation)
    sets = dict(check_schedule(dp, schedule))
    if controls is None:
        out = []
        for k, c in enumerate(adc):
            if k in sets:
                bt.load(sets[k])
            out.append(bt.step(int(c)))
        return Vectors.of(adc, [o.dac for o in out], [o.accel for o in out],
                          [o.status.flags for o in out], [o.status.count for o in out],
                          [o.status.lock for o in out], [o.status.lock_losses for o in out])
    adc = list(adc)
    controls = list(controls)
    if len(controls) != len(adc):
        raise ValueError(f"controls must have one entry per sample ({len(adc)}), not "
                         f"{len(controls)}")
    dac, accel, flags, count, lock, losses = ([0] * len(adc) for _ in range(6))
    last_dac = last_accel = 0
    for k, (code, (valid, reset)) in enumerate(zip(adc, controls)):
        if reset:
            bt.reset()
        if k in sets:
            bt.load(sets[k])
        if valid:
            o = bt.step(int(code))
            last_dac, last_accel = o.dac, o.accel
        st = bt.status
        dac[k], accel[k], flags[k], count[k] = last_dac, last_accel, st.flags, st.count
        lock[k], losses[k] = st.lock, st.lock_losses
    return Vectors.of(adc, dac, accel, flags, count, lock, losses)


def compare(dp: Datapath, expected: Vectors, got: Vectors, *, dac_cycle=None,
            accel_cycle=None, latency: int | None = None,
            accel_latency: int | None = None) -> Comparison:
    """Compare two runs sample by sample.

    Parameters
    ----------
    dp : Datapath
        Names the words (``dac`` and ``accel`` nodes, the node of each flag).
    expected, got : Vectors
    dac_cycle, accel_cycle : array_like, optional
        The cycle (after ``adc_valid``) at which the core raised each valid,
        ``-1`` for never; checked against ``latency`` and ``accel_latency``.
    latency, accel_latency : int or array_like, optional
        The cycle expected: one for every sample, or one per sample (``-1``
        where no valid may rise, as for a dropped sample,
        :func:`fbagen.cosim.faults.expected_cycles`).

    Raises
    ------
    ValueError
        If the runs have different lengths or different ADC codes (they would
        not be comparable).
    """
    n = len(expected)
    if len(got) != n:
        raise ValueError(f"got must have {n} samples like expected, not {len(got)}")
    bad_adc = np.flatnonzero(expected.adc != got.adc)
    if bad_adc.size:
        k = int(bad_adc[0])
        raise ValueError(f"the runs must share their ADC codes, not differ at sample {k} "
                         f"({expected.adc[k]} vs {got.adc[k]})")
    names = dp.saturating_ops()
    words = [(f"{dp.output('dac')} (dac_data)", expected.dac, got.dac),
             (f"{dp.output('accel')} (accel)", expected.accel, got.accel),
             ("status flags", expected.flags, got.flags),
             ("status count", expected.count, got.count),
             ("status lock", expected.lock, got.lock),
             ("status lock_losses", expected.lock_losses, got.lock_losses)]
    if dac_cycle is not None:
        words.append(("dac_valid cycle", _per_sample(latency, n, "latency"),
                      np.asarray(dac_cycle)))
    if accel_cycle is not None:
        words.append(("accel_valid cycle", _per_sample(accel_latency, n, "accel_latency"),
                      np.asarray(accel_cycle)))
    diff = np.zeros(n, dtype=bool)
    per_node = {}
    first = None
    for name, e, g in words:
        d = np.asarray(e) != np.asarray(g)
        per_node[name] = int(d.sum())
        diff |= d
    if diff.any():
        k = int(np.flatnonzero(diff)[0])
        for name, e, g in words:
            if e[k] != g[k]:
                if name == "status flags":
                    bit = (int(e[k]) ^ int(g[k])) & -(int(e[k]) ^ int(g[k]))
                    node = names[bit.bit_length() - 1] if bit.bit_length() <= len(names) else "?"
                    name = f"status flags (bit {bit.bit_length() - 1}: {node})"
                first = Mismatch(k, name, int(e[k]), int(g[k]))
                break
    return Comparison(n, int(diff.sum()), per_node, first)


def _per_sample(v, n: int, name: str) -> np.ndarray:
    """An expected cycle per sample: a scalar repeated, or an array of ``n``."""
    a = np.asarray(v)
    if a.ndim == 0:
        return np.full(n, a.item() if a.dtype != object else v)
    if a.shape != (n,):
        raise ValueError(f"{name} must be one cycle or {n} cycles (one per sample), not "
                         f"shape {a.shape}")
    return a
