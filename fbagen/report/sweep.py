"""The noise sweep as a markdown table and a trade-off plot.

Takes a :class:`fbagen.design.noise.NoiseSweep` and writes text or one PNG
(matplotlib, Agg backend); computes nothing itself.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..design.noise import NoisePoint, NoiseSweep  # noqa: E402
from .names import bandwidth_name, f_hat_bandwidth_name  # noqa: E402

__all__ = ["sweep_table", "point_lines", "tradeoff_plot"]


def _g(v: float | None, fmt: str = ".4g") -> str:
    return "-" if v is None else format(v, fmt)


def _same(a: NoisePoint, b: NoisePoint | None) -> bool:
    return b is not None and a.mu_step_std == b.mu_step_std \
        and a.adc_full_scale == b.adc_full_scale


def sweep_table(sw: NoiseSweep, chosen: NoisePoint | None = None,
                adc_margin: float = 3.0) -> str:
    """The sweep as a GitHub-markdown table, one row per point.

    ``ADC hr`` and ``DAC hr`` are the converters' headroom (full scale over the
    step's peak); the last column flags points whose ADC or DAC headroom is
    below ``adc_margin`` (``RAILS`` below 1) and the ``chosen`` point.
    """
    iu, du = sw.input_unit, sw.displacement_unit
    lo, hi = sw.noise_band_hz
    a = sw.step_amplitude
    head = [f"mu_step_std ({iu}/sample)", f"ADC FS (+-{du})", f"LSB ({du})", "rho",
            "BW U (Hz)", "BW F_hat (Hz)", f"floor U {lo:g}-{hi:g} Hz (ug/rtHz)",
            "floor F_hat (ug/rtHz)", "rms U to BW (ug)", "rms F_hat to BW (ug)",
            "rms U 0-Nyq (ug)", f"X peak {a:g} {iu} step ({du})", "ADC hr",
            f"U peak ({iu})", "DAC hr", "note"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in sw.rows:
        if not r.stable:
            note = "UNSTABLE"
        else:
            flags = []
            if r.adc_headroom <= 1:
                flags.append("ADC RAILS")
            elif r.adc_headroom < adc_margin:
                flags.append("ADC margin")
            if r.dac_headroom <= 1:
                flags.append("DAC SATURATES")
            elif r.dac_headroom < adc_margin:
                flags.append("DAC margin")
            if _same(r, chosen):
                flags.append("**chosen**")
            note = ", ".join(flags)
        cells = [_g(r.mu_step_std, "g"), _g(r.adc_full_scale, "g"), _g(r.adc_lsb, ".4g"),
                 _g(r.spectral_radius, ".4f"), _g(r.bandwidth_hz, ".1f"),
                 _g(r.bandwidth_f_hat_hz, ".0f"), _g(r.noise_floor_u_ug, ".3g"),
                 _g(r.noise_floor_f_hat_ug, ".3g"), _g(r.rms_u_to_bw_ug, ".3g"),
                 _g(r.rms_f_hat_to_bw_ug, ".3g"), _g(r.rms_u_total_ug, ".3g"),
                 _g(r.step_max_displacement, ".2f"), _g(r.adc_headroom, ".2f"),
                 _g(r.step_max_u, ".2f"), _g(r.dac_headroom, ".2f"), note]
        if _same(r, chosen):
            cells[:-1] = [f"**{c}**" for c in cells[:-1]]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def point_lines(p: NoisePoint, input_unit: str, displacement_unit: str,
                band: tuple[float, float], level_db: float,
                measured_bw_hz: float | None = None,
                measured_bw_f_hat_hz: float | None = None) -> list[str]:
    """Plain-text lines describing one design point (the design file's own)."""
    du, iu = displacement_unit, input_unit
    mu = "-" if p.mu_step_std is None else f"{p.mu_step_std:g} {iu}/sample"
    out = [f"observer mu_step_std: {mu}; ADC +-{p.adc_full_scale:g} {du}, "
           f"LSB {p.adc_lsb:.4g} {du}, noise {p.adc_noise_std:.4g} {du} rms "
           f"(quantisation + ADC noise); DAC +-{p.dac_full_scale:g} {iu}",
           f"spectral radius: {p.spectral_radius:.6f} "
           f"({'stable' if p.stable else 'UNSTABLE'})"]
    if not p.stable:
        return out

    def meas(v):
        return "" if v is None else f", measured in quantised simulation {v:.1f} Hz"
    out += [f"{bandwidth_name(level_db, ascii=True)} (reading U): analytic "
            f"{p.bandwidth_hz:.1f} Hz{meas(measured_bw_hz)}",
            f"{f_hat_bandwidth_name(level_db, ascii=True)}: analytic "
            f"{p.bandwidth_f_hat_hz:.1f} Hz{meas(measured_bw_f_hat_hz)}",
            f"noise floor {band[0]:g}-{band[1]:g} Hz: U {p.noise_floor_u_ug:.4g} ug/rtHz, "
            f"F_hat {p.noise_floor_f_hat_ug:.4g} ug/rtHz",
            f"rms noise to the bandwidth: U {p.rms_u_to_bw_ug:.4g} ug, "
            f"F_hat {p.rms_f_hat_to_bw_ug:.4g} ug; U 0-Nyquist {p.rms_u_total_ug:.4g} ug",
            f"{p.step_amplitude:g} {iu} step: X peak {p.step_max_displacement:.3f} {du} "
            f"(ADC headroom {p.adc_headroom:.2f}x), U peak {p.step_max_u:.3f} {iu} "
            f"(DAC headroom {p.dac_headroom:.2f}x)"]
    return out


def tradeoff_plot(sw: NoiseSweep, path: Path, chosen: NoisePoint | None = None,
                  adc_margin: float = 3.0, title: str = "") -> None:
    """Noise against bandwidth, one curve per ADC full scale, points labelled by mu.

    Three panels: the in-band noise floor of ``U``; the RMS noise of ``U`` up
    to its bandwidth; the RMS noise of ``F_hat`` up to its (wider) bandwidth.
    Filled markers leave ``adc_margin`` of ADC headroom for the step, hollow
    ones do not; the chosen point is a star.
    """
    lo, hi = sw.noise_band_hz
    panels = [("bandwidth_hz", "noise_floor_u_ug",
               f"U: noise floor {lo:g}-{hi:g} Hz (ug/rtHz)"),
              ("bandwidth_hz", "rms_u_to_bw_ug", "U: rms noise 0..bandwidth (ug)"),
              ("bandwidth_f_hat_hz", "rms_f_hat_to_bw_ug", "F_hat: rms noise 0..bandwidth (ug)")]
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.2))
    cmap = plt.get_cmap("viridis")
    nfs = len(sw.full_scales)
    for ax, (xk, yk, ylabel) in zip(axes, panels):
        for j, fs in enumerate(sw.full_scales):
            rows = [r for r in sw.rows if r.adc_full_scale == fs and r.stable]
            if not rows:
                continue
            rows.sort(key=lambda r: r.mu_step_std)
            col = cmap(j / max(nfs - 1, 1) * 0.9)
            x = np.array([getattr(r, xk) for r in rows])
            y = np.array([getattr(r, yk) for r in rows])
            ax.plot(x, y, "-", color=col, lw=1.2,
                    label=f"ADC +-{fs:g} {sw.displacement_unit}")
            for r, xi, yi in zip(rows, x, y):
                ok = r.adc_headroom >= adc_margin
                ax.plot(xi, yi, "o", ms=6, color=col, mfc=col if ok else "white")
                ax.annotate(f"{r.mu_step_std:g}", (xi, yi), textcoords="offset points",
                            xytext=(3, 4), fontsize=6, color=col)
        if xk == "bandwidth_hz" and sw.full_state_bandwidth_hz is not None:
            ax.axvline(sw.full_state_bandwidth_hz, color="0.4", ls=":", lw=1,
                       label=f"full state {sw.full_state_bandwidth_hz:.0f} Hz")
        if chosen is not None and chosen.stable:
            ax.plot(getattr(chosen, xk), getattr(chosen, yk), "*", ms=16, color="C3",
                    mec="k", zorder=5, label="chosen")
        ax.set_yscale("log")
        if xk == "bandwidth_f_hat_hz":
            ax.set_xscale("log")
        ax.set_xlabel((f_hat_bandwidth_name if xk == "bandwidth_f_hat_hz" else bandwidth_name)(
            sw.bandwidth_level_db) + " (Hz)")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    fig.suptitle(title or (f"Bandwidth vs noise: observer mu_step_std (labels, "
                           f"{sw.input_unit}/sample) x ADC full scale; {sw.adc_bits}-bit ADC, "
                           f"{sw.adc_noise_rms_lsb:g} LSB rms noise; hollow: ADC headroom "
                           f"< {adc_margin:g}x for a {sw.step_amplitude:g} {sw.input_unit} step"),
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
