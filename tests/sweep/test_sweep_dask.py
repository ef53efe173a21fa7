"""``fbagen sweep`` on Dask: the same results on 1 local worker, 2 local workers and an
external cluster (a real ``dask scheduler`` and ``dask worker`` on 127.0.0.1), an
interrupted sweep resumes from its cache, and the CLI's outputs.

The sweep is tiny: one design of the hardware example (the Riccati gain, equal
to the batch gain to 1e-9, and a one-step error budget the first word lengths
meet) and four Monte Carlo cases of 200 bit-true samples.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from distributed import Client

from fbagen.cli import main
from fbagen.config.sweep import load_sweep
from fbagen.sweep import FILES, CaseStatus, results_document, run_sweep

ROOT = Path(__file__).resolve().parents[2]
HARDWARE = ROOT / "examples" / "hardware.toml"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

SWEEP = """
[sweep]
draws = 4
seed = 6

[evaluate]
duration_s = 0.002
delay_margin_samples = 1

[[parameter]]
key = "mpc.method"
values = ["riccati"]

[[parameter]]
key = "fixed.rms_error_budget_lsb"
values = [2.0]

[[uncertainty]]
name = "delay_samples"
random = { distribution = "uniform", low = -1.5, high = 1.5 }

[[uncertainty]]
name = "gain_pct"
random = { distribution = "normal", mean = -50.0, std = 40.0 }
"""


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory) -> Path:
    p = tmp_path_factory.mktemp("sweep") / "tiny.toml"
    p.write_text(SWEEP, encoding="utf-8")
    return p


@pytest.fixture(scope="module")
def spec(sweep_file):
    return load_sweep(sweep_file, HARDWARE)[0]


@pytest.fixture(scope="module")
def one_worker(spec, tmp_path_factory):
    """The reference: a local cluster of one worker."""
    out = tmp_path_factory.mktemp("one")
    return out, run_sweep(spec, out, workers=1)


def _docs(run) -> dict:
    return results_document(run.results)


def test_one_worker_evaluates_and_refuses(one_worker):
    _, run = one_worker
    rs = run.results
    assert [r.case_id for r in rs] == [0, 1, 2, 3] and run.computed == 4 and run.cached == 0
    # seed 6 draws one gain error below -100 %: that case is a refusal, not a crash
    refused = [r for r in rs if r.status is CaseStatus.REFUSED]
    assert len(refused) == 1 and refused[0].reason.startswith("gain_pct = -1")
    assert refused[0].reason.endswith("leaves no plant (it must be above -100)")
    ok = [r for r in rs if r.status is CaseStatus.OK]
    assert all(r.overflow_proved and r.spectral_radius_nominal < 1 for r in ok)
    # the same design everywhere; the true plant differs case by case
    assert len({r.spectral_radius_nominal for r in ok}) == 1
    assert len({r.spectral_radius for r in ok}) == len(ok)
    for r in ok:
        assert r.passed == (r.stable and r.saturation_events == 0)
        if r.stable:
            assert r.bandwidth_f_hat_hz > 0 and r.noise_floor_u_ug > 0 and r.x_peak > 0


@pytest.fixture
def external_cluster():
    """A real ``dask scheduler`` and ``dask worker`` (2 processes) on 127.0.0.1."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    dask = str(Path(sys.executable).with_name("dask"))
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)]
    try:
        procs.append(subprocess.Popen([dask, "worker", addr, "--nworkers", "2", "--nthreads",
                                       "1", "--no-dashboard"], env=env,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with Client(addr, timeout=60) as c:
            c.wait_for_workers(2, timeout=120)
        yield addr
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_external_cluster_gives_the_same_results(spec, one_worker, external_cluster, tmp_path):
    run = run_sweep(spec, tmp_path, scheduler=external_cluster)
    assert run.computed == 4 and run.cluster == f"scheduler {external_cluster}"
    assert _docs(run) == _docs(one_worker[1])


def test_the_work_before_the_first_case_is_reported(spec, one_worker, tmp_path):
    # Issue 28: the cluster's start and the design are stages, then the cases start
    # (counted on from the cached ones), so the first line does not wait for a case.
    shutil.copytree(one_worker[0] / "cache", tmp_path / "cache")
    sorted((tmp_path / "cache").glob("*.json"))[0].unlink()
    calls = []
    run = run_sweep(spec, tmp_path, workers=1, stages=lambda *c: calls.append(c))
    assert (run.cached, run.computed) == (3, 1)
    cluster = "start a local Dask cluster of 1 worker(s)"
    assert calls == [(cluster, 0, 1), (cluster, 1, 1), ("design", 0, 1), ("design", 1, 1),
                     ("cases", 3, 4)]


def test_interrupted_two_worker_sweep_resumes_from_its_cache(spec, one_worker, tmp_path):
    seen = []

    def stop_after_first(done, total, result):
        seen.append(result.case_id)
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, tmp_path, workers=2, progress=stop_after_first)
    cached = sorted((tmp_path / "cache").glob("*.json"))
    assert len(cached) == 1 and len(seen) == 1
    run = run_sweep(spec, tmp_path, workers=2)
    assert (run.cached, run.computed) == (1, 3)
    assert _docs(run) == _docs(one_worker[1])


def test_cli_writes_outputs_and_prints_sorted_results(sweep_file, one_worker, tmp_path,
                                                      capsys):
    out = tmp_path / "out"
    shutil.copytree(one_worker[0] / "cache", out / "cache")     # all cached: no cluster
    assert main(["sweep", str(HARDWARE), str(sweep_file), "-o", str(out), "--json"]) == 0
    printed, err = capsys.readouterr()
    assert json.loads(printed) == json.loads(json.dumps(_docs(one_worker[1])))
    assert "fbagen: sweep: cases: done (" in err and "s (all from the cache)" in err
    doc = json.loads((out / "results.json").read_text())
    assert doc["results"] == json.loads(printed)["results"] and doc["cases"] == 4
    csv_lines = (out / "results.csv").read_text().splitlines()
    assert csv_lines[0].startswith("case_id,draw,status,passed,set:mpc.method,"
                                "set:fixed.rms_error_budget_lsb,delay_samples,")
    assert len(csv_lines) == 5
    for name in FILES:
        assert (out / name).exists()
    assert (out / "pareto.png").read_bytes()[:8] == PNG_MAGIC
    assert (out / "yield.png").read_bytes()[:8] == PNG_MAGIC


def test_cli_refuses_workers_with_a_scheduler(sweep_file, tmp_path, capsys):
    rc = main(["sweep", str(HARDWARE), str(sweep_file), "-o", str(tmp_path),
               "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"])
    assert rc == 2
    assert capsys.readouterr().err == ("fbagen: error: --workers sets the local cluster's "
                                       "size: omit it with --scheduler (the cluster's workers "
                                       "run the cases)\n")
