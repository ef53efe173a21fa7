"""Co-simulation: the generated core in closed loop, checked against the bit-true model.

:mod:`~fbagen.cosim.front` is the one front (:func:`~fbagen.cosim.front.cosimulate`,
:func:`~fbagen.cosim.front.cosimulate_top`, :func:`~fbagen.cosim.front.replay`);
:mod:`~fbagen.cosim.registry` names the backends (:class:`~fbagen.cosim.registry.Backend`)
and :mod:`~fbagen.cosim.backends` registers the built-in ones (Amaranth, Verilator,
Icarus); :mod:`~fbagen.cosim.env` is the sensor around the core (truth plant, ADC,
DAC) or replayed ADC codes; :mod:`~fbagen.cosim.check` the word-for-word comparison.
"""

from . import backends

__all__ = ["backends"]
