"""Command line: ``fbagen design|simulate|figures|noise|quantize|compare|generate|cosim|build``.

:mod:`.parser` declares the commands and flags, :mod:`.commands` runs them,
:mod:`.printing` formats what they print, :mod:`.app` is the entry point.
Only this package and :mod:`fbagen.config` know about argv and TOML. Every
user error ends in one line on stderr and exit code 2, never a traceback.
"""

import os

# One BLAS thread unless the caller says otherwise, set before NumPy loads: OpenBLAS's
# threaded kernels sum in another order, so the output bytes would depend on the
# machine's core count, and fbagen's matrices are small enough that its threads only
# slow them down (tests/conftest.py does the same, with the figures).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from .app import main  # noqa: E402

__all__ = ["main"]
