"""The noise figures measured in the quantised event-driven simulation, to check the model."""

from __future__ import annotations

import math

import numpy as np
import scipy.signal

from ..analysis import spectral_radius
from ..closed_loop import Engine, Loop, simulate

__all__ = ["measured_error_gain", "measured_bandwidth_hz", "simulated_noise_psd"]


def _settle_samples(loop: Loop, tol: float = 1e-6) -> int:
    rho = spectral_radius(loop.linear())
    return int(min(20000, max(200, math.ceil(math.log(tol) / math.log(max(rho, 1e-3))))))


def measured_error_gain(loop: Loop, freq_hz: float, amplitude: float = 1.0, *,
                        cycles: int = 10, seed: int = 0, output: str = "mu1",
                        engine: Engine = Engine.EVENT) -> float:
    """``|mu1|/A`` (or ``|F - F_hat|/A``) at ``freq_hz``, fitted from a simulated run.

    The loop runs as given (with its ADC/DAC quantisers and saturation if on),
    with ADC noise of ``loop.adc.noise_rms``, for a sine ``F = A sin(w t)``
    (linear between samples). After the transient, a least-squares fit of
    ``a sin + b cos + c`` to the error over ``cycles`` periods gives its
    amplitude at the stimulus frequency.
    """
    t0 = loop.design.t0
    n = loop.n_axes
    settle = _settle_samples(loop)
    n_fit = int(math.ceil(cycles / (freq_hz * t0)))
    k = np.arange(settle + n_fit + 1)
    w = 2 * np.pi * freq_hz * t0
    s = amplitude * np.sin(w * k)
    f0 = np.zeros((k.size - 1, n))
    f1 = np.zeros((k.size - 1, n))
    f0[:, 0], f1[:, 0] = s[:-1], s[1:]
    rng = np.random.default_rng(seed)
    v = rng.normal(0.0, loop.adc.noise_rms, f0.shape) if loop.adc.noise_rms > 0 else None
    r = simulate(loop, f0, f1, v, engine)
    if output == "mu1":
        err = r.mu1[settle:, 0]
    elif output == "F_hat":
        err = r.f[settle:, 0] - r.f_hat[settle:, 0]
    else:
        raise ValueError(f"output must be 'mu1' or 'F_hat', not {output!r}")
    kk = k[settle:-1]
    basis = np.column_stack([np.sin(w * kk), np.cos(w * kk), np.ones(kk.size)])
    coef, *_ = np.linalg.lstsq(basis, err, rcond=None)
    return float(np.hypot(coef[0], coef[1]) / abs(amplitude))


def measured_bandwidth_hz(loop: Loop, guess_hz: float, level_db: float = -10.0, *,
                          amplitude: float = 1.0, span: float = 0.1, refine: int = 2,
                          output: str = "mu1", seed: int = 0, cycles: int = 10) -> float:
    """The ``level_db`` bandwidth measured in simulation around ``guess_hz``.

    Simulates sines at ``guess * (1 - span), guess, guess * (1 + span)`` (widening
    until the level is bracketed), interpolates the crossing linearly in
    (log f, dB), then refines it ``refine`` times by regula falsi on further
    simulated points.
    """
    nyquist = 0.5 / loop.design.t0

    def gain_db(f):
        if not 0 < f < nyquist:
            raise RuntimeError(f"the {level_db:g} dB level is not crossed between "
                               f"{guess_hz * (1 - span):g} Hz and Nyquist")
        g = measured_error_gain(loop, f, amplitude, cycles=cycles, seed=seed, output=output)
        if g == 0:
            raise ValueError(f"the {output} error is exactly zero at {f:g} Hz (a full-state "
                             "design has F_hat = F): there is no bandwidth to measure")
        return 20 * math.log10(g)

    pts = {f: gain_db(f) for f in (guess_hz * (1 - span), guess_hz, guess_hz * (1 + span))}
    for _ in range(8):
        fs = sorted(pts)
        if pts[fs[0]] < level_db <= pts[fs[-1]]:
            break
        f_new = fs[0] * (1 - span) if pts[fs[0]] >= level_db else fs[-1] * (1 + span)
        pts[f_new] = gain_db(f_new)
    else:
        raise RuntimeError(f"could not bracket the {level_db:g} dB level around {guess_hz:g} Hz")

    def bracket():
        fs = sorted(pts)
        for a, b in zip(fs, fs[1:]):
            if pts[a] < level_db <= pts[b]:
                return a, b
        raise RuntimeError("the measured error is not monotone near the level")

    def cross(a, b):
        la, lb = math.log(a), math.log(b)
        return math.exp(la + (level_db - pts[a]) * (lb - la) / (pts[b] - pts[a]))

    a, b = bracket()
    f = cross(a, b)
    for _ in range(refine):
        pts[f] = gain_db(f)
        a, b = bracket()
        f = cross(a, b)
    return float(f)


def simulated_noise_psd(loop: Loop, n_samples: int, *, seed: int = 0, nperseg: int = 16384,
                        engine: Engine = Engine.EVENT) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Welch one-sided PSDs of ``U`` and ``F_hat`` with zero input.

    The loop runs as given (quantisers on if configured) with Gaussian ADC noise
    of ``loop.adc.noise_rms``; the first settling stretch is dropped.
    Returns ``(freq_hz, {"U": psd, "F_hat": psd})`` in input unit^2/Hz.
    """
    n = loop.n_axes
    settle = _settle_samples(loop)
    rng = np.random.default_rng(seed)
    f = np.zeros((n_samples + settle, n))
    v = rng.normal(0.0, loop.adc.noise_rms, f.shape) if loop.adc.noise_rms > 0 else None
    r = simulate(loop, f, f, v, engine)
    fs = 1.0 / loop.design.t0
    out = {}
    for k, x in (("U", r.u[settle:, 0]), ("F_hat", r.f_hat[settle:, 0])):
        freq, out[k] = scipy.signal.welch(x, fs, nperseg=nperseg, detrend="constant")
    return freq, out
