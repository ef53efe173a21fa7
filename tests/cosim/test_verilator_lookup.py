"""Issue 28: whether a Verilator run will build its model is known without building it (the
cosim and build notes say "about a minute" only then)."""

from __future__ import annotations

import os


def test_the_verilator_build_is_looked_up_without_building(tmp_path, monkeypatch):
    from fbagen.cosim.backends import verilator_harness as vh
    monkeypatch.setattr(vh, "verilator_command", lambda: (["verilator"], dict(os.environ)))
    monkeypatch.setattr(vh, "_verilator_version", lambda prefix: "Verilator 5.0")
    args = ("module m; endmodule\n", "m", "int main() {}\n")
    assert vh.build_harness(*args, cache=tmp_path, lookup=True) is None
    assert list(tmp_path.iterdir()) == []                         # nothing built or made
    key = vh._cache_key({"m.v": args[0], "harness.cpp": args[2],
                         "waivers.vlt": vh.waiver_config(),
                         **{h: (vh.data_dir("sim") / h).read_text() for h in vh.SIM_HEADERS}},
                        vh.BuildFlags(), ("verilator",))
    exe = tmp_path / key[:32] / "obj" / "Vharness"
    exe.parent.mkdir(parents=True)
    exe.write_text("")
    found = vh.build_harness(*args, cache=tmp_path, lookup=True)
    assert found is not None and found.cached and found.executable == exe
