"""Benchmark: latency, xc7 resources and timing of the hardware example's cores, before and after.

Both sides run in this one invocation: "before" is the fbagen package of a
git revision (default ``main``), extracted with ``git archive`` into a scratch
directory; "after" is this working tree. Each side only quantises the design
and emits each core's Verilog and latency (in a subprocess, ``PYTHONPATH`` =
that side's package), so a revision without :mod:`fbagen.export.timing` can
be measured: the Verilog of both sides is then timed by this tree's
:mod:`fbagen.export.timing` and counted by its :mod:`fbagen.export.synth`.

The cores: ``parallel``, ``serial1``/``serial2``/``serial4`` (MAC lanes) of
``--config`` (``examples/hardware.toml``), and ``runtime``: the core of
``--runtime-config`` (``examples/runtime.toml``, runtime coefficients). Per
core: latency (cycles), Yosys ``synth_xilinx -family xc7`` counts, the
``sta`` logic-only arrival (an estimate without routing), and with ``--ecp5``
the ECP5 Fmax after nextpnr place and route out of context (slow: about
2 min for a serial core, 11 min for the parallel one on 2 shared cores).
Results are cached by fbagen (``--no-cache``: run the tools again).

    python bench/bench_timing.py [--before main] [--cores serial1,parallel] [--ecp5] [--top]

The after side's ECP5 figure is of its ECP5 split (``Multiplier.MULT18X18D``);
``--top`` adds the whole pipeline at its pins on the ULX3S-85F (this tree's
``fbagen generate --board ulx3s_85f``: the bitstream build, nextpnr's report).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))        # "after" is this tree's fbagen

from fbagen.export.synth import synth_estimate  # noqa: E402
from revision import extract  # noqa: E402  (bench/, the script's own directory)
from fbagen.export.timing import XC7_ESTIMATE_NOTE, ecp5_timing, xc7_estimate  # noqa: E402

#: Core name -> (config: "hardware" or "runtime", architecture, lanes).
CORES: dict[str, tuple[str, str, int]] = {
    "parallel": ("hardware", "parallel", 1), "serial1": ("hardware", "serial", 1),
    "serial2": ("hardware", "serial", 2), "serial4": ("hardware", "serial", 4),
    "runtime": ("runtime", "", 1),
}
MODULE = "fbagen_core"

#: Runs inside each side's interpreter: argv = out dir, then ``name=config:arch:lanes:toml``.
PROBE = r"""
import json, sys
from pathlib import Path
from fbagen.config import Architecture, load_config
from fbagen.design.synthesis import design_controller
from fbagen.export.verilog import core_verilog
from fbagen.fixed.pipeline import fixed_design
from fbagen.hdl.core import ControllerCore
out, designs, rows = Path(sys.argv[1]), {}, {}
for spec in sys.argv[2:]:
    name, rest = spec.split("=", 1)
    which, arch, lanes, toml = rest.split(":", 3)
    if toml not in designs:
        cfg = load_config(toml)
        designs[toml] = (cfg, fixed_design(cfg, design_controller(cfg))[0])
    cfg, fd = designs[toml]
    kw = {}
    if which == "runtime":
        if not hasattr(cfg.hdl, "coefficients"):
            rows[name] = {"error": "no runtime coefficients at this revision"}
            continue
        arch, lanes, kw = cfg.hdl.architecture.value, cfg.hdl.lanes, \
            {"coefficients": cfg.hdl.coefficients}
    core = ControllerCore(datapath=fd.datapath, architecture=Architecture(arch),
                          lanes=int(lanes), **kw)
    (out / f"{name}.v").write_text(core_verilog(core, "fbagen_core"))
    rows[name] = {"latency": core.latency, "clock_hz": cfg.hdl.clock_hz,
                  "verilog": str(out / f"{name}.v")}
    try:                    # the ECP5's own product split, where the revision has one
        from fbagen.fixed.cost import Multiplier
    except ImportError:
        continue
    ecp5 = ControllerCore(datapath=fd.datapath, architecture=Architecture(arch),
                          lanes=int(lanes), multiplier=Multiplier.MULT18X18D, **kw)
    (out / f"{name}_ecp5.v").write_text(core_verilog(ecp5, "fbagen_core"))
    rows[name]["verilog_ecp5"] = str(out / f"{name}_ecp5.v")
print("JSON" + json.dumps(rows))
"""


def run_side(pythonpath: Path, specs: list[str], out: Path) -> dict:
    """Emit the cores of ``specs`` with the fbagen under ``pythonpath``; their rows."""
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, PYTHONPATH=str(pythonpath))
    # cwd is the side's tree too: ``python -c`` puts the working directory first on sys.path
    p = subprocess.run([sys.executable, "-c", PROBE, str(out), *specs], cwd=pythonpath,
                       env=env, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"probe failed under {pythonpath}: {p.stderr[-3000:]}")
    line = next(ln for ln in p.stdout.splitlines() if ln.startswith("JSON"))
    return json.loads(line[4:])


def measure(row: dict, ecp5: bool, seed: int) -> dict:
    """Resources, the xc7 estimate and (``ecp5``) the ECP5 Fmax of one emitted core."""
    if "error" in row:
        return row
    text = Path(row["verilog"]).read_text()
    res = synth_estimate(text, MODULE)
    est = xc7_estimate(text, MODULE, clock_hz=row["clock_hz"])
    out = {**row, "DSP48E1": res.dsp48e1, "LUT": res.lut, "FF": res.ff, "CARRY4": res.carry4,
           "xc7": est.as_json()}
    if ecp5:
        ecp5_text = Path(row.get("verilog_ecp5", row["verilog"])).read_text()
        out["ecp5"] = ecp5_timing(ecp5_text, MODULE, clock_hz=row["clock_hz"],
                                  seed=seed).as_json()
    return out


def measure_top(config: Path, seed: int) -> dict:
    """The whole pipeline at its pins on the ULX3S-85F: ``fbagen generate --board`` (its
    nextpnr report, seed 1) and the core's latency, from this tree."""
    with tempfile.TemporaryDirectory(prefix="fbagen-bench-top-") as d:
        p = subprocess.run([sys.executable, "-m", "fbagen.cli", "generate", str(config),
                            "--board", "ulx3s_85f", "-o", str(Path(d, "out"))], cwd=ROOT,
                           capture_output=True, text=True)
        js = Path(d, "out", "fbagen_top.json")
        if not js.is_file():        # exit 1 (timing not met) still writes the directory
            return {"error": p.stderr.strip().splitlines()[-1]}
        top = json.loads(js.read_text())
    clock = min(top["timing"]["clocks"], key=lambda c: c["fmax_hz"])
    return {"latency": top["latency"]["parts"]["core"]["latency_cycles"],
            "pins_latency": top["latency"]["cycles"], "ecp5": clock,
            "resources": top["resources"]}


def top_row(side: str, r: dict) -> str:
    """The top-level row (ECP5 at its pins; no xc7 figures)."""
    if "error" in r:
        return f"| top at the pins (ULX3S) | {side} | {r['error']} | | | | |"
    e = r["ecp5"]
    return (f"| top at the pins (ULX3S) | {side} | {r['latency']} (CNV to LDAC "
            f"{r['pins_latency']}) | ECP5: {r['resources'].get('MULT18X18D', '?')} MULT18X18D, "
            f"{r['resources'].get('LUT4', '?')} LUT4 | - | {e['fmax_hz'] / 1e6:.1f} MHz "
            f"({e['logic_ns']:.2f} + {e['routing_ns']:.2f} ns; {e['start']} -> {e['end']}) | "
            "no before (the board is new) |")


def ratio(r: dict, base: dict | None) -> str:
    """After against before, in this run: the ECP5 Fmax ratio and the xc7 arrival ratio."""
    if base is None or r is base or "error" in r or "error" in base:
        return "1 (baseline)" if r is base and "error" not in r else "-"
    parts = [f"arrival x{r['xc7']['logic_ns'] / base['xc7']['logic_ns']:.2f}"]
    if r.get("ecp5") and base.get("ecp5"):
        parts.insert(0, f"Fmax x{r['ecp5']['fmax_hz'] / base['ecp5']['fmax_hz']:.2f}")
    return ", ".join(parts)


def table_row(name: str, side: str, r: dict, base: dict | None = None) -> str:
    """One Markdown row; ``base`` is the same core's before-side row."""
    if "error" in r:
        return f"| {name} | {side} | {r['error']} | | | | |"
    x = r["xc7"]
    e = r.get("ecp5")
    ecp5 = (f"{e['fmax_hz'] / 1e6:.1f} MHz ({e['logic_ns']:.2f} + {e['routing_ns']:.2f} ns; "
            f"{e['start']} -> {e['end']})" if e else "-")
    return (f"| {name} | {side} | {r['latency']} | {r['DSP48E1']} / {r['LUT']} / {r['FF']} / "
            f"{r['CARRY4']} | {x['logic_ns']:.3f} ns ({x['logic_levels']} levels) | {ecp5} | "
            f"{ratio(r, base)} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default="main", help="git revision of the 'before' side")
    ap.add_argument("--config", default=str(ROOT / "examples" / "hardware.toml"))
    ap.add_argument("--runtime-config", default=str(ROOT / "examples" / "runtime.toml"))
    ap.add_argument("--cores", default=",".join(CORES),
                    help=f"comma-separated, of {', '.join(CORES)} (default: all)")
    ap.add_argument("--ecp5", action="store_true", help="ECP5 place and route too (slow)")
    ap.add_argument("--top", action="store_true",
                    help="the whole pipeline at its pins on the ULX3S-85F too (slow)")
    ap.add_argument("--seed", type=int, default=1, help="nextpnr's placer seed")
    ap.add_argument("--no-cache", action="store_true", help="run every tool again")
    args = ap.parse_args()
    names = [c for c in args.cores.split(",") if c]
    if bad := [c for c in names if c not in CORES]:
        ap.error(f"--cores: unknown core {bad[0]!r}; choose from {', '.join(CORES)}")
    if args.no_cache:
        os.environ["FBAGEN_CACHE"] = "off"
    tomls = {"hardware": Path(args.config).resolve(), "runtime": Path(args.runtime_config).resolve()}
    specs = [f"{n}={CORES[n][0]}:{CORES[n][1]}:{CORES[n][2]}:{tomls[CORES[n][0]]}" for n in names]
    with tempfile.TemporaryDirectory(prefix="fbagen-bench-timing-") as d:
        extract(args.before, Path(d, "tree"))
        sides = {f"before ({args.before})": run_side(Path(d, "tree"), specs, Path(d, "before")),
                 "after": run_side(ROOT, specs, Path(d, "after"))}
        results = {}
        for side, rows in sides.items():
            results[side] = {}
            for n in names:
                print(f"bench_timing: {side}, {n} ...", file=sys.stderr, flush=True)
                results[side][n] = measure(rows[n], args.ecp5, args.seed)
    top = None
    if args.top:
        print("bench_timing: after, the top at the pins (fbagen generate --board ulx3s_85f) ...",
              file=sys.stderr, flush=True)
        top = measure_top(Path(args.config).resolve(), args.seed)
    print(f"{Path(args.config).name} / {Path(args.runtime_config).name}: latency (cycles), "
          "synth_xilinx -family xc7 counts, Yosys sta arrival, ECP5 85k-6 nextpnr "
          f"out-of-context Fmax (seed {args.seed})")
    print("| core | side | latency | DSP48E1 / LUT / FF / CARRY4 | xc7 arrival (estimate) | "
          "ECP5 Fmax (logic + routing; path) | after / before |")
    print("|---|---|---|---|---|---|---|")
    before = next(iter(results.values()))
    for n in names:
        for side, res in results.items():
            print(table_row(n, side, res[n], before[n]))
    if top is not None:         # the board is new: there is no "before" to build
        print(top_row("after", top))
    print(f"\n{XC7_ESTIMATE_NOTE}.")


if __name__ == "__main__":
    main()
