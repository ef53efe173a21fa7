"""The fixed design of the hardware example against its spec, and the refusals."""

import dataclasses
import re

import numpy as np
import pytest

from fbagen.design.synthesis import design_controller
from fbagen.errors import DesignError
from fbagen.design.controller import controller_step
from fbagen.fixed.compare import float_state, limit_cycle_amplitude, one_step_error, shock_recovery
from fbagen.fixed.design import DSP_COEF_BITS
from fbagen.fixed.pipeline import fixed_design, run_fixed_scenario
from fbagen.fixed.comparison import compare_summary
from fbagen.fixed.summary import quantize_summary


def test_hardware_spec_is_met(hw):
    cfg, _, fd, err, _ = hw
    assert fd.overflow_proved
    assert err.rms_lsb <= cfg.fixed.rms_error_budget_lsb
    assert fd.noise_ratio_db <= cfg.fixed.noise_ratio_db
    assert fd.pole_shift <= cfg.fixed.pole_tol
    assert fd.spectral_radius["fixed"] < 1


def test_one_step_error_is_the_float_controller_step_per_sample(hw):
    """The vectorised one-step error equals controller_step evaluated sample by sample."""
    cfg, _, fd, _, _ = hw
    sc = dataclasses.replace(cfg.scenario("square_2g5"), duration_s=0.003)
    run = run_fixed_scenario(cfg, fd, sc)
    got = one_step_error(fd, run)
    u_name, = fd.realisation.integrators
    iu, f_u = run.state_names.index(u_name), fd.datapath.fmt(u_name).frac_bits
    want = [run.states[k + 1][iu] * 2.0 ** -f_u
            - controller_step(fd.design, float_state(fd, run.state_names, run.states[k]),
                              np.array([run.adc[k] * fd.adc_lsb]))[1][0] / fd.dac_lsb
            for k in range(len(run.states) - 1)]
    assert got.samples == len(want) == 299
    np.testing.assert_allclose(got.errors, want, rtol=0, atol=1e-9)
    assert np.max(np.abs(want)) > 0.01          # the errors are not all zero


@pytest.fixture(scope="module")
def compared(hw):
    cfg, _, fd, _, _ = hw
    return compare_summary(cfg, fd, cfg.scenario("square_2g5"))


def test_compare_figures(hw, compared):
    cfg, _, fd, _, _ = hw
    s, data = compared
    assert s.overflow_proved and sum(s.saturation_events.values()) == 0
    assert s.rms_error_dac_lsb <= 0.5
    assert s.bandwidth_change_pct <= 1.0
    assert 600 < s.bandwidth_hz.fixed < 620          # measured 608.43 Hz (retuned)
    # In the loop, the datapath's rounding noise is below the ADC quantisation floor.
    assert s.rounding_noise_asd_ug_rthz_in_band < s.adc_floor_ug_rthz_in_band
    # Closed-loop statistics: fixed and float (quantised ADC) errors agree to 1 %.
    rms = s.measurement_error_rms
    assert rms["fixed"] == pytest.approx(rms["float, quantised ADC"], rel=0.01)
    np.testing.assert_allclose(np.abs(data.bode_fixed), np.abs(data.bode_float), rtol=0.01)


@pytest.mark.parametrize("factor, limit_s", [(10, 0.03), (4, 0.01)], ids=["10x", "4x"])
def test_over_range_shock_saturates_counts_and_recovers(hw, factor, limit_s):
    """10x (25 g) and 4x (10 g) full scale for 1 ms: saturation is counted, codes stay on
    the rails, the loop recovers (measured 5.57 ms at 10x, 5.16 ms at 4x)."""
    cfg, _, fd, _, truth = hw
    s = shock_recovery(fd, truth, factor * cfg.fixed.input_full_scale)
    assert s.total_events > 0 and sum(s.saturation_events.values()) >= s.total_events
    dac = fd.datapath.fmt("dac")
    assert s.dac.min() >= dac.min_code and s.dac.max() <= dac.max_code
    assert s.recovery_time_s is not None and s.recovery_time_s < limit_s


def test_limit_cycle_is_the_adc_quantiser_not_the_datapath(hw):
    """At zero input, no noise, the fixed loop's settled oscillation is no larger than a
    datapath with 8 more fraction bits everywhere gives (the ADC quantiser's own cycle)."""
    cfg, design, fd, _, truth = hw
    fine = dataclasses.replace(cfg, fixed=dataclasses.replace(
        cfg.fixed, frac_bits={g: b + 8 for g, b in fd.word_lengths.frac.items()}))
    fd_fine, _ = fixed_design(fine, design)
    coarse, ref = limit_cycle_amplitude(fd, truth), limit_cycle_amplitude(fd_fine, truth)
    assert coarse <= max(ref * 1.25, ref + 2), (coarse, ref)


def test_quantize_summary_tables(hw):
    cfg, _, fd, err, _ = hw
    q = quantize_summary(cfg, fd, err)
    assert q.overflow_proved and len(q.proof) == len(fd.datapath.nodes)
    for c in q.coefficients:
        assert c.coef_bits <= q.word_lengths.coef_bits
        assert c.rel_error <= 2.0 ** -(c.coef_bits - 2)
        assert abs(c.integer) < 2 ** (c.coef_bits - 1)
    assert q.dsp_fit.multiplies == len(q.coefficients)
    for row in q.dsp_fit.not_fitting:
        assert row.tiles > 1
        assert min(row.data_bits, row.coef_bits) > DSP_COEF_BITS or \
            max(row.data_bits, row.coef_bits) > 25


def test_word_lengths_minimise_dsp_tiles(hw):
    """Issue 13: the parallel core takes 43 DSP48E1 tiles (81 with one width and a plain
    multiply per product), the 1-lane serial core 2; every criterion still holds.

    The delay-buffer words stay 29 bits (dac.bits + 1 integer bits, the held coil's jump,
    and the 8 fraction bits the in-band noise budget needs), past the DSP48E1's 25-bit
    port, so the 10 buffer products take two tiles each; ``mu1_hat`` and the oldest slot,
    which every row reads with opposite coefficients, are one state ``mu1_hat - dU(k-l)``
    and one product per row (6 tiles fewer than 49)."""
    cfg, _, fd, err, _ = hw
    rm = quantize_summary(cfg, fd, err).resource_model
    assert rm.parallel.before.tiles == 81          # one width, plain $mul
    assert rm.parallel.after.tiles == 43
    assert rm.serial_1.after.tiles <= 2
    dp = fd.datapath
    assert dp.fmt("du_km1").width == 29
    assert fd.word_lengths.term_coef_bits == {}                # nothing a narrower one saves
    assert fd.baseline_datapath is None                        # so no one-width baseline kept
    # the buffer holds the applied increment's format, not the increment's
    assert dp.fmt("du_km1") == dp.fmt("du_eff")
    (d, a, b), = dp.differences
    assert (a, b) == ("muhat", "du_km10")
    for op in dp.ops:
        if op.dst in ("du", "xhat_next", "vhat_next"):
            assert d in op.srcs and a not in op.srcs and b not in op.srcs


def _with(cfg, **fixed):
    return dataclasses.replace(cfg, fixed=dataclasses.replace(cfg.fixed, **fixed))


def test_refuses_unprovable_input_range(hw):
    cfg, design, *_ = hw
    with pytest.raises(DesignError) as exc:
        fixed_design(_with(cfg, input_full_scale=10.0), design)
    assert re.fullmatch(
        r"fixed\.input_full_scale: overflow not provable: (for inputs within \+-10 g the "
        r"integrator U can reach [\d.]+ g, beyond the DAC full scale 32 \(lower "
        r"fixed\.input_full_scale or raise dac\.full_scale\)|the displacement can reach [\d.]+ "
        r"um, beyond the ADC full scale 50 \(lower fixed\.input_full_scale or raise "
        r"adc\.full_scale\))", str(exc.value)), str(exc.value)


def test_refuses_too_few_fraction_bits(hw):
    cfg, design, *_ = hw
    with pytest.raises(DesignError) as exc:
        fixed_design(_with(cfg, noise_ratio_db=-60.0, max_frac_bits=4), design)
    assert re.fullmatch(r"fixed\.noise_ratio_db: node group '(xhat|vhat|muhat|u)' would need "
                        r"more than fixed\.max_frac_bits = 4 fraction bits to bring the rounding "
                        r"noise \((whole band|1-100 Hz)\) to -60 dB: it stays at -?[\d.]+ dB, "
                        r"[\d.]+ dB too high", str(exc.value)), str(exc.value)


def test_refuses_unmeetable_budget(hw):
    cfg, design, *_ = hw
    with pytest.raises(DesignError) as exc:
        fixed_design(_with(cfg, rms_error_budget_lsb=1e-6, max_frac_bits=14, max_coef_bits=20,
                           coef_bits=18), design)
    assert re.fullmatch(r"fixed\.rms_error_budget_lsb: the one-step error is [\d.e-]+ DAC LSB "
                        r"RMS with 14 fraction bits on U and 20-bit coefficients "
                        r"\(fixed\.max_coef_bits\), above the budget 1e-06", str(exc.value)), \
        str(exc.value)


def test_refuses_multi_axis(hw):
    cfg, design, *_ = hw
    from fbagen.config import parse_config
    import tomllib
    data = tomllib.loads((cfg.base_dir / "hardware.toml").read_text())
    plant = data["plant"]
    del plant["transfer_function"]
    plant.update(mass=[[1.69e-9, 0.0], [0.0, 1.69e-9]], damping=[[2.87e-6, 0.0], [0.0, 2.87e-6]],
                 stiffness=[[4.2e-3, 0.0], [0.0, 4.2e-3]])
    c2 = parse_config(data, cfg.base_dir)
    with pytest.raises(DesignError) as exc:
        fixed_design(c2, design_controller(c2))
    assert str(exc.value) == "plant: the fixed-point controller supports one axis per core, not 2"


def test_coefficient_sensitivity_falls_with_width(hw):
    """Wider coefficients move the dominant poles less, in both realisations."""
    from fbagen.fixed.summary import coefficient_sensitivity
    _, _, fd, _, truth = hw
    rows = coefficient_sensitivity(fd, truth, widths=(10, 22))
    by = {(r.coef_bits, r.form): r for r in rows}
    for form in ("delta", "direct"):
        assert by[(22, form)].pole_shift_pct < by[(10, form)].pole_shift_pct / 10
        assert by[(22, form)].pole_shift_pct < 100 * fd.spec.pole_tol


def test_noise_floor_matches_the_analytic_model(hw, compared):
    """Zero input, one shared ADC noise record: the measured in-band floor of U is the
    analytic ADC floor (plus rounding), for the float and the bit-true controllers."""
    s, _ = compared
    nf = s.noise_floor_ug_rthz
    m = nf.measured
    assert m["fixed"] == pytest.approx(nf.analytic_adc_and_rounding, rel=0.12)
    assert m["float, quantised ADC"] == pytest.approx(nf.analytic_adc, rel=0.12)
    assert nf.analytic_rounding < 0.1 * nf.analytic_adc        # -20 dB in band


def test_rounding_noise_model_is_verified_by_simulation(hw):
    """With every fraction at 0 bits the datapath's rounding dominates the in-band floor;
    the bit-true loop's measured floor must then follow the analytic rounding model."""
    from fbagen.fixed.comparison import noise_floor_check
    cfg, design, *_ = hw
    coarse = _with(cfg, frac_bits={"xhat": 0, "vhat": 0, "muhat": 0, "u": 0},
                   rms_error_budget_lsb=10.0)
    fd, _ = fixed_design(coarse, design)
    nf = noise_floor_check(coarse, fd)
    assert nf.analytic_rounding > 2 * nf.analytic_adc          # rounding dominates
    assert nf.measured["fixed"] == pytest.approx(nf.analytic_adc_and_rounding, rel=0.19)
    assert nf.measured["fixed"] > 1.5 * nf.measured["float, quantised ADC"]


def test_every_spectrum_has_its_own_frequency_axis(hw):
    """The budget scenario (short records): each ASD has as many points as its axis."""
    from fbagen.fixed.pipeline import budget_scenario
    cfg, _, fd, _, _ = hw
    _, data = compare_summary(cfg, fd, budget_scenario(cfg))
    assert data.spectra
    for label, (f, asd) in data.spectra.items():
        assert len(f) == len(asd), label
