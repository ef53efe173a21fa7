"""``--design``: what is not a description of the telemetry frame is one line naming the path."""

import json

import pytest

from fbagen.errors import FbagenError
from fbagen.monitor import load_format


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
