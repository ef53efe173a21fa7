"""The fixed-against-float comparison figure (``fbagen compare --plot``)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .names import ERROR_DEF, RATIO  # noqa: E402
from .panels import one_step_asd_axes, one_step_time_axes, spectra_axes  # noqa: E402

__all__ = ["compare_figure", "compare_plot"]


def compare_figure(data, unit: str = "g", band: tuple[float, float] | None = None,
                   rms: dict | None = None):
    """Four panels: the measurement-error Bode (float and fixed), the one-step error's ASD
    against the ADC floor, the one-step error in time, and the measurement-error spectra."""
    fig, ax = plt.subplots(2, 2, figsize=(12, 8.5))
    a = ax[0, 0]
    a.semilogx(data.freq_hz, 20 * np.log10(np.abs(data.bode_float)), label="float")
    a.semilogx(data.freq_hz, 20 * np.log10(np.abs(data.bode_fixed)), "--", label="fixed")
    a.axhline(-10, color="k", ls=":", lw=1)
    a.set(title=f"Measurement error e/F, {ERROR_DEF}", xlabel="frequency (Hz)",
          ylabel=f"{RATIO} (dB)")
    a.legend(fontsize=8)
    a.grid(True, which="both", alpha=0.3)
    one_step_asd_axes(ax[0, 1], data, unit, band)
    ax[0, 1].grid(True, which="both", alpha=0.3)
    one_step_time_axes(ax[1, 0], data, unit)
    ax[1, 0].grid(alpha=0.3)
    spectra_axes(ax[1, 1], data, unit, rms)
    ax[1, 1].grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def compare_plot(data, path: Path, unit: str = "g", band: tuple[float, float] | None = None,
                 rms: dict | None = None) -> None:
    """Write :func:`compare_figure` to ``path`` (PNG)."""
    fig = compare_figure(data, unit, band, rms)
    fig.savefig(path, dpi=100)
    plt.close(fig)
