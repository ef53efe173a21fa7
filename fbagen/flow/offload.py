"""A build's numeric stages in a second process, beside its HDL stages, through the stage cache.

The float and bit-true analyses (the paper's scenarios, fixed against float,
the spec sheet) need only the design; the HDL stages (emit, generate,
co-simulate) need only the design too. On a machine with two cores or more
:class:`Offload` runs the former in one worker process while the build's own
process runs the latter. The products are the same objects either way (the
same code on the same inputs, in the same order of float operations), so the
output bytes do not depend on it; ``workers=0`` runs everything in line.

:meth:`Offload.stage` looks the product up in the :class:`~.cache.StageCache`
first and stores it when it arrives.
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from . import spec, stages  # noqa: F401 -- the worker's stages, imported with this module
from .cache import StageCache
from .options import Log

__all__ = ["Offload", "Pending", "default_workers"]

T = TypeVar("T")


def default_workers() -> int:
    """One worker process on a machine with two cores or more, else none (in line)."""
    return 1 if (os.cpu_count() or 1) >= 2 else 0


def _timed_call(fn: Callable[..., T], *args: Any) -> tuple[T, float]:
    t = time.perf_counter()
    value = fn(*args)
    return value, time.perf_counter() - t


def _picklable(fn: Callable, args: tuple) -> bool:
    """Whether the worker can be sent ``fn(*args)`` (a lambda, say a test's stand-in, cannot:
    it runs in line)."""
    try:
        pickle.dumps((fn, args), protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, AttributeError, TypeError):
        return False
    return True


@dataclass
class Pending(Generic[T]):
    """A stage's product: stored (a hit), or arriving from the worker or computed in line."""

    name: str
    future: Future
    cache: StageCache
    key: str
    hit: bool
    log: Log
    times: dict
    #: ``(fn, args)``: run in line if the worker dies (killed, out of memory).
    call: tuple = ()

    def result(self) -> T:
        """The product; logs ``<name>: done (N s)`` and stores it once it arrives."""
        try:
            value, seconds = self.future.result()
        except BrokenProcessPool:
            fn, args = self.call
            self.log(f"{self.name}: the second process died; running it in this one")
            self.future = Future()
            self.future.set_result(_timed_call(fn, *args))
            value, seconds = self.future.result()
        if not self.hit:
            self.cache.put(self.name, self.key, value)
            self.hit = True                    # stored: a second result() does not store again
            self.times[self.name] = seconds
            self.log(f"{self.name}: done ({seconds:.1f} s)")
        return value


class Offload:
    """The worker process of a build (or none), used as a context manager.

    Parameters
    ----------
    cache : StageCache
        Where products are looked up and stored.
    log : callable
        The build's progress lines.
    times : dict
        The build's wall times per stage, filled in as products arrive.
    workers : int
        0 (in line) or 1.
    """

    def __init__(self, cache: StageCache, log: Log, times: dict, workers: int = 1):
        if workers not in (0, 1):
            raise ValueError(f"workers must be 0 or 1, not {workers!r}")
        self.cache, self.log, self.times = cache, log, times
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def _worker(self) -> ProcessPoolExecutor:
        """The worker, started by the first stage that is not in the cache (a build from the
        cache starts no process)."""
        if self._pool is None:
            ctx = multiprocessing.get_context("forkserver")
            # The server imports this module (not the caller's __main__); workers fork from it.
            ctx.set_forkserver_preload([__name__])
            self._pool = ProcessPoolExecutor(max_workers=1, mp_context=ctx)
        return self._pool

    def __enter__(self) -> Offload:
        return self

    def __exit__(self, *exc) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=exc[0] is None, cancel_futures=True)

    def stage(self, name: str, fn: Callable[..., T], *args: Any,
              key: tuple | None = None) -> Pending[T]:
        """``fn(*args)`` as the stage ``name``: from the cache, the worker or in line."""
        k = self.cache.key(name, *(args if key is None else key))
        hit, value = self.cache.get(name, k)
        fut: Future = Future()
        if hit:
            fut.set_result((value, 0.0))
            self.times[name] = 0.0
            self.log(f"{name}: from the cache")
        elif self.workers and _picklable(fn, args) and (sent := self._send(name, fn, args)):
            fut = sent
        else:
            self.log(f"{name} ...")
            try:
                fut.set_result(_timed_call(fn, *args))
            except BaseException as exc:  # noqa: BLE001 -- raised again by result()
                if not isinstance(exc, Exception):
                    raise
                fut.set_exception(exc)
        return Pending(name, fut, self.cache, k, hit, self.log, self.times, (fn, args))

    def _send(self, name: str, fn: Callable, args: tuple) -> Future | None:
        """``fn(*args)`` submitted to the worker, or None if no worker can start (the
        forkserver's socket cannot be made, say in a temporary folder whose path is too long
        for AF_UNIX): then this and every later stage runs in line."""
        try:
            fut = self._worker().submit(_timed_call, fn, *args)
        except OSError as exc:
            self.workers = 0
            self.log(f"{name}: no second process ({exc}); the numeric stages run in this one")
            return None
        self.log(f"{name} ... (in a second process)")
        return fut
