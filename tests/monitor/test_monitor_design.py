"""``--design``: what is not a description of the telemetry frame is one line naming the path."""

import json
import sys

import pytest

from fbagen.cli.app import main
from fbagen.errors import FbagenError
from fbagen.monitor import FrameFormat, StatusField, load_format

FMT = FrameFormat(sync=0xA5, sequence_bits=8, accel_bits=20, accel_bytes=3, accel_offset=2,
                  status_bits=12, status_bytes=2, status_offset=5, frame_bytes=7,
                  status_fields=(StatusField("count", 0, 12),), accel_lsb=2.0 ** -10,
                  accel_unit="g", frame_rate_hz=1000.0, baud=1e6)


@pytest.mark.parametrize("content, message", [
    ("[1, 2]", "monitor: --design {p} is not a JSON object"),
    ('{"module": "x"}', "monitor: --design {p} is neither a fbagen_top.json nor a capture's .json"),
    ('{"telemetry": {"baud": 4e6}}',
     "monitor: {p} has no telemetry.layout (it was written by an older fbagen; generate it "
     "again)"),
    ('{"telemetry": {"layout": {}}}',
     "monitor: no core description (a JSON with a status port) beside {p}"),
    ('{"format": "fbagen-telemetry-format/1", "sync": 165}',
     "monitor: --design {p} does not describe the telemetry frame (KeyError: 'status_fields')"),
    ("not json", "monitor: --design {p} is not a readable JSON file (Expecting value: line 1 "
                 "column 1 (char 0))"),
])
def test_a_bad_description_is_one_line(tmp_path, content, message):
    p = tmp_path / "fbagen_top.json"
    p.write_text(content)
    with pytest.raises(FbagenError) as e:
        load_format(p)
    assert str(e.value) == message.format(p=repr(str(p)))


def test_a_missing_description_is_named(tmp_path):
    with pytest.raises(FbagenError) as e:
        load_format(tmp_path / "nothing.json")
    assert str(e.value) == f"monitor: --design '{tmp_path / 'nothing.json'}' does not exist"
    (tmp_path / "fbagen_top.json").write_text(json.dumps({"telemetry": {"layout": {}}}))
    (tmp_path / "core.json").write_text(json.dumps({"ports": [{"name": "status"}]}))
    with pytest.raises(FbagenError) as e:
        load_format(tmp_path)
    assert str(e.value).startswith(f"monitor: --design '{tmp_path / 'fbagen_top.json'}' does "
                                   f"not describe the telemetry frame (KeyError: ")


def test_without_pyserial_the_port_is_one_line(tmp_path, monkeypatch, capsys):
    # pyserial is imported only for --port: without it, one line saying how to get it.
    design = tmp_path / "capture.bin.json"
    design.write_text(json.dumps(FMT.as_json()))
    monkeypatch.setitem(sys.modules, "serial", None)        # `import serial` fails
    assert main(["monitor", "--port", "/dev/ttyUSB1", "--design", str(design)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.splitlines() == [
        "fbagen: error: monitor: --port needs pyserial, which is not installed "
        "(pip install 'pyserial>=3.5,<4')"]


def _capture(tmp_path, fmt: FrameFormat, frames: int = 64):
    """A capture of ``frames`` frames in ``fmt`` and its ``.json`` beside it."""
    data = b"".join(bytes([fmt.sync, k % 256]) + (k * 3).to_bytes(fmt.accel_bytes, "little")
                    + (0).to_bytes(fmt.status_bytes, "little") for k in range(frames))
    cap = tmp_path / "capture.bin"
    cap.write_bytes(data)
    (tmp_path / "capture.bin.json").write_text(json.dumps(fmt.as_json()))
    return cap


def test_a_decimated_stream_is_said_to_alias(tmp_path, capsys):
    # Issue 28: every 35th sample, no anti-alias filter: the PSD above 500 Hz folds in.
    from dataclasses import replace
    msg = ("the telemetry is one sample in 35 (35000 Hz / 35 = 1000 frames/s), with no "
           "anti-alias filter: the acceleration above 500 Hz folds into the PSD and the Allan "
           "deviation (the hardware has no decimation filter yet)")
    cap = _capture(tmp_path, replace(FMT, decimation=35))
    assert main(["monitor", "--file", str(cap), "--json"]) == 0
    out, err = capsys.readouterr()
    assert err.splitlines() == [f"fbagen: warning: {msg}"]
    assert json.loads(out)["warnings"] == [msg]


def test_a_stream_of_every_sample_has_no_warning(tmp_path, capsys):
    from dataclasses import replace
    cap = _capture(tmp_path, replace(FMT, decimation=1))
    assert main(["monitor", "--file", str(cap), "--json"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and json.loads(out)["warnings"] == []


def test_a_description_without_the_decimation_still_warns(tmp_path, capsys):
    cap = _capture(tmp_path, FMT)                  # an older capture's .json: no decimation
    assert main(["monitor", "--file", str(cap)]) == 0
    assert capsys.readouterr().err.splitlines() == [
        "fbagen: warning: the telemetry is 1000 frames/s of single samples (this description "
        "does not give the decimation), with no anti-alias filter: the acceleration above "
        "500 Hz folds into the PSD and the Allan deviation (the hardware has no decimation "
        "filter yet)"]


def test_the_decimation_is_read_from_the_hardware_description():
    from fbagen.monitor import format_from_descriptions
    top = {"clock_hz": 100e6, "cycles_per_sample": 1000,
           "telemetry": {"decimation": 35, "baud": 1e6, "layout": {
               "sync": 0xA5, "sequence_bits": 8, "accel_bits": 20, "accel_bytes": 3,
               "accel_offset": 2, "status_bits": 12, "status_bytes": 2, "status_offset": 5,
               "frame_bytes": 7}, "status_fields": [{"name": "count", "bits": [0, 11]}]}}
    core = {"scaling": {"accel": {"lsb": 2.0 ** -10, "unit": "g"}}}
    fmt = format_from_descriptions(top, core)
    assert fmt.decimation == 35 and FrameFormat.from_dict(fmt.as_json()).decimation == 35
