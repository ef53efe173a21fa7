"""Progress of a long command on stderr: stage lines, and a count or a bar inside long loops.

A stage takes a :data:`Progress` callback, ``progress(what, done, total)``, or
``None``, and calls it with ``done = 0`` before ``total`` units of work named
``what`` and with ``done = k`` after the ``k``-th; :func:`stage` and :func:`steps`
make those calls (and nothing when the callback is ``None``). The commands pass
a :class:`ProgressPrinter`, which prints, on stderr only (stdout stays the
command's output, one JSON object with ``--json``)::

    fbagen: compare: design ...
    fbagen: compare: design: done (6.1 s)
    fbagen: compare: noise-floor runs [##########..........] 1/3, 4.2 s
    fbagen: compare: noise-floor runs: done (12.5 s)

On a terminal the bar is redrawn in place; elsewhere (a log, a pipe, a test) a
count line is printed at most every ``interval_s`` seconds. ``fbagen build``
prints its stages through the same printer (:meth:`ProgressPrinter.log`).
"""

from __future__ import annotations

import re
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sized
from contextlib import contextmanager
from typing import TextIO, TypeVar

__all__ = ["Progress", "ProgressPrinter", "stage", "steps", "start_line", "done_line",
           "is_progress_line", "INTERVAL_S"]

#: ``progress(what, done, total)``: ``done`` of ``total`` units of the work ``what``
#: are finished (``done = 0``: it starts; ``done = total``: it is done).
Progress = Callable[[str, int, int], None]

#: Seconds between two count lines of one loop when stderr is not a terminal.
INTERVAL_S = 5.0
#: Seconds between two redraws of a bar on a terminal.
REDRAW_S = 0.1

T = TypeVar("T")


def start_line(what: str) -> str:
    """The line a stage starts with (after the ``fbagen: <command>:`` prefix)."""
    return f"{what} ..."


def done_line(what: str, seconds: float) -> str:
    """The line a stage ends with: its wall time, to a tenth of a second."""
    return f"{what}: done ({seconds:.1f} s)"


#: A start, count or done line of :class:`ProgressPrinter` (not a warning or an error).
_LINE = re.compile(r"fbagen: (?!error:|warning:|internal error:)[a-z]+: .+"
                   r"( \.\.\.|\] \d+/\d+(, .+)?, \d+\.\d s|: done \(\d+\.\d s\)(, .+)?)")


def is_progress_line(line: str) -> bool:
    """Whether ``line`` (of stderr, without its newline) is a start, count or done line.

    A refusal after some work is its one ``fbagen: error:`` line after these.
    """
    return _LINE.fullmatch(line) is not None


@contextmanager
def stage(progress: Progress | None, what: str) -> Iterator[None]:
    """Report the body as one unit of work ``what`` (nothing if ``progress`` is None).

    An exception in the body skips the done line.
    """
    if progress is not None:
        progress(what, 0, 1)
    yield
    if progress is not None:
        progress(what, 1, 1)


def steps(progress: Progress | None, what: str, items: Iterable[T]) -> Iterator[T]:
    """The items, reporting ``k`` of ``len(items)`` done after the body of the ``k``-th."""
    items = items if isinstance(items, Sized) else list(items)
    total = len(items)
    if progress is not None:
        progress(what, 0, total)
    for k, item in enumerate(items, 1):
        yield item
        if progress is not None:
            progress(what, k, total)


class ProgressPrinter:
    """A :data:`Progress` callback of the command ``command`` that prints on ``stream``.

    ``stream`` None is :data:`sys.stderr` as it is at each write (so a redirection
    or a test's capture sees the lines). The first call for ``what`` prints its
    start line; ``done = total`` prints the done line with the seconds since the
    start; counts in between are a bar, redrawn in place on a terminal at most
    every :data:`REDRAW_S`, and elsewhere a line at most every ``interval_s``.
    ``note`` (say ``"2 failed"``) follows the count and the done line.
    """

    def __init__(self, command: str, stream: TextIO | None = None, *,
                 interval_s: float = INTERVAL_S, width: int = 20,
                 clock: Callable[[], float] = time.perf_counter):
        if not isinstance(command, str) or not command:
            raise ValueError(f"command must be a non-empty string, not {command!r}")
        if not interval_s >= 0:
            raise ValueError(f"interval_s must be a non-negative number, not {interval_s!r}")
        if isinstance(width, bool) or not isinstance(width, int) or width < 1:
            raise ValueError(f"width must be a positive integer, not {width!r}")
        self.command, self._stream, self.interval_s, self.width = command, stream, \
            interval_s, width
        self.clock = clock
        #: Wall time in seconds of each finished ``what``, in the order they finished.
        self.times: dict[str, float] = {}
        self._start: dict[str, float] = {}    # what -> start time, while it runs
        self._shown: dict[str, float] = {}    # what -> time of its last line or redraw
        self._bar_open = False                # a bar is drawn without its newline

    @property
    def stream(self) -> TextIO:
        return sys.stderr if self._stream is None else self._stream

    @property
    def tty(self) -> bool:
        return bool(getattr(self.stream, "isatty", lambda: False)())

    def log(self, msg: str) -> None:
        """One line ``fbagen: <command>: <msg>`` (a :data:`fbagen.flow.options.Log`)."""
        self._line(msg)

    def __call__(self, what: str, done: int, total: int, note: str = "") -> None:
        now = self.clock()
        if what not in self._start:
            self._start[what] = self._shown[what] = now
            self._line(start_line(what))
        if done >= total:
            seconds = now - self._start.pop(what)
            self._shown.pop(what, None)
            self.times[what] = seconds
            self._line(done_line(what, seconds) + (f", {note}" if note else ""))
            return
        if done <= 0:
            return
        wait = REDRAW_S if self.tty else self.interval_s
        if now - self._shown[what] < wait:
            return
        self._shown[what] = now
        fill = self.width * done // total
        bar = "#" * fill + "." * (self.width - fill)
        text = (f"{what} [{bar}] {done}/{total}" + (f", {note}" if note else "")
                + f", {now - self._start[what]:.1f} s")
        if self.tty:
            self.stream.write(f"\r{self._prefix(text)}\x1b[K")
            self.stream.flush()
            self._bar_open = True
        else:
            self._line(text)

    def _prefix(self, text: str) -> str:
        return f"fbagen: {self.command}: {text}"

    def _line(self, text: str) -> None:
        head = "\r\x1b[K" if self._bar_open else ""
        self._bar_open = False
        self.stream.write(f"{head}{self._prefix(text)}\n")
        self.stream.flush()
