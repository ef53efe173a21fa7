"""Frequency-domain figures of a datapath loop (bandwidth of the reading)."""

from __future__ import annotations

import numpy as np
import scipy.optimize

from ..model.truth import sine_input_vector
from .linear import LinearLoop

__all__ = ["reading_error", "bandwidth_of"]


def reading_error(loop: LinearLoop, freq_hz: np.ndarray) -> np.ndarray:
    """``(F - U(k - l))/F`` for ``F = exp(j w t)``, with ``U`` the DAC output.

    The acceleration drives the plant exactly over each period
    (:func:`~fbagen.model.truth.sine_input_vector`), as in the float analysis, so
    a float-coefficient loop gives the float design's figures.
    """
    a, _, c, _ = loop.matrices
    t0 = loop.truth.delay.t0
    ell = loop.truth.delay.samples
    j = loop.node_names.index(loop.dp.output("dac"))
    nx = 2 * loop.n                       # the plant state leads the loop state
    out = np.empty(len(np.atleast_1d(freq_hz)), complex)
    eye = np.eye(a.shape[0])
    for k, f in enumerate(np.atleast_1d(freq_hz)):
        z = np.exp(2j * np.pi * f * t0)
        w = np.zeros(a.shape[0], complex)
        w[:nx] = sine_input_vector(loop.truth, 2 * np.pi * f)[:, 0]
        u = c[j] @ np.linalg.solve(z * eye - a, w)
        out[k] = 1 - loop.dac_lsb * u * z ** -ell
    return out


def bandwidth_of(loop: LinearLoop, level_db: float = -10.0) -> float:
    """Lowest frequency at which ``|F - U(k - l)|/|F|`` reaches ``level_db``."""
    t0 = loop.truth.delay.t0
    lin = 10 ** (level_db / 20)
    grid = np.geomspace(1.0, 0.45 / t0, 300)
    vals = np.abs(reading_error(loop, grid))
    above = np.nonzero(vals >= lin)[0]
    if len(above) == 0:
        return float(grid[-1])
    i = above[0]
    if i == 0:               # already there at the grid's first frequency (a very slow loop)
        return float(grid[0])
    f = lambda x: abs(reading_error(loop, np.array([x]))[0]) - lin  # noqa: E731
    return float(scipy.optimize.brentq(f, grid[i - 1], grid[i], xtol=1e-6))
