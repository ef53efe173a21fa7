"""The truth plant: the continuous plant sampled exactly, driven by a ZOH DAC.

Between two samples the plant sees the acceleration ``F(t)`` (linear or
constant over the period) minus the held DAC force. With a delay
``tau = l T0 - eps`` the DAC value ``U(k - l)`` acts for the first
``T0 - eps`` of the period and ``U(k - l + 1)`` for the last ``eps``; both
pieces, and the ``F`` integrals, are exact block matrix exponentials.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from .discretise import DelaySplit, expm_integral, split_delay
from .plant import Plant

__all__ = ["TruthPlant", "truth_plant", "LoopSetup", "sine_input_vector", "plant_step",
           "force_in_effect", "plant_step_terms", "drive_terms"]


@dataclass(frozen=True, eq=False)
class TruthPlant:
    """``x(k+1) = phi x - gam_old U(k-l) - gam_new U(k-l+1) + psi0 F0 + psi1 F1``.

    ``x = [X, X']``; ``F0``/``F1`` are the acceleration at the start and (left
    limit) at the end of the period.
    """

    plant: Plant
    delay: DelaySplit
    phi: np.ndarray
    gam_old: np.ndarray
    gam_new: np.ndarray
    psi0: np.ndarray
    psi1: np.ndarray

    @property
    def n_axes(self) -> int:
        """Number of axes."""
        return self.plant.n_axes

    def with_delay(self, tau: float) -> "TruthPlant":
        """The same plant with the loop delay ``tau`` (seconds): ``truth_plant(plant, tau, T0)``.

        Only the split of the DAC force between the two values held within a period
        depends on the delay, so ``phi`` and the ``F`` terms are kept; the result
        equals a fresh :func:`truth_plant` bit for bit. A delay that splits as this
        one does (the hardware's analog plus digital delay, adding up to the design
        delay) gives this very plant.
        """
        delay = split_delay(tau, self.delay.t0)
        if delay == self.delay:
            return self
        a1, b1 = self.plant.first_order()
        gam_t0 = expm_integral(a1, b1, delay.t0)[1]
        gam_eps = expm_integral(a1, b1, delay.eps)[1] if delay.eps > 0 else np.zeros_like(b1)
        return TruthPlant(self.plant, delay, self.phi, gam_t0 - gam_eps, gam_eps, self.psi0,
                          self.psi1)


@dataclass(frozen=True, eq=False)
class LoopSetup:
    """What every closed loop of one design shares: the truth plant and the converters.

    Made once from the design file (:func:`fbagen.design.synthesis.loop_setup`) and
    carried by the design's products (:attr:`fbagen.fixed.design.FixedDesign.setup`),
    so no stage derives the truth plant or reads the converters' formats again.

    Attributes
    ----------
    truth : TruthPlant
        The plant at the design delay ``plant.delay_s``.
    adc_lsb, adc_bits : float, int
        The ADC: displacement per code, and its word length.
    dac_lsb, dac_bits : float, int
        The DAC: input units (force) per code, and its word length.
    """

    truth: TruthPlant
    adc_lsb: float
    adc_bits: int
    dac_lsb: float
    dac_bits: int

    @property
    def t0(self) -> float:
        """The sample period ``T0`` (seconds)."""
        return self.truth.delay.t0

    @property
    def delay_samples(self) -> int:
        """The loop delay ``l`` in whole samples (``tau = l T0 - eps``)."""
        return self.truth.delay.samples


def truth_plant(plant: Plant, tau: float, t0: float) -> TruthPlant:
    """Build the exact sampled truth plant for delay ``tau`` (seconds)."""
    delay = split_delay(tau, t0)
    a1, b1 = plant.first_order()
    nx, m = b1.shape
    phi, gam_t0 = expm_integral(a1, b1, t0)
    gam_eps = expm_integral(a1, b1, delay.eps)[1] if delay.eps > 0 else np.zeros_like(b1)
    blk = np.zeros((nx + 2 * m, nx + 2 * m))
    blk[:nx, :nx] = a1
    blk[:nx, nx:nx + m] = b1
    blk[nx:nx + m, nx + m:] = np.eye(m) / t0
    foh = expm(blk * t0)[:nx, nx + m:]              # int e^{A s} B (T0 - s)/T0 ds
    return TruthPlant(plant, delay, phi, gam_t0 - gam_eps, gam_eps, gam_t0 - foh, foh)


def sine_input_vector(truth: TruthPlant, omega: float) -> np.ndarray:
    """Exact ``x(k+1)`` increment for ``F(t) = exp(j omega t)``, per unit ``F(k)``.

    ``int_0^T0 e^{A (T0 - s)} B e^{j omega s} ds = (j omega I - A)^-1 (e^{j omega T0} I - phi) B``.
    """
    a1, b1 = truth.plant.first_order()
    nx = a1.shape[0]
    z = np.exp(1j * omega * truth.delay.t0)
    return np.linalg.solve(1j * omega * np.eye(nx) - a1, (z * np.eye(nx) - truth.phi) @ b1)


def plant_step(truth: TruthPlant, x: np.ndarray, past, u_now: np.ndarray,
               wx: np.ndarray) -> np.ndarray:
    """``x(k+1)`` of the truth plant.

    ``past(d)`` returns the DAC value ``U(k - d)`` (``d >= 1``); ``u_now`` is
    ``U(k)``, which acts within this period only when ``l = 1`` and ``eps > 0``.
    """
    lt = truth.delay.samples
    u_new = past(lt - 1) if lt >= 2 else u_now
    return truth.phi @ x - truth.gam_old @ past(lt) - truth.gam_new @ u_new + wx


def plant_step_terms(phi, gam_old, gam_new, x, u_old, u_new, wx) -> list:
    """``x(k+1)`` component by component, in one fixed order of IEEE operations.

    ``x(k+1)[i] = ((sum_j phi[i][j] x[j] - sum_j gam_old[i][j] u_old[j])
    - sum_j gam_new[i][j] u_new[j]) + wx[i]``, every sum left to right. Each
    argument is indexable by component (``phi[i][j]``, ``x[j]``) and each
    component is a float or a numpy array over a batch of runs, so one run
    (floats) and a batch (arrays, also with per-run coefficients) round
    identically: a matrix product through BLAS would not (its kernels fuse
    multiply-adds, differently per CPU). The bit-true closed loops
    (:func:`fbagen.fixed.loop.run_fixed_loop` and :mod:`fbagen.fixed.batch`)
    step the plant with it; otherwise it is :func:`plant_step`.
    """
    out = []
    for i in range(len(phi)):
        row = phi[i]
        acc = row[0] * x[0]
        for j in range(1, len(row)):
            acc = acc + row[j] * x[j]
        for j in range(len(gam_old[i])):
            acc = acc - gam_old[i][j] * u_old[j]
        for j in range(len(gam_new[i])):
            acc = acc - gam_new[i][j] * u_new[j]
        out.append(acc + wx[i])
    return out


def drive_terms(psi0, psi1, f0, f1) -> list:
    """The acceleration's part of ``x(k+1)``, component by component (see :func:`plant_step_terms`).

    ``wx[i] = sum_j psi0[i][j] f0[j] + sum_j psi1[i][j] f1[j]``, left to right;
    ``f0[j]``, ``f1[j]`` are the inputs' components (floats or arrays).
    """
    out = []
    for i in range(len(psi0)):
        a = psi0[i][0] * f0[0]
        for j in range(1, len(psi0[i])):
            a = a + psi0[i][j] * f0[j]
        b = psi1[i][0] * f1[0]
        for j in range(1, len(psi1[i])):
            b = b + psi1[i][j] * f1[j]
        out.append(a + b)
    return out


def force_in_effect(truth: TruthPlant, past) -> np.ndarray:
    """The DAC value the plant feels just before sample ``k``.

    With ``eps = 0`` the update of ``U(k - l)`` lands just after the sample.
    """
    lt = truth.delay.samples
    return past(lt) if truth.delay.eps > 0 else past(lt + 1)

