"""Running a sweep on Dask distributed, resumable from a per-case cache.

Each distinct design (the design file with one set of parameters) is one
task; its cases are a few tasks on the design's result (at least one per
worker thread, at most :data:`CASES_PER_TASK` cases each), each running the
bit-true steps of its cases in one batch-engine call, so a Monte Carlo study
of plant uncertainty designs once. Results go to ``DIR/cache/<hash>.json`` as
they arrive (:func:`~fbagen.sweep.cases.case_key`): an interrupted sweep keeps
every finished case, and a rerun computes only the others. A case is a pure
function of the sweep file, so the results do not depend on the cluster.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from ..config.sweep import SweepSpec
from ..errors import ConfigError
from ..progress import Progress
from .cases import Case, case_key, design_key, expand
from .evaluate import CaseResult, build_design, evaluate_cases
from .progress import CASES

__all__ = ["SweepRun", "run_sweep", "CACHE_DIR", "WORKER_ENV", "CASES_PER_TASK"]

#: The cache's folder in the output directory.
CACHE_DIR = "cache"

#: The environment of local workers: one BLAS thread each (2 cores here).
WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

#: The most cases of one design in one task (one batch of bit-true runs); an
#: interrupted task's cases are computed again on resume.
CASES_PER_TASK = 16


@dataclass(frozen=True, eq=False)
class SweepRun:
    """A finished sweep: ``results`` sorted by case id, and how they were obtained."""

    results: tuple[CaseResult, ...]
    computed: int
    cached: int
    elapsed_s: float
    cluster: str

    @property
    def n_cases(self) -> int:
        """Number of cases."""
        return len(self.results)


def _read_cache(path: Path) -> CaseResult | None:
    try:
        return CaseResult.from_dict(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError, TypeError, KeyError):   # absent, partial or stale: recompute
        return None


def _write_cache(path: Path, r: CaseResult) -> None:
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(r.as_json(), sort_keys=True), encoding="utf-8")
    os.replace(tmp, path)


@contextmanager
def _client(scheduler: str | None, workers: int):
    """A Dask client of the scheduler at ``scheduler``, or of a new local cluster."""
    # distributed takes 1-2 s to import; only `fbagen sweep` needs it, not every command.
    from distributed import Client, LocalCluster
    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ConfigError(f"--scheduler: cannot connect to {scheduler!r} "
                              f"({type(exc).__name__}: {' '.join(str(exc).split())})") from None
        with client:
            yield client, f"scheduler {scheduler}"
        return
    os.environ.update({k: os.environ.get(k, v) for k, v in WORKER_ENV.items()})
    with _workers_ignore_sigint():
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=logging.CRITICAL,
                               env=dict(WORKER_ENV))
    with cluster, Client(cluster) as client:
        yield client, f"local cluster of {workers} worker(s)"


@contextmanager
def _workers_ignore_sigint():
    """Start worker processes with SIGINT ignored: Ctrl-C reaches the whole process
    group, and the client, not each worker, stops the sweep (no worker tracebacks)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def run_sweep(spec: SweepSpec, out_dir: Path, *, scheduler: str | None = None,
              workers: int = 2,
              progress: Callable[[int, int, CaseResult], None] | None = None,
              stages: Progress | None = None) -> SweepRun:
    """Evaluate every case of ``spec`` not already in ``out_dir``'s cache.

    Parameters
    ----------
    scheduler : str, optional
        A Dask scheduler address (``tcp://HOST:PORT``); default: a local cluster
        of ``workers`` processes with one thread each.
    progress : callable, optional
        Called as ``progress(done, total, result)`` for each case, cached ones first.
    stages : Progress, optional
        The work before the first case (:mod:`fbagen.progress`): the cluster's start,
        the designs (``k`` of them done), and ``"cases"`` started when the cluster
        gets them (with ``done`` the cached ones; ``progress`` counts on).

    Raises
    ------
    KeyboardInterrupt
        Passed on after the cluster is shut down; finished cases stay cached.
    """
    t_start = time.perf_counter()
    cache = out_dir / CACHE_DIR
    cache.mkdir(parents=True, exist_ok=True)
    cases = expand(spec)
    keys = {c.case_id: case_key(spec, c) for c in cases}
    done: dict[int, CaseResult] = {}
    for c in cases:
        r = _read_cache(cache / f"{keys[c.case_id]}.json")
        if r is not None and r.case_id == c.case_id:
            done[c.case_id] = r
            if progress is not None:
                progress(len(done), len(cases), r)
    cached = len(done)
    todo = [c for c in cases if c.case_id not in done]
    where = "cache"
    if todo:
        what = (f"connect to {scheduler}" if scheduler is not None else
                f"start a local Dask cluster of {workers} worker(s)")
        if stages is not None:
            stages(what, 0, 1)
        with _client(scheduler, workers) as (client, where):
            if stages is not None:
                stages(what, 1, 1)
            _compute(client, spec, todo, keys, cache, done, len(cases), progress, stages)
    results = tuple(done[c.case_id] for c in cases)
    return SweepRun(results, len(todo), cached, time.perf_counter() - t_start, where)


def _compute(client, spec: SweepSpec, todo: list[Case], keys: dict, cache: Path,
             done: dict, total: int, progress, stages: Progress | None = None) -> None:
    from distributed import as_completed   # see _client: a heavy import

    ev = spec.evaluate
    designs: dict[str, object] = {}
    by_design: dict[str, list[Case]] = {}
    for c in todo:
        by_design.setdefault(design_key(spec, c), []).append(c)
    threads = max(1, sum(client.nthreads().values()))
    futures = []
    for dk, group in by_design.items():
        designs[dk] = client.submit(build_design, spec.design_doc, str(spec.base_dir),
                                    spec.design_name, group[0].parameters, key=f"design-{dk}")
        for chunk in _chunks(group, threads):
            futures.append(client.submit(evaluate_cases, designs[dk], chunk,
                                         duration_s=ev.duration_s,
                                         step_amplitude=ev.step_amplitude,
                                         delay_margin_samples=ev.delay_margin_samples,
                                         recovery=ev.recovery,
                                         key=f"cases-{keys[chunk[0].case_id]}-{len(chunk)}"))
    design_keys = {f.key for f in designs.values()}
    what = "design" if len(designs) == 1 else f"{len(designs)} designs"
    if stages is not None:
        stages(what, 0, len(designs))
    n_designs = 0
    try:
        for fut in as_completed(futures + list(designs.values())):
            if fut.key in design_keys:      # a design is ready; its cases start
                n_designs += 1
                if stages is not None and fut.status == "finished":
                    stages(what, n_designs, len(designs))
                    if n_designs == 1:
                        stages(CASES, len(done), total)
                continue
            rs = fut.result()
            fut.release()
            for r in rs:
                _write_cache(cache / f"{keys[r.case_id]}.json", r)
                done[r.case_id] = r
                if progress is not None:
                    progress(len(done), total, r)
    except BaseException:
        client.cancel(futures + list(designs.values()))
        raise


def _chunks(group: list[Case], threads: int) -> list[list[Case]]:
    """``group`` in consecutive chunks of equal size (to one case): at least ``threads``
    of them (if there are as many cases), at most :data:`CASES_PER_TASK` cases each."""
    n = min(len(group), max(threads, -(-len(group) // CASES_PER_TASK)))
    size, extra = divmod(len(group), n)
    out, start = [], 0
    for i in range(n):
        end = start + size + (i < extra)
        out.append(group[start:end])
        start = end
    return out
