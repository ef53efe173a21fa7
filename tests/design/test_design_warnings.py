"""Issue 28: what ``fbagen design`` says of a design's assumptions (an open-loop unstable
plant) and the observer gain it reports, labelled."""

from __future__ import annotations

import json
from pathlib import Path

from fbagen.cli.app import main

ROOT = Path(__file__).resolve().parents[2]
HARDWARE = ROOT / "examples" / "hardware.toml"


def test_design_json_labels_the_observer_gain(capsys):
    assert main(["design", str(HARDWARE), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["observer_state_labels"] == ["X", "dX", "mu1"]
    assert len(s["observer_gain"]) == 3 and len(s["observer_gain"][0]) == 1


def test_an_open_loop_unstable_plant_is_said(tmp_path, capsys):
    text = HARDWARE.read_text()
    old = "denominator = [1.0, 1700.0, 2.495e6]"
    assert old in text
    p = tmp_path / "negative.toml"
    p.write_text(text.replace(old, "denominator = [1, 1700, -2.495e6]"))
    msg = ("the plant is open-loop UNSTABLE, a pole at s = +943.7 1/s (a negative stiffness: "
           "plant.transfer_function.denominator[2] < 0): only the closed loop holds the proof "
           "mass; while the DAC saturates or the controller is in reset it runs away")
    assert main(["design", str(p), "--json"]) == 0
    out, err = capsys.readouterr()
    assert msg in json.loads(out)["warnings"]
    assert f"fbagen: warning: {msg}" in err.splitlines()


def test_a_stable_plant_has_no_such_warning():
    from fbagen.config import load_config
    from fbagen.design.summary import _plant_warnings
    assert _plant_warnings(load_config(HARDWARE)) == []
