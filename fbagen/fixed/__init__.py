"""Fixed-point stage: formats, the datapath description, ranges, the bit-true model."""

# The bit-true loop's engines register themselves with the front (fbagen.fixed.loops).
from . import batch_engine, loop  # noqa: E402,F401

__all__ = ["batch_engine", "loop"]
