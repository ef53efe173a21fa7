"""Command line: ``fbagen design|simulate|figures|noise|quantize|compare|generate|cosim|build``.

:mod:`.parser` declares the commands and flags, :mod:`.commands` runs them,
:mod:`.printing` formats what they print, :mod:`.app` is the entry point.
Only this package and :mod:`fbagen.config` know about argv and TOML. Every
user error ends in one line on stderr and exit code 2, never a traceback.
"""

from .app import main

__all__ = ["main"]
