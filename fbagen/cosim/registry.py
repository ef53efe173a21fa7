"""The co-simulation backends by name: each backend module registers itself here.

As hls4ml's ``register_backend``, a backend module calls :func:`register_backend`
at import, and the front (:mod:`fbagen.cosim.front`) finds it with
:func:`get_backend`, so the front never imports a backend. The package
:mod:`fbagen.cosim.backends` imports every built-in backend.
"""

from __future__ import annotations

import enum
from collections.abc import Callable

__all__ = ["Backend", "register_backend", "get_backend", "registered_backends"]


class Backend(enum.Enum):
    """Where the core runs."""

    AMARANTH = "amaranth"    #: Amaranth's built-in simulator (pysim)
    VERILATOR = "verilator"  #: the emitted Verilog in Verilator, a generated C++ harness
    ICARUS = "icarus"        #: the emitted Verilog in Icarus Verilog, a generated testbench


_REGISTRY: dict[Backend, Callable[[], object]] = {}


def register_backend(backend: Backend) -> Callable[[type], type]:
    """Class decorator: the decorated runner class serves ``backend``.

    A runner provides ``run(core, env, period_cycles, clock_hz)`` and, for the
    top level, ``run_top(top, env, clock_hz)``; both return a
    :class:`~fbagen.cosim.trace.CoreTrace`. The front sets the runner's ``wave``
    attribute before a run: ``None``, or ``(path, WaveFormat)`` to dump the
    whole run's waveform there (:mod:`fbagen.cosim.wave`).

    Raises
    ------
    TypeError
        If ``backend`` is not a :class:`Backend`.
    ValueError
        If another runner already serves ``backend``.
    """
    if not isinstance(backend, Backend):
        raise TypeError(f"backend must be a Backend, not {backend!r}")

    def decorate(cls: type) -> type:
        if backend in _REGISTRY and _REGISTRY[backend] is not cls:
            raise ValueError(f"backend {backend.value!r} is registered already, to "
                             f"{_REGISTRY[backend].__name__}")
        _REGISTRY[backend] = cls
        return cls
    return decorate


def registered_backends(*, method: str | None = None) -> tuple[Backend, ...]:
    """The backends that have a runner (with ``method``, if given), in :class:`Backend` order."""
    return tuple(b for b in Backend if b in _REGISTRY
                 and (method is None or hasattr(_REGISTRY[b], method)))


def get_backend(backend: Backend):
    """A new runner of ``backend``.

    Raises
    ------
    TypeError
        If ``backend`` is not a :class:`Backend`.
    KeyError
        If no runner is registered for it (:mod:`fbagen.cosim.backends` not imported).
    """
    if not isinstance(backend, Backend):
        raise TypeError(f"backend must be a Backend, not {backend!r}")
    try:
        factory = _REGISTRY[backend]
    except KeyError:
        raise KeyError(f"no runner is registered for backend {backend.value!r} "
                       "(import fbagen.cosim.backends)") from None
    return factory()
