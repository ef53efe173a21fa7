"""Noise of the readings: ADC (and DAC) quantisation through the closed loop.

The ADC sees ``X + v``. Its error ``v`` is modelled as white: uniform
quantisation of variance ``LSB^2 / 12`` plus the converter's own Gaussian noise
of ``noise_rms_lsb`` LSB, so ``sigma_v^2 = LSB^2 / 12 + (noise_rms_lsb LSB)^2``
and the one-sided PSD is ``2 T0 sigma_v^2`` per Hz. (The quantisation error is
white only when something dithers the converter: a fraction of an LSB of noise
is enough; a noiseless ADC at rest sits on one code.) The DAC rounding is
treated the same way (``LSB^2 / 12``).

Both go through the linear loop: ``U/v`` and ``F_hat/v`` are the responses of
:func:`fbagen.design.analysis.noise_response` (evaluated here in one batched
solve); the DAC rounding is an extra input probed from
:func:`fbagen.design.closed_loop.loop_step` itself. Output spectra are in
input units/sqrt(Hz) and in micro-g/sqrt(Hz).

Two facts the sweep shows, and that follow from the loop:

* Below the loop bandwidth the controller holds the *measured* displacement at
  zero, so ADC noise ``v`` looks like a displacement ``-v``, which the spring
  balances: ``U/v -> 1/G(0)`` (``G(0)`` the plant's static gain). The in-band
  noise floor is set by the ADC LSB alone, not by the observer.
* The observer tuning decides the noise near and above the bandwidth (the
  gain on ``X`` times the observer amplifies ``v`` by orders of magnitude up
  to Nyquist) and how far the proof mass moves on a step, which sets how small
  the ADC full scale, and so the LSB, may be.

Everything here is a pure function of the design; :func:`sweep` evaluates a
grid of observer tunings and ADC full scales, :func:`choose_point` picks one by
a stated rule, and :func:`measured_bandwidth_hz` / :func:`simulated_noise_psd`
measure the same figures in the quantised event-driven simulation.
"""

from .measure import measured_error_gain, measured_bandwidth_hz, simulated_noise_psd
from .model import (G0_MS2, UG_PER_UNIT, DEFAULT_MU_STEPS_G, DEFAULT_FULL_SCALES_UM, ug_per_unit,
                    default_grid, ConverterNoise, adc_noise, dac_noise, noise_transfer,
                    OutputNoise, output_noise, loop_noise, band_rms_asd, integrated_rms,
                    ErrorSpectrum, measurement_error_spectrum)
from .sweeps import (NoisePoint, evaluate_point, NoiseSweep, point_config, sweep, ChoiceRule,
                     choose_point)

__all__ = ["G0_MS2", "UG_PER_UNIT", "ug_per_unit", "ConverterNoise", "adc_noise", "dac_noise",
           "OutputNoise", "output_noise", "noise_transfer", "loop_noise", "band_rms_asd",
           "integrated_rms", "ErrorSpectrum", "measurement_error_spectrum", "NoisePoint", "NoiseSweep",
           "evaluate_point", "sweep", "choose_point", "ChoiceRule", "DEFAULT_MU_STEPS_G",
           "DEFAULT_FULL_SCALES_UM", "default_grid", "point_config",
           "measured_error_gain", "measured_bandwidth_hz", "simulated_noise_psd"]
