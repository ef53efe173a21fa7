"""The sweep file: one-line errors naming the key, the cases and their draws, the true plant.

Nothing here designs a controller except the refusal tests (which refuse at
once), so the module runs in well under a second.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fbagen.config.sweep import (Distribution, ParamOp, Uncertainty, load_sweep, override,
                                 parse_sweep)
from fbagen.config.table import read_toml
from fbagen.errors import ConfigError
from fbagen.model import plant_from_tf
from fbagen.sweep import CaseStatus, build_design, case_key, evaluate_case, expand, true_plant

ROOT = Path(__file__).resolve().parents[2]
HARDWARE = ROOT / "examples" / "hardware.toml"
DOC = read_toml(HARDWARE, "design file")


def parse(data: dict):
    return parse_sweep(data, DOC, HARDWARE.parent, "hardware", "test")


def unc(name: str, **kw) -> dict:
    return {"name": name, **kw}


# ----------------------------------------------------------------- errors name the key

@pytest.mark.parametrize("data, message", [
    ({"sweep": {"draws": 0}, "uncertainty": [unc("gain_pct", values=[1.0])]},
     "sweep.draws must be an integer from 1 to 100000, not 0"),
    ({"sweep": {"seeds": 1}}, "sweep.seeds is not a known key (allowed here: draws, seed)"),
    ({"uncertainty": [unc("delay_samples", random={"distribution": "uniform", "low": -1,
                                                   "high": 1})]},
     "sweep.draws is missing (it must be a positive integer: an axis is drawn at random)"),
    ({"sweep": {"draws": 4}, "uncertainty": [unc("delay_samples", values=[0.0, 1.0])]},
     "sweep.draws must be 1 when no axis is drawn at random (give an axis a random table), "
     "not 4"),
    ({"uncertainty": [unc("delay")]},
     'uncertainty[0].name must be "delay_samples" or "natural_frequency_pct" or '
     '"damping_pct" or "gain_pct", not "delay"'),
    ({"uncertainty": [unc("gain_pct")]},
     "uncertainty[0] must give either uncertainty[0].values (a grid) or "
     "uncertainty[0].random (draws), not neither"),
    ({"uncertainty": [unc("gain_pct", values=[-100.0, 0.0])]},
     "uncertainty[0].values must keep gain_pct above -100 (percent), not -100.0"),
    ({"sweep": {"draws": 2}, "uncertainty": [unc("damping_pct", random={
        "distribution": "uniform", "low": 5.0, "high": -5.0})]},
     "uncertainty[0].random.high must be at least uncertainty[0].random.low (5), not -5.0"),
    ({"sweep": {"draws": 2}, "uncertainty": [unc("damping_pct", random={
        "distribution": "gauss", "mean": 0.0, "std": 1.0})]},
     'uncertainty[0].random.distribution must be "uniform" or "log_uniform" or "normal" or '
     '"integers", not "gauss"'),
    ({"uncertainty": [unc("gain_pct", values=[1.0]), unc("gain_pct", values=[2.0])]},
     'uncertainty[1].name must differ from uncertainty[0].name, not "gain_pct" again'),
    ({"parameter": [{"key": "mpc.q_stat", "op": "scale", "values": [0.1]}]},
     'parameter[0].key must name a key of the design file (op = "scale" multiplies its '
     'value), not "mpc.q_stat"'),
    ({"parameter": [{"key": "nope.x", "values": [1]}]},
     'parameter[0].key must name a key of the design file, not "nope.x"'),
    ({"parameter": [{"key": "model.hold", "op": "scale", "values": [2.0]}]},
     'parameter[0].key must name a number or a list of numbers for op = "scale", not '
     '"model.hold" (= "zoh")'),
    ({"parameter": [{"key": "mpc.r", "op": "times", "values": [2.0]}]},
     'parameter[0].op must be "set" or "scale", not "times"'),
    ({"parameter": [{"key": "mpc.r", "values": [1e-6, -1.0]}]},
     "parameter[0].values[1] = -1.0 makes the design file invalid: mpc.r must be positive "
     "(R must be positive definite), not -1.0"),
    ({"evaluate": {"duration_s": 5.0}},
     "evaluate.duration_s must be at most 1 s (a bit-true run per case), not 5.0"),
    ({"evaluate": {"delay_margin_samples": -1}},
     "evaluate.delay_margin_samples must be an integer from 0 to 20, not -1"),
    ({"evaluate": {"recovery": 1}}, "evaluate.recovery must be true or false, not 1"),
    ({"parameter": [{"key": "mpc.r", "values": [1e-6]},
                    {"key": "mpc.r", "op": "scale", "values": [2.0]}]},
     'parameter[1].key must differ from parameter[0].key, not "mpc.r" again'),
    ({"parameter": {"key": "mpc.r"}},
     "parameter must be an array of tables ([[parameter]]), not a table"),
])
def test_bad_sweep_file_names_the_key(data, message):
    with pytest.raises(ConfigError) as exc:
        parse(data)
    assert str(exc.value) == message


def test_load_sweep_reads_both_files(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text("[sweep]\ndraws = 3\n[[uncertainty]]\nname = \"gain_pct\"\n"
                 "random = { distribution = \"normal\", mean = 0.0, std = 5.0 }\n")
    spec, cfg = load_sweep(p, HARDWARE)
    assert (spec.n_cases, spec.sweep_name, cfg.name) == (3, "s", "hardware")
    assert spec.uncertainties[0].random.distribution is Distribution.NORMAL
    bad = tmp_path / "bad.toml"
    bad.write_text("[sweep\n")
    with pytest.raises(ConfigError, match=r"^sweep file '.*bad.toml' is not valid TOML"):
        load_sweep(bad, HARDWARE)


def test_example_sweep_file_is_valid():
    spec, _ = load_sweep(ROOT / "examples" / "sweep.toml", HARDWARE)
    assert spec.has_random and spec.n_cases == spec.draws
    assert {a.name for a in spec.uncertainties} == set(Uncertainty)
    assert spec.evaluate.recovery                 # the overload subset: on by default


# ----------------------------------------------------------------- cases

def test_override_scales_every_number_and_leaves_the_document_alone():
    out = override(DOC, "mpc.q_state", ParamOp.SCALE, 0.5)
    assert out["mpc"]["q_state"] == [0.5 * v for v in DOC["mpc"]["q_state"]]
    assert DOC["mpc"]["q_state"] == read_toml(HARDWARE, "x")["mpc"]["q_state"]


def test_grid_times_draws_and_draws_depend_on_their_index_only():
    axes = {"parameter": [{"key": "mpc.q_state", "op": "scale", "values": [1.0, 0.1]}],
            "uncertainty": [unc("delay_samples", random={"distribution": "uniform",
                                                         "low": -2.0, "high": 2.0}),
                            unc("gain_pct", values=[-5.0, 5.0])]}
    small = expand(parse({"sweep": {"draws": 2, "seed": 3}, **axes}))
    big = expand(parse({"sweep": {"draws": 5, "seed": 3}, **axes}))
    assert len(small) == 8 and len(big) == 20
    assert [c.case_id for c in big] == list(range(20))
    # each grid point repeats the same draws; more draws keep the first ones
    for c in small:
        twin = big[(c.case_id // 2) * 5 + c.draw]
        assert (twin.parameters, twin.uncertainty) == (c.parameters, c.uncertainty)
    delays = [c.offset(Uncertainty.DELAY_SAMPLES) for c in big[:5]]
    assert delays == [c.offset(Uncertainty.DELAY_SAMPLES) for c in big[5:10]]
    assert len(set(delays)) == 5 and all(-2 <= d <= 2 for d in delays)
    assert {c.offset(Uncertainty.GAIN_PCT) for c in big} == {-5.0, 5.0}
    other = expand(parse({"sweep": {"draws": 2, "seed": 4}, **axes}))
    assert other[0].uncertainty != small[0].uncertainty


def test_cache_key_changes_with_what_the_case_computes():
    base = {"sweep": {"draws": 2, "seed": 1}, "uncertainty": [unc("damping_pct", random={
        "distribution": "uniform", "low": -10.0, "high": 10.0})]}
    spec = parse(base)
    k0, k1 = (case_key(spec, c) for c in expand(spec))
    assert k0 != k1
    assert case_key(parse(base), expand(parse(base))[0]) == k0
    longer = parse({**base, "evaluate": {"duration_s": 0.03}})
    assert case_key(longer, expand(longer)[0]) != k0
    quick = parse({**base, "evaluate": {"recovery": False}})
    assert not quick.evaluate.recovery and case_key(quick, expand(quick)[0]) != k0


def test_integer_and_log_uniform_draws():
    spec = parse({"sweep": {"draws": 50, "seed": 0}, "uncertainty": [
        unc("delay_samples", random={"distribution": "integers", "low": -2, "high": 2}),
        unc("gain_pct", random={"distribution": "log_uniform", "low": 1.0, "high": 10.0})]})
    cases = expand(spec)
    assert {c.offset(Uncertainty.DELAY_SAMPLES) for c in cases} == {-2.0, -1.0, 0.0, 1.0, 2.0}
    g = np.array([c.offset(Uncertainty.GAIN_PCT) for c in cases])
    assert g.min() >= 1.0 and g.max() <= 10.0 and np.median(g) < 5.5


# ----------------------------------------------------------------- the true plant

def test_true_plant_moves_natural_frequency_damping_and_gain():
    p = plant_from_tf(5.917e8, (1.0, 1700.0, 2.495e6))
    q = true_plant(p, 10.0, -20.0, 5.0)
    m, c, k = (float(a[0, 0]) for a in (p.mass, p.damping, p.stiffness))
    m2, c2, k2 = (float(a[0, 0]) for a in (q.mass, q.damping, q.stiffness))
    np.testing.assert_allclose(np.sqrt(k2 / m2), 1.1 * np.sqrt(k / m), rtol=1e-12)
    np.testing.assert_allclose(c2 / (2 * np.sqrt(k2 * m2)), 0.8 * c / (2 * np.sqrt(k * m)),
                               rtol=1e-12)
    np.testing.assert_allclose(1 / m2, 1.05 / m, rtol=1e-12)


# ----------------------------------------------------------------- refusals are results

def test_a_refused_design_is_a_result_with_its_reason():
    product = build_design(DOC, str(HARDWARE.parent), "hardware",
                           (("observer.mode", ParamOp.SET, "full_state"),))
    assert product.refusal == "observer.mu_step_std is not a known key (allowed here: mode)"
    case = expand(parse({"sweep": {"draws": 1}, "uncertainty": [unc("gain_pct", random={
        "distribution": "normal", "mean": 0.0, "std": 1.0})]}))[0]
    r = evaluate_case(product, case, duration_s=0.001, step_amplitude=None,
                      delay_margin_samples=0)
    assert (r.status, r.reason, r.passed, r.stable) == (CaseStatus.REFUSED, product.refusal,
                                                        False, None)
    assert r.as_json()["status"] == "refused"
