"""PNG figures: the paper's Figs. 3-6 and scenario runs.

Only :mod:`matplotlib` with the non-interactive Agg backend; every function
takes data and a path, writes one PNG and returns nothing.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..design.analysis import phase_deg  # noqa: E402
from .names import ERROR_DEF  # noqa: E402
from .panels import reading_axes  # noqa: E402

__all__ = ["bode_plot", "scenario_plot", "displacement_plot", "overlay_plot"]


def _save(fig, path: Path) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def bode_plot(freq_hz: np.ndarray, curves: dict[str, np.ndarray], path: Path,
              level_db: float = -10.0,
              title: str = f"Measurement error e/F, {ERROR_DEF}") -> None:
    """Magnitude and phase of complex responses (paper Fig. 3)."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for label, h in curves.items():
        ax1.semilogx(freq_hz, 20 * np.log10(np.abs(h)), label=label)
        ax2.semilogx(freq_hz, phase_deg(h), label=label)
    ax1.axhline(level_db, color="k", ls=":", lw=1, label=f"{level_db:g} dB")
    ax1.set_ylabel("magnitude (dB)")
    ax1.set_title(title)
    ax1.legend(fontsize=8)
    ax1.grid(True, which="both", alpha=0.3)
    ax2.set_ylabel("phase (deg)")
    ax2.set_xlabel("frequency (Hz)")
    ax2.grid(True, which="both", alpha=0.3)
    _save(fig, path)


def scenario_plot(t: np.ndarray, f: np.ndarray, measured: np.ndarray, x: np.ndarray,
                  path: Path, title: str, unit: str = "g", xunit: str = "um",
                  extra: dict[str, np.ndarray] | None = None, ell: int = 0) -> None:
    """Input against the delay-aligned reading, their error on its own axis, and the
    displacement (Figs. 4-6). The first ``ell`` samples have no reading yet."""
    fig, (ax1, ax_e, ax2) = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True,
                                         gridspec_kw={"height_ratios": [2, 1.2, 1.6]})
    reading_axes(ax1, ax_e, t, f, measured, title, unit, ell)
    for label, y in (extra or {}).items():
        ax1.plot(t * 1e3, y, ":", label=label)
    ax1.set_ylabel(f"acceleration ({unit})")
    ax1.legend(fontsize=8, loc="upper right")
    ax1.grid(alpha=0.3)
    ax_e.grid(alpha=0.3)
    ax2.plot(t * 1e3, x, color="C3")
    ax2.set_ylabel(f"displacement X ({xunit})")
    ax2.set_xlabel("time (ms)")
    ax2.grid(alpha=0.3)
    _save(fig, path)


def overlay_plot(panels: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]], path: Path,
                 unit: str = "g", ell: int = 0) -> None:
    """Several (title, t, input, reading) panels in one figure (Figs. 4 and 6), each with
    the error ``e = F - U(k-l)`` on its own axis below."""
    n = len(panels)
    fig, axes = plt.subplots(2 * n, 1, figsize=(7, 3.4 * n),
                             gridspec_kw={"height_ratios": [2, 1.1] * n})
    for k, (title, t, f, m) in enumerate(panels):
        ax, ax_e = axes[2 * k], axes[2 * k + 1]
        reading_axes(ax, ax_e, t, f, m, title, unit, ell)
        ax.sharex(ax_e)
        ax.tick_params(labelbottom=False)
        for a in (ax, ax_e):
            a.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
        ax_e.legend(fontsize=7, loc="upper right")
    axes[-1].set_xlabel("time (ms)")
    _save(fig, path)


def displacement_plot(series: list[tuple[str, np.ndarray, np.ndarray]], path: Path,
                      xunit: str = "um", title: str = "Displacement of the proof mass") -> None:
    """Displacement traces (Figs. 5 and 6d)."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for label, t, x in series:
        ax.plot(t * 1e3, x, label=label)
    ax.set_xlabel("time (ms)")
    ax.set_ylabel(f"X ({xunit})")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    _save(fig, path)
