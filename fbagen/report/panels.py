"""Axes shared by the report's figures, ``fbagen figures``, ``simulate`` and ``compare``.

Each function draws on axes it is given and returns nothing; the callers lay
out the figure and write it. Matplotlib only, Agg backend.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import numpy as np  # noqa: E402

from .names import ERROR  # noqa: E402
from .text import scenario_text  # noqa: E402

__all__ = ["reading_axes", "one_step_time_axes", "one_step_asd_axes", "spectra_axes",
           "band_rms", "ASD_LABEL"]

#: The y label of every amplitude spectral density.
ASD_LABEL = "ASD (µg/√Hz)"


def band_rms(f: np.ndarray, asd: np.ndarray, band: tuple[float, float]) -> float:
    """RMS average of an ASD over ``band`` (Hz): the "floor" of that band."""
    sel = (f >= band[0]) & (f <= band[1])
    return float(np.sqrt(np.mean(asd[sel] ** 2))) if np.any(sel) else float("nan")


def reading_axes(ax_sig, ax_err, t: np.ndarray, f: np.ndarray, measured: np.ndarray,
                 title: str, unit: str, ell: int = 0) -> None:
    """The input and the delay-aligned reading on ``ax_sig``, their difference on ``ax_err``.

    The two traces of ``ax_sig`` lie on top of each other wherever the loop
    follows, so the error ``e = F - U(k-l)`` gets its own axis and scale. The
    first ``ell`` samples have no reading yet (the pipeline fills) and are left
    out of the error.
    """
    ms = t * 1e3
    ax_sig.plot(ms, f, label="input F", lw=2.2, color="C0", alpha=0.45)
    ax_sig.plot(ms, measured, "--", label="reading U(k−l)", lw=1.1, color="C1")
    ax_sig.set_title(title, fontsize=10)
    ax_sig.set_ylabel(unit)
    ax_sig.legend(loc="upper right", fontsize=8)
    e = np.asarray(f, float) - np.asarray(measured, float)
    e[:ell] = np.nan
    ax_err.plot(ms, e, lw=0.9, color="C3", label=f"error {ERROR}")
    ax_err.axhline(0.0, color="0.5", lw=0.6)
    ax_err.set_ylabel(f"e ({unit})")
    ax_err.legend(loc="upper right", fontsize=8)


def one_step_time_axes(ax, data, unit: str) -> None:
    """The one-step error of ``U`` (fixed minus float) against time, in DAC LSB."""
    n = min(len(data.t), len(data.one_step))
    ax.plot(data.t[:n] * 1e3, data.one_step[:n], lw=0.5)
    ax.set(title=f"One-step error of U, fixed − float\n{scenario_text(data.scenario, unit)}",
           xlabel="time (ms)", ylabel="DAC LSB")


def one_step_asd_axes(ax, data, unit: str, band: tuple[float, float] | None = None) -> None:
    """The one-step error's ASD, per sample and through the loop, against the ADC floor.

    The ADC floor and the datapath rounding are analytic ASDs at the DAC
    output *in closed loop*; the one-step error is measured per sample, before
    the loop acts on it. Set against the floor is the one-step error run
    through the same linear closed loop (``data.one_step_closed_ug``); the
    per-sample ASD is drawn thin and dashed for reference.
    """
    f = data.psd_freq[1:]
    closed = data.one_step_closed_ug

    def lab(text, asd):
        return text if band is None else \
            f"{text}: {band_rms(f, asd[1:], band):.2g} in {band[0]:g}–{band[1]:g} Hz"
    ax.loglog(f, data.error_asd_ug[1:], "--", color="C0", lw=0.7, alpha=0.6,
              label=lab("one-step error per sample (open loop)", data.error_asd_ug))
    if closed is not None:
        ax.loglog(f, closed[1:], color="C0", lw=1.2,
                  label=lab("one-step error through the loop", closed))
    ax.loglog(f, data.rounding_ug[1:], color="C1", lw=1,
              label=lab("datapath rounding, closed loop", data.rounding_ug))
    ax.loglog(f, data.adc_floor_ug[1:], color="C2", lw=1.6,
              label=lab("ADC quantisation floor, closed loop", data.adc_floor_ug))
    ax.set(title=f"Fixed − float at U against the ADC floor\n"
                 f"{scenario_text(data.scenario, unit)}",
           xlabel="frequency (Hz)", ylabel=ASD_LABEL)
    ax.legend(loc="upper left", fontsize=7,
              title=None if band is None else "in-band values in µg/√Hz", title_fontsize=7)


def spectra_axes(ax, data, unit: str, rms: dict | None = None) -> None:
    """The ASD of the measurement error ``e`` of each closed-loop run, Welch (Hann).

    ``data.spectra`` maps a label to ``(f, asd)`` in ug/sqrt(Hz), each on its
    own frequency axis. The runs agree closely, so the traces are drawn from
    wide and light to thin and dashed; ``rms`` (label -> RMS of ``e`` in
    ``unit``, the comparison summary's ``measurement_error_rms``) goes into
    the labels.
    """
    styles = [dict(lw=3.0, alpha=0.35), dict(lw=1.4, alpha=0.9), dict(lw=1.0, ls="--")]
    for k, (label, (ff, asd)) in enumerate(data.spectra.items()):
        text = label if not rms or label not in rms else f"{label}: {rms[label]:.5g} {unit} RMS"
        ax.loglog(ff[1:], asd[1:], label=text, **styles[k % len(styles)])
    ax.set(title=f"Measurement error {ERROR}, closed loop\n"
                 f"{scenario_text(data.scenario, unit)}; Welch, Hann window",
           xlabel="frequency (Hz)", ylabel=ASD_LABEL)
    ax.legend(loc="lower left", fontsize=7)
