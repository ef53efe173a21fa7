"""The batch bit-true engine: the compiled datapath stepped for many runs at once.

:class:`BatchBitTrue` steps the program of :func:`~fbagen.fixed.batch.compile_datapath`
(one code per run in every node, a leading batch axis); :func:`run_batch` runs it open
loop on ADC codes, and :func:`run_batch_loop` closes the loop with the truth plant
vectorised over the batch (one plant for all runs, or one per run), exactly as
:func:`~fbagen.fixed.loop.run_fixed_loop` does for one: the same words, sticky flags,
saturating counter and displacement, bit for bit. It serves :attr:`Engine.BATCH
<fbagen.fixed.loops.Engine.BATCH>` of the front :func:`~fbagen.fixed.loops.run_loops`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..model.truth import TruthPlant, drive_terms, plant_step_terms
from .batch import BatchRefused, compile_datapath
from .bittrue import COUNTER_BITS, lock_nodes
from .datapath import Datapath
from .design import FixedDesign
from .loops import BatchRun, Engine, LoopInputs, codes_array, register_engine

__all__ = ["BatchBitTrue", "BatchCodes", "run_batch", "run_batch_loop"]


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


def run_batch(dp: Datapath, adc: np.ndarray) -> BatchCodes:
    """Run the controller open loop on ADC codes ``adc[b, k]`` from reset.

    Raises
    ------
    BatchRefused
        As :class:`BatchBitTrue`.
    """
    if len(dp.inputs) != 1:
        raise ValueError(f"run_batch supports one input node, not {len(dp.inputs)}")
    codes = codes_array("adc", adc)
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


class _Plants:
    """The truth plants of every run, stepped together through each run's own delay."""

    def __init__(self, inputs: LoopInputs):
        plants, batch = inputs.plants, inputs.runs
        if inputs.x0 is None:
            self.x = [np.zeros(batch), np.zeros(batch)]
        else:
            self.x = [inputs.x0[:, 0].copy(), inputs.x0[:, 1].copy()]
        self.phi, self.gam_old, self.gam_new, self.psi0, self.psi1 = _plant_terms(plants)
        self.lt = np.array([p.delay.samples for p in plants])
        self.depth = int(self.lt.max()) + 1
        # U(k) of run b is written to row (k + l_b) % depth, so that row k % depth holds
        # every run's U(k - l_b) and row (k + 1) % depth its U(k - l_b + 1): reads are rows.
        self.ring = np.zeros((self.depth, batch))
        self.runs = np.arange(batch)
        self.same_delay = bool((self.lt == self.lt[0]).all())
        self.rows = [(r + self.lt) % self.depth for r in range(self.depth)]

    def drive(self, f0: np.ndarray, f1: np.ndarray) -> list:
        """The drive terms of a block of samples, per component ``(samples, batch)``."""
        return drive_terms(self.psi0, self.psi1, [f0], [f1])

    def step(self, k: int, u: np.ndarray, w: list) -> None:
        """Sample ``k``: the DAC's ``U(k)`` into the delay line, then every plant one period."""
        depth, ring = self.depth, self.ring
        if self.same_delay:
            ring[(k + int(self.lt[0])) % depth] = u
        else:
            ring[self.rows[k % depth], self.runs] = u
        u_old, u_new = ring[k % depth], ring[(k + 1) % depth]
        self.x = plant_step_terms(self.phi, self.gam_old, self.gam_new, self.x, [u_old],
                                  [u_new], w)


class _Adc:
    """The runs' ADC: ``X + noise`` to codes, then the rewrites of ``adc_override``."""

    def __init__(self, inputs: LoopInputs, adc_lsb: float, adc_bits: int):
        batch, n = inputs.runs, inputs.samples
        self.lsb, self.top = adc_lsb, 1 << (adc_bits - 1)
        v = np.zeros((batch, n)) if inputs.noise is None else inputs.noise
        self.vt = np.ascontiguousarray(v.T)
        self.magnitude = self.top             # the largest |code| the controller is given
        self.mask_t = None
        if inputs.adc_override is not None:
            mask, forced = inputs.adc_override
            self.mask_t, self.forced_t = np.ascontiguousarray(mask.T), np.ascontiguousarray(
                forced.T)
            self.magnitude = max(self.top, int(np.abs(forced[mask]).max(initial=0)))

    def code(self, k: int, x: np.ndarray) -> np.ndarray:
        """Sample ``k``'s codes: round half to even (as Python's round), clipped to the range."""
        top = self.top
        q = np.rint((x + self.vt[k]) / self.lsb)
        code = np.minimum(np.maximum(q, -top), top - 1).astype(np.int64)
        if self.mask_t is not None:
            code = np.where(self.mask_t[k], self.forced_t[k], code)
        return code


_WORDS = ("adc", "dac", "accel", "flags", "count", "lock", "lock_losses")


class _Record:
    """The words of every sample, as the loop runs (sample-major, transposed at the end)."""

    def __init__(self, eng: BatchBitTrue, n: int, record_states: bool, record_hits: bool):
        batch = eng.batch
        self.words = {k: np.empty((n, batch), dtype=np.int64) for k in _WORDS}
        self.xs = np.empty((n, batch))
        self.states = np.empty((n, len(eng._state_slots), batch), dtype=np.int64) \
            if record_states else None
        self.node_hits = np.zeros((n, len(eng._flag_bits), batch), dtype=bool) \
            if record_hits else None

    def sample(self, k: int, eng: BatchBitTrue, code: np.ndarray, x: np.ndarray) -> tuple:
        """Step ``eng`` on ``code``, keeping sample ``k``; the DAC and accel words."""
        if self.states is not None:
            self.states[k] = eng.env[eng._state_slots]
        dac, accel = eng.step(code, None if self.node_hits is None else self.node_hits[k])
        w = self.words
        self.xs[k] = x
        w["adc"][k], w["dac"][k], w["accel"][k] = code, dac, accel
        w["flags"][k], w["count"][k] = eng.flags, eng.count
        w["lock"][k], w["lock_losses"][k] = eng.lock, eng.lock_losses
        return dac, accel

    def result(self, dp: Datapath, eng: BatchBitTrue) -> BatchRun:
        return BatchRun(**{k: a.T for k, a in self.words.items()}, x=self.xs.T,
                        event_names=tuple(dp.saturating_ops()), events=eng.events.T.copy(),
                        state_names=tuple(s.name for s in dp.states()),
                        final_states=eng.states(),
                        states=None if self.states is None else self.states.transpose(2, 0, 1),
                        node_hits=None if self.node_hits is None
                        else self.node_hits.transpose(2, 0, 1), engine=Engine.BATCH)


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
    truth, f0, f1, noise, x0, adc_override
        As :class:`~fbagen.fixed.loops.LoopInputs` (checked there).
    adc_lsb, adc_bits, dac_lsb
        The converters, as for :func:`~fbagen.fixed.loop.run_fixed_loop`.
    block : int
        Samples of the plant's drive term computed at a time (memory).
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
    inputs = LoopInputs(truth if isinstance(truth, TruthPlant) else tuple(truth), f0, f1,
                        noise, x0, adc_override)
    n = inputs.samples
    adc = _Adc(inputs, adc_lsb, adc_bits)
    eng = BatchBitTrue(dp, inputs.runs, input_magnitude=adc.magnitude)
    rec = _Record(eng, n, record_states, record_hits)
    plants = _Plants(inputs)
    f0t, f1t = inputs.f0.T, inputs.f1.T
    for k0 in range(0, n, block):
        k1 = min(k0 + block, n)
        wx = plants.drive(np.ascontiguousarray(f0t[k0:k1]), np.ascontiguousarray(f1t[k0:k1]))
        for k in range(k0, k1):
            x = plants.x[0]
            dac, _ = rec.sample(k, eng, adc.code(k, x), x)
            plants.step(k, dac * dac_lsb, [wx[0][k - k0], wx[1][k - k0]])
            if progress is not None and (k + 1) % 10_000 == 0:
                progress(k + 1, n)
    return rec.result(dp, eng)


@register_engine(Engine.BATCH)
def batch_loops(fixed_design: FixedDesign, inputs: LoopInputs, *, record_states: bool = False,
                record_hits: bool = False, progress=None) -> BatchRun:
    """:func:`run_batch_loop` on ``inputs`` with the design's converters (the front's runner)."""
    fd = fixed_design
    return run_batch_loop(fd.datapath, inputs.truth, fd.adc_lsb, fd.adc_bits, fd.dac_lsb,
                          inputs.f0, inputs.f1, inputs.noise, inputs.x0,
                          adc_override=inputs.adc_override, record_states=record_states,
                          record_hits=record_hits, progress=progress)
