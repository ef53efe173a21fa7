"""The figures of ``fbagen build``'s report, as PNG bytes.

Matplotlib with the Agg backend; each function takes data and returns the
PNG's bytes (nothing is written). The PNGs are byte-identical for the same
data: no ``Software`` metadata chunk, no timestamps.
"""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..design.analysis import phase_deg  # noqa: E402
from .names import ERROR_DEF, F_HAT_RATIO, RATIO  # noqa: E402
from .panels import one_step_asd_axes, one_step_time_axes, reading_axes, spectra_axes  # noqa: E402

__all__ = ["png_bytes", "bode_png", "scenarios_figure", "scenarios_png", "error_figure",
           "error_png", "DPI"]

#: Resolution of every figure (dots per inch).
DPI = 90

_STYLE = {"axes.grid": True, "grid.alpha": 0.3, "axes.spines.top": False,
          "axes.spines.right": False, "font.size": 9, "legend.fontsize": 8,
          "svg.hashsalt": "fbagen"}


def png_bytes(fig) -> bytes:
    """The figure as PNG bytes (deterministic), and the figure closed."""
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=DPI, metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def _db(h: np.ndarray) -> np.ndarray:
    return 20 * np.log10(np.maximum(np.abs(h), 1e-300))


def bode_png(curves: dict[str, tuple[np.ndarray, np.ndarray]], level_db: float = -10.0) -> bytes:
    """Magnitude and phase of the measurement error ``e/F``, one line per curve; a curve
    whose label names :data:`~fbagen.report.names.F_HAT_RATIO` is the error of the
    observer's reading F̂, and the title and axis name it too."""
    with plt.rc_context(_STYLE):
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6.2), sharex=True)
        styles = ["-", "-", "--", ":"]
        for k, (label, (f, h)) in enumerate(curves.items()):
            ls = styles[k % len(styles)]
            a1.semilogx(f, _db(h), ls, label=label, lw=1.4)
            a2.semilogx(f, phase_deg(h), ls, label=label, lw=1.4)
        a1.axhline(level_db, color="k", ls=":", lw=1, label=f"{level_db:g} dB")
        f_hat = any(F_HAT_RATIO in label for label in curves)
        a1.set_ylabel(f"{RATIO}{', ' + F_HAT_RATIO if f_hat else ''} (dB)")
        a1.set_title(f"Measurement error e/F, {ERROR_DEF}"
                     + ("; of the reading F̂: (F − F̂)/F" if f_hat else ""))
        a1.legend(loc="lower right")
        a2.set_ylabel("phase (deg)" if f_hat else "phase of e/F (deg)")
        a2.set_xlabel("frequency (Hz)")
        return png_bytes(fig)


def scenarios_figure(runs, unit: str, xunit: str, title: str, ell: int = 0):
    """Per run: input against the delay-aligned reading, and their error on its own axis;
    then the displacements. ``runs`` have ``name``, ``t``, ``f``, ``measured`` and ``x``."""
    n = len(runs)
    fig = plt.figure(figsize=(9, 3.1 * n + 2.3))
    gs = fig.add_gridspec(2 * n + 1, 1, height_ratios=[2.0, 1.1] * n + [2.0])
    for k, r in enumerate(runs):
        ax_sig = fig.add_subplot(gs[2 * k])
        ax_err = fig.add_subplot(gs[2 * k + 1], sharex=ax_sig)
        reading_axes(ax_sig, ax_err, r.t, r.f, r.measured, r.name, unit, ell)
        ax_sig.tick_params(labelbottom=False)
    ax = fig.add_subplot(gs[-1])
    for r in runs:
        ax.plot(r.t * 1e3, r.x, label=r.name, lw=1.0)
    ax.set_title(f"Displacement of the proof mass X ({xunit})", fontsize=10)
    ax.set_ylabel(xunit)
    ax.set_xlabel("time (ms)")
    ax.legend(loc="upper right")
    fig.suptitle(title, fontsize=11)
    return fig


def scenarios_png(runs, unit: str, xunit: str, title: str, ell: int = 0) -> bytes:
    """:func:`scenarios_figure` as PNG bytes."""
    with plt.rc_context(_STYLE):
        return png_bytes(scenarios_figure(runs, unit, xunit, title, ell))


def error_figure(data, unit: str = "g", band: tuple[float, float] | None = None,
                 rms: dict | None = None):
    """Fixed against float (``data``: ``CompareData``): the one-step error in time and its
    ASD against the ADC floor (top), the ASD of each closed-loop run's measurement error
    (bottom). ``band`` (Hz) adds in-band values to the labels, ``rms`` the runs' RMS."""
    fig = plt.figure(figsize=(13, 9))
    gs = fig.add_gridspec(2, 2)
    one_step_time_axes(fig.add_subplot(gs[0, 0]), data, unit)
    one_step_asd_axes(fig.add_subplot(gs[0, 1]), data, unit, band)
    spectra_axes(fig.add_subplot(gs[1, :]), data, unit, rms)
    return fig


def error_png(data, unit: str = "g", band: tuple[float, float] | None = None,
              rms: dict | None = None) -> bytes:
    """:func:`error_figure` as PNG bytes."""
    with plt.rc_context(_STYLE):
        return png_bytes(error_figure(data, unit, band, rms))
