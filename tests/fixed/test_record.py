"""The datapath record round-trips exactly, and so does what a retune needs of the hardware."""

from __future__ import annotations

import json

import pytest

from fbagen.config import load_config
from fbagen.fixed.record import datapath_from_record, datapath_record
from fbagen.fixed.retune import FixedFormats, formats_of, hardware_values, retune


def test_datapath_record_round_trips_through_json(runtime_fd, hw):
    for dp in (runtime_fd.datapath, hw[2].datapath):
        back = datapath_from_record(json.loads(json.dumps(datapath_record(dp))))
        assert back.nodes == dp.nodes and back.ops == dp.ops
        assert back.updates == dp.updates and back.inputs == dp.inputs
        assert back.outputs == dp.outputs


def test_a_bad_record_is_refused():
    with pytest.raises(ValueError, match="must be version 1, not 7"):
        datapath_from_record({"version": 7})
    with pytest.raises(ValueError, match="malformed datapath record"):
        datapath_from_record({"version": 1, "nodes": [{"name": "x"}]})


def test_retune_from_the_recovered_formats_equals_the_one_from_memory(
        runtime_cfg, runtime_fd, runtime_retune, tuned_toml):
    rec = json.loads(json.dumps(formats_of(runtime_fd, hardware_values(runtime_cfg))
                                .to_record()))
    formats = FixedFormats.from_record(rec)
    r = retune(load_config(tuned_toml), formats)
    assert r.values == runtime_retune.values and r.set_id == runtime_retune.set_id
    assert r.one_step_rms_lsb == runtime_retune.one_step_rms_lsb
