"""``fbagen``'s entry point: parse, run the command, and turn every failure into one line."""

from __future__ import annotations

import os
import sys
import warnings

from ..errors import FbagenError
from . import commands
from .parser import build_parser

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``fbagen`` console script.

    User errors print one ``fbagen: error: ...`` line and return 2. Anything
    else is a bug: one ``fbagen: internal error: ...`` line and 1, or the
    traceback if ``FBAGEN_TRACEBACK`` is set.
    """

    debug = bool(os.environ.get("FBAGEN_TRACEBACK"))
    args = build_parser().parse_args(argv)

    def fail(kind: str, msg: object) -> None:
        text = " ".join(str(msg).split("\n")).strip()
        print(f"fbagen: {kind}: {text}", file=sys.stderr)

    try:
        with warnings.catch_warnings():
            if not debug:  # NumPy overflow chatter is not for the user
                warnings.simplefilter("ignore", RuntimeWarning)
            rc = getattr(commands, f"cmd_{args.command_name}")(args)
        sys.stdout.flush()  # a closed pipe shows up here, not at interpreter exit
        return rc
    except FbagenError as exc:
        fail("error", exc)
        return 2
    except KeyboardInterrupt:
        print("fbagen: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `fbagen design x.toml --json | head`
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except OSError as exc:  # writing --plot / --output
        if debug:
            raise
        where = f"{exc.filename!r}: " if exc.filename else ""
        fail("error", f"cannot access {where}{exc.strerror or exc}")
        return 2
    except MemoryError:
        if debug:
            raise
        fail("error", "out of memory (reduce mpc.horizon, the delay or the scenario's "
                      "duration_s)")
        return 2
    except Exception as exc:  # noqa: BLE001 -- a bug; still no traceback for the user
        if debug:
            raise
        fail("internal error", f"{type(exc).__name__}: {exc} (set FBAGEN_TRACEBACK=1 "
                               "for the traceback)")
        return 1
