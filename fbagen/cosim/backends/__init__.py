"""The built-in co-simulation backends; importing this package registers each of them.

- :mod:`.amaranth`: Amaranth's own simulator (pysim), the embedded default;
- :mod:`.verilator`: the emitted Verilog in Verilator, with a generated C++ harness;
- :mod:`.icarus`: the emitted Verilog in Icarus Verilog, with generated testbenches.

Each calls :func:`fbagen.cosim.registry.register_backend` at import; the front
(:mod:`fbagen.cosim.front`) finds them through the registry only.
"""

from . import amaranth, icarus, verilator

__all__ = ["amaranth", "icarus", "verilator"]
