"""What the converter models share: :class:`ProtocolError` and the table-driven timing checks.

:class:`_Timed` holds a model's clock and runs the checks of
:data:`fbagen.hdl.checks.TIMING_CHECKS` at the models' events; the models are
in :mod:`fbagen.cosim.bfm` (and copied verbatim into the cocotb models of
:mod:`fbagen.cosim.cocotb`).
"""

from __future__ import annotations

from ..hdl.checks import EVENTS, TIMING_CHECKS, checks_at, format_message, timing_check
from ..hdl.parts import cycles, ns

__all__ = ["ProtocolError"]


class ProtocolError(Exception):
    """A pin sequence breaks a datasheet timing or the frame format."""


def _g(x: float) -> str:
    return f"{x:g}"


class _Timed:
    """Shared by the converter models: the clock and the ns/cycle conversions."""

    def __init__(self, part, clock_hz: float):
        if isinstance(clock_hz, bool) or not isinstance(clock_hz, (int, float)) \
                or not clock_hz > 0:
            raise ValueError(f"clock_hz must be a positive number, not {clock_hz!r}")
        self.part = part
        self.clock_hz = float(clock_hz)
        self.cycle = 0          # the cycle the next step() describes
        self._cycles = {c.key: cycles(getattr(part, c.limit), self.clock_hz)
                        for c in TIMING_CHECKS if c.part == type(part).__name__}
        self._events = {e: checks_at(type(part).__name__, e) for e in EVENTS}

    def _at(self, event: str, c: int) -> None:
        """Run the timing checks of ``event`` (:data:`~fbagen.hdl.checks.EVENTS`) at cycle ``c``."""
        for key in self._events.get(event, ()):
            self._check(key, c)

    def _check(self, key: str, c: int) -> None:
        """Run timing check ``key`` (:data:`~fbagen.hdl.checks.TIMING_CHECKS`) at cycle ``c``.

        The time is measured from the check's ``since`` edge (attribute
        ``_<since>``); before that edge has been seen there is nothing to measure.
        """
        since = getattr(self, "_" + timing_check(key).since)
        if since is None:
            return
        got, need = c - since, self._cycles[key]
        if got < need:
            chk = timing_check(key)
            raise ProtocolError(chk.message(_g(ns(got, self.clock_hz)),
                                            _g(getattr(self.part, chk.limit))))

    def _fail(self, key: str, **values) -> None:
        """Raise the format rule ``key`` (:data:`~fbagen.hdl.checks.FORMAT_CHECKS`)."""
        raise ProtocolError(format_message(key, self.part, **values))
