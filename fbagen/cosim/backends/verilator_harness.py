"""Generated C++ Verilator harnesses: render, build (cached), run, and their files.

Generic over the design under test; :mod:`~fbagen.cosim.backends.verilator_core`
uses it for the controller core, and a top-level harness (SPI bus-functional
models in C++) can use it unchanged:

* :func:`fbagen.resources.render` renders ``hdl_templates/<name>`` (Jinja2,
  ``StrictUndefined``); :func:`data_dir` finds ``hdl_templates/`` and
  ``sim/`` in the repository or, in a wheel, under ``fbagen/_data/``.
* :func:`build_harness` compiles Verilog + a C++ main (which includes the
  static headers of ``sim/``: ``fbagen_plant.h``, the truth plant;
  ``fbagen_io.h``, file formats) with ``verilator --cc --exe --build`` and
  caches the executable, keyed by the SHA-256 of everything that goes into it.
* :func:`run_harness` runs it; :func:`write_plant_file`,
  :func:`write_codes_file` and :func:`read_trace` are the file formats.

Build cache: ``$FBAGEN_CACHE/verilator/<key>/`` if ``FBAGEN_CACHE`` is set,
else ``~/.cache/fbagen/verilator/<key>/``; each entry holds the sources, the
Verilator output and ``build.json``. Deleting the folder is always safe.

Input files (little-endian, read by ``sim/fbagen_plant.h``)
------------------------------------------------------------
``FBAGENP1`` (the closed loop): int64 ``nx, lag, samples, adc_bits``; double
``adc_lsb, dac_lsb``; double ``phi[nx*nx]`` (row-major), ``gam_old[nx]``,
``gam_new[nx]``, ``wx[samples*nx]`` (row-major), ``noise[samples]``.
``FBAGENR1`` (replay): int64 ``samples``, int64 ``codes[samples]``.
``FBAGENC1`` (faults, optional): int64 ``samples``, then int64 ``override[samples]``,
``code[samples]``, ``valid[samples]``, ``reset[samples]`` (:func:`write_controls_file`).

Trace (text, written by ``sim/fbagen_io.h``)
--------------------------------------------
``# fbagen-trace v1 <columns>``, then one line per sample of whitespace-separated
fields (integers in decimal, ``status`` in hex, ``x`` a float or ``nan``), then
``# done samples=<n> cycles=<c> sim_s=<s>``.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import DesignError
from ...export.lint import verilator_command, waiver_config
from ...resources import data_dir
from ..env import ClosedLoop

__all__ = ["cache_dir", "BuildFlags", "HarnessBuild", "trace_flags", "wave_env", "traced_build",
           "build_harness", "HarnessRun", "run_harness", "write_plant_file",
           "write_codes_file", "write_controls_file", "Trace", "read_trace", "SIM_HEADERS"]

#: The static C++ headers of ``sim/`` copied into every harness build.
SIM_HEADERS = ("fbagen_io.h", "fbagen_plant.h")

def cache_dir() -> Path:
    """The harness build cache: ``$FBAGEN_CACHE/verilator``, else ``~/.cache/fbagen/verilator``."""
    root = os.environ.get("FBAGEN_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "fbagen"
    return base / "verilator"


@dataclass(frozen=True)
class BuildFlags:
    """Verilator and C++ compiler options of a harness build (part of the cache key)."""

    #: ``CFG_CXXFLAGS_PCH_I``: the PyPI wheel's verilated.mk leaves it empty, which
    #: breaks the precompiled-header rule of a model split into several files (a
    #: large core, for example with runtime coefficients); ``-include`` is g++'s.
    verilator: tuple[str, ...] = ("-O3", "--x-assign", "fast", "--x-initial", "fast",
                                  "--no-timing", "-MAKEFLAGS", "CFG_CXXFLAGS_PCH_I=-include")
    cxx: tuple[str, ...] = ("-O2", "-std=c++17", "-ffp-contract=off")


def trace_flags(wave) -> BuildFlags:
    """The build flags of a harness that dumps ``wave`` (``(path, format)``; None: none)."""
    base = BuildFlags()
    if wave is None:
        return base
    trace = "--trace-fst" if wave[1].value == "fst" else "--trace"
    return BuildFlags(verilator=(*base.verilator, trace), cxx=base.cxx)


def traced_build(build):
    """Run ``build()``; a trace build that fails for lz4's missing headers (Verilator's FST
    writer needs them) is one line that says so."""
    try:
        return build()
    except DesignError as exc:
        if "lz4.h" not in str(exc):
            raise
        raise DesignError("Verilator's FST writer needs lz4's headers (Debian: apt-get install "
                          "liblz4-dev); or write a VCD: --wave FILE.vcd") from None


def wave_env(wave) -> dict[str, str] | None:
    """The environment of a harness run that dumps ``wave`` to its path (None: ours)."""
    return None if wave is None else {**os.environ, "FBAGEN_WAVE": str(wave[0])}


@dataclass(frozen=True)
class HarnessBuild:
    """A built harness executable."""

    executable: Path
    key: str
    cached: bool              # found in the cache, not built now
    build_s: float            # this call's wall time (lookup only when cached)
    first_build_s: float      # the wall time of the build that made the entry


@functools.lru_cache(maxsize=None)
def _verilator_version(prefix: tuple[str, ...]) -> str:
    found = verilator_command()
    env = found[1] if found else None
    try:
        pkg = version("verilator")
    except Exception:       # not the PyPI wheel
        pkg = "?"
    p = subprocess.run([*prefix, "--version"], env=env, capture_output=True, text=True,
                       timeout=60)
    return f"{p.stdout.strip()} (pypi {pkg})"


def _first_error(log: str) -> str:
    for ln in log.splitlines():
        s = ln.strip()
        if s.startswith("%Error") or " error: " in s or s.startswith("error:"):
            return s
    lines = [ln.strip() for ln in log.splitlines() if ln.strip()]
    return lines[-1] if lines else "no output"


def build_harness(verilog: str, top: str, main_cpp: str, *,
                  flags: BuildFlags = BuildFlags(), cache: Path | None = None,
                  timeout: float = 900.0,
                  headers: tuple[str, ...] = SIM_HEADERS,
                  waivers: str | None = None,
                  generated: dict[str, str] | None = None,
                  lookup: bool = False) -> HarnessBuild | None:
    """Build (or find in the cache) the harness ``main_cpp`` around Verilog module ``top``.

    The key is the SHA-256 of the Verilog text, the C++ main, the ``sim/``
    headers, the lint waivers, the Verilator version and the flags. The
    Verilated class is ``V<top>``; the harness includes ``V<top>.h`` and the
    ``sim/`` headers by name (``headers``: which ones are copied in and keyed;
    default :data:`SIM_HEADERS`). ``waivers`` is the Verilator control file
    (default :func:`~fbagen.export.lint.waiver_config`, the global waivers).
    ``generated`` adds rendered headers (name -> text), copied in and keyed
    on their content like the ``sim/`` ones. With ``lookup``, nothing is built:
    the cached entry, or None when the cache has none (a build would happen).

    Raises
    ------
    DesignError
        If Verilator is not installed or the build fails (one line: the first
        error; the full log is kept in the cache folder, named in the message).
    """
    found = verilator_command()
    if found is None:
        raise DesignError("verilator is not installed (pip install verilator)")
    t = time.perf_counter()
    prefix, env = found
    for tool in ("make", "g++"):
        if shutil.which(tool) is None:
            raise DesignError(f"the Verilator backend needs {tool} on PATH")
    sim = data_dir("sim")
    sources = {f"{top}.v": verilog, "harness.cpp": main_cpp,
               "waivers.vlt": waiver_config() if waivers is None else waivers}
    sources.update({h: (sim / h).read_text() for h in headers})
    sources.update(generated or {})
    key = _cache_key(sources, flags, tuple(prefix))
    root = cache if cache is not None else cache_dir()
    final = root / key[:32]
    exe = final / "obj" / "Vharness"
    if exe.is_file():
        return HarnessBuild(exe, key, True, time.perf_counter() - t, _first_build_s(final))
    if lookup:
        return None
    if final.exists():                       # an entry without its executable: rebuild it
        shutil.rmtree(final, ignore_errors=True)
    root.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f"tmp-{key[:12]}-", dir=root))
    for name, text in sources.items():
        (work / name).write_text(text)
    cmd = [*prefix, "--cc", "--exe", "--build", *flags.verilator, "-j",
           str(os.cpu_count() or 1), "--top-module", top, "--prefix", f"V{top}",
           "-Mdir", "obj", "-o", "Vharness", "-CFLAGS", " ".join(flags.cxx),
           "waivers.vlt", f"{top}.v", "harness.cpp"]
    _compile(cmd, work, env, timeout, root / f"failed-{key[:32]}.log", top)
    build_s = time.perf_counter() - t
    (work / "build.json").write_text(json.dumps(
        {"key": key, "top": top, "build_s": build_s, "command": cmd}, indent=2) + "\n")
    try:
        os.replace(work, final)      # atomic; a concurrent build may have won
    except OSError:
        shutil.rmtree(work, ignore_errors=True)
        if not exe.is_file():
            raise DesignError(f"cannot store the Verilator build in {final}") from None
        return HarnessBuild(exe, key, True, time.perf_counter() - t, _first_build_s(final))
    return HarnessBuild(exe, key, False, time.perf_counter() - t, build_s)


def _cache_key(sources: dict, flags: BuildFlags, prefix: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    for part in (_verilator_version(prefix), json.dumps([flags.verilator, flags.cxx]),
                 *(f"{name}\0{text}" for name, text in sorted(sources.items()))):
        h.update(part.encode())
        h.update(b"\0\0")
    return h.hexdigest()


def _compile(cmd: list[str], work: Path, env: dict, timeout: float, failed: Path,
             top: str) -> None:
    """Run the Verilator build in ``work``; on failure keep its log as ``failed``."""
    try:
        p = subprocess.run(cmd, cwd=work, env=env, capture_output=True, text=True,
                           timeout=timeout)
    except subprocess.TimeoutExpired:
        shutil.rmtree(work, ignore_errors=True)
        raise DesignError(f"the Verilator build took more than {timeout:g} s") from None
    log = p.stdout + p.stderr
    (work / "build.log").write_text(" ".join(cmd) + "\n" + log)
    if p.returncode != 0 or not (work / "obj" / "Vharness").is_file():
        shutil.copyfile(work / "build.log", failed)
        shutil.rmtree(work, ignore_errors=True)
        raise DesignError(f"the Verilator build of {top} failed: {_first_error(log)} "
                          f"(log: {failed})")


def _first_build_s(entry: Path) -> float:
    try:
        return float(json.loads((entry / "build.json").read_text())["build_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return float("nan")


@dataclass(frozen=True)
class HarnessRun:
    """One run of a harness executable."""

    wall_s: float             # the process, file I/O included
    stdout: str


def run_harness(build: HarnessBuild, args: list[str], *, timeout: float = 3600.0,
                errors: dict | None = None, env: dict | None = None) -> HarnessRun:
    """Run the executable with ``args`` (and the environment ``env``, default ours).

    ``errors`` maps an exit code to an exception class: that exit raises it with
    the last line of stderr as its message (for example ``{3: ProtocolError}``).

    Raises
    ------
    DesignError
        If it fails or times out (one line: its last line of stderr).
    """
    t = time.perf_counter()
    try:
        p = subprocess.run([str(build.executable), *args], capture_output=True, text=True,
                           timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        raise DesignError(f"the Verilator harness took more than {timeout:g} s") from None
    wall = time.perf_counter() - t
    if p.returncode != 0:
        last = (p.stderr.strip().splitlines() or [f"signal {-p.returncode}"
                                                   if p.returncode < 0 else "no output"])[-1]
        if errors and p.returncode in errors:
            raise errors[p.returncode](last)
        raise DesignError(f"the Verilator harness failed (exit {p.returncode}): {last}")
    return HarnessRun(wall, p.stdout)


def write_plant_file(path: Path, *, phi, gam_old, gam_new, wx, noise, lag: int,
                     adc_lsb: float, adc_bits: int, dac_lsb: float) -> None:
    """The ``FBAGENP1`` file of a one-axis truth plant (``gam_*``: ``(nx,)`` or ``(nx, 1)``)."""
    phi = np.ascontiguousarray(phi, dtype="<f8")
    nx = phi.shape[0]
    wx = np.ascontiguousarray(wx, dtype="<f8").reshape(-1, nx)
    n = wx.shape[0]
    noise = np.ascontiguousarray(noise, dtype="<f8").reshape(n)
    parts = [b"FBAGENP1", np.array([nx, lag, n, adc_bits], dtype="<i8").tobytes(),
             np.array([adc_lsb, dac_lsb], dtype="<f8").tobytes(), phi.reshape(nx, nx).tobytes(),
             np.asarray(gam_old, dtype="<f8").reshape(nx).tobytes(),
             np.asarray(gam_new, dtype="<f8").reshape(nx).tobytes(), wx.tobytes(),
             noise.tobytes()]
    Path(path).write_bytes(b"".join(parts))


def write_codes_file(path: Path, codes) -> None:
    """The ``FBAGENR1`` file of ADC codes to replay."""
    c = np.asarray(codes, dtype="<i8")
    Path(path).write_bytes(b"FBAGENR1" + np.array([c.size], dtype="<i8").tobytes()
                           + c.tobytes())


def write_controls_file(path: Path, *, override, code, valid, reset) -> None:
    """The ``FBAGENC1`` file of per-sample faults (:mod:`fbagen.cosim.faults`).

    Four int64 arrays of one entry per sample: ``override`` (1: the ADC code
    is replaced by ``code``), ``code``, ``valid`` (0: no ``adc_valid``) and
    ``reset`` (cycles of ``rst`` high before the sample).
    """
    arrs = [np.asarray(a, dtype="<i8").reshape(-1) for a in (override, code, valid, reset)]
    n = arrs[0].size
    if any(a.size != n for a in arrs):
        raise ValueError("the control arrays must have one entry per sample each")
    Path(path).write_bytes(b"FBAGENC1" + np.array([n], dtype="<i8").tobytes()
                           + b"".join(a.tobytes() for a in arrs))


@dataclass(frozen=True, eq=False)
class Trace:
    """A trace file: its columns (lists of strings), and the run's totals."""

    columns: dict
    samples: int
    cycles: int
    sim_s: float

    def ints(self, name: str) -> np.ndarray:
        """A decimal column as int64."""
        return np.array(self.columns[name], dtype=np.int64)

    def hex(self, name: str) -> np.ndarray:
        """A hex column as Python ints (any width)."""
        return np.array([int(v, 16) for v in self.columns[name]], dtype=object)

    def floats(self, name: str) -> np.ndarray:
        """A float column."""
        return np.array(self.columns[name], dtype=np.float64)


def read_trace(path: Path) -> Trace:
    """Parse a trace file.

    Raises
    ------
    DesignError
        If it is not one, or the run did not finish (no ``# done`` line).
    """
    text = Path(path).read_text()
    head, _, rest = text.partition("\n")
    if not head.startswith("# fbagen-trace v1 "):
        raise DesignError(f"{path} is not an fbagen trace")
    names = head.split()[3:]
    body, _, tail = rest.rstrip("\n").rpartition("\n")
    if not tail.startswith("# done "):
        raise DesignError(f"the trace {path} is incomplete (the harness stopped early)")
    totals = dict(kv.split("=") for kv in tail.split()[2:])
    n = int(totals["samples"])
    tokens = body.split()
    lines = body.count("\n") + 1 if body else 0
    if lines != n or len(tokens) != n * len(names):
        raise DesignError(f"the trace {path} must have {n} lines of {len(names)} fields, not "
                          f"{lines} lines of {len(tokens)} fields in all")
    cols = {name: tokens[i::len(names)] for i, name in enumerate(names)}
    return Trace(cols, n, int(totals["cycles"]), float(totals["sim_s"]))


def trace_columns(trace: "Trace", env) -> dict[str, Any]:
    """The per-sample columns of a harness trace; a closed loop's ADC codes and X filled in.

    Raises
    ------
    DesignError
        If the harness ran another number of samples than ``env`` has.
    """
    if trace.samples != env.samples:
        raise DesignError(f"the Verilator harness ran {trace.samples} samples, not "
                          f"{env.samples}")
    cols = {k: trace.ints(k) for k in ("adc", "dac", "accel", "dac_cycle", "accel_cycle")}
    cols["status"] = trace.hex("status")
    if isinstance(env, ClosedLoop):
        env.adc[:] = cols["adc"]
        env.x[:] = trace.floats("x")
    return cols
