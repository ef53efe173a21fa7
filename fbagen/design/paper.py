"""The paper's scenarios (Liu et al., Sensors 2023, Figs. 4-6), defined once."""

from __future__ import annotations

from ..config import Scenario

__all__ = ["PAPER_SQUARES", "PAPER_SINES", "paper_square", "paper_sine"]

#: The squares' amplitudes in input units (Figs. 4 and 5), 10 Hz for 0.2 s.
PAPER_SQUARES = (0.5, 2.5)
#: The sines' frequencies in Hz (Fig. 6), at 1 input unit for four periods.
PAPER_SINES = (25.0, 200.0, 500.0)


def paper_square(amplitude: float, unit: str) -> Scenario:
    """The square of Figs. 4-5 with ``amplitude`` in ``unit``."""
    return Scenario(f"square {amplitude:g} {unit}", "square", 0.2, amplitude=amplitude,
                    frequency_hz=10.0)


def paper_sine(frequency_hz: float) -> Scenario:
    """The sine of Fig. 6 at ``frequency_hz``, 1 input unit, four periods and 10 ms."""
    return Scenario(f"sine {frequency_hz:g} Hz", "sine", 4.0 / frequency_hz + 0.01,
                    amplitude=1.0, frequency_hz=frequency_hz)
