"""``report.html``: every section, every image a valid embedded PNG, and it renders in Chromium.

The page is the paper design's build (the float stages only, ~15 s); the
hardware build's page is checked the same way in ``tests/test_build.py``.
Chromium (Debian's ``chromium``) is needed for the rendering tests: without
it they skip, unless ``CI`` is set, where they must run.
"""

from __future__ import annotations

import base64
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "examples" / "paper.toml"

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None and not os.environ.get("CI"),
    reason="chromium is not installed (apt-get install chromium)")

#: Marks the page once every image has loaded or failed: broken images counted.
CHECK_SCRIPT = """<script>
window.addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  var broken = imgs.filter(function (i) { return !i.complete || i.naturalWidth === 0; });
  document.body.setAttribute("data-images", String(imgs.length));
  document.body.setAttribute("data-broken", String(broken.length));
});
</script>"""


def chromium(*args, timeout: float = 120) -> subprocess.CompletedProcess:
    assert CHROMIUM is not None, "chromium is not installed (CI must install it)"
    return subprocess.run([CHROMIUM, "--headless", "--disable-gpu", "--no-sandbox",
                           "--hide-scrollbars", *args], capture_output=True, text=True,
                          timeout=timeout)


def check_in_chromium(html_path: Path, tmp_path: Path, n_images: int) -> None:
    """Screenshot (not blank) and a DOM check that no image is broken."""
    import matplotlib.image
    import numpy as np
    shot = tmp_path / "shot.png"
    p = chromium(f"--screenshot={shot}", "--window-size=1280,4000", html_path.as_uri())
    assert shot.is_file() and shot.stat().st_size > 10_000, p.stderr[-2000:]
    img = matplotlib.image.imread(shot)
    assert img.shape[:2] == (4000, 1280)
    rgb = img[..., :3]
    assert float(np.std(rgb)) > 0.05                       # not one colour
    assert len(np.unique((rgb[::8, ::8] * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 50
    checked = tmp_path / "checked.html"
    checked.write_text(html_path.read_text().replace("</body>", CHECK_SCRIPT + "</body>"))
    p = chromium("--dump-dom", "--virtual-time-budget=10000", checked.as_uri())
    m = re.search(r'<body data-images="(\d+)" data-broken="(\d+)"', p.stdout)
    assert m, p.stdout[:500] + p.stderr[-2000:]
    assert (int(m.group(1)), int(m.group(2))) == (n_images, 0)


@pytest.fixture(scope="module")
def paper_page():
    from fbagen.flow import BuildOptions, build_files
    from fbagen.config import load_config
    from fbagen.records import jsonable
    files, summary = build_files(load_config(PAPER), BuildOptions())
    return files["report.html"].decode(), jsonable(summary, finite=False)   # as the build renders


def test_every_section_and_heading(paper_page):
    from fbagen.report.html import SECTIONS
    html, _ = paper_page
    for sid, title in SECTIONS:
        assert f'<section id="{sid}">' in html and f"<h2>{title}</h2>" in html, sid
        assert f'href="#{sid}"' in html
    assert html.count("<section ") == len(SECTIONS)
    assert "Stage &ldquo;quantise&rdquo; refused" in html


def test_images_are_valid_pngs(paper_page):
    html, _ = paper_page
    srcs = re.findall(r'<img src="([^"]*)"', html)
    assert len(srcs) == 3                       # bode, squares, sines (no fixed-point plot)
    for src in srcs:
        head, _, b64 = src.partition(",")
        assert head == "data:image/png;base64" and len(b64) > 1000
        png = base64.b64decode(b64, validate=True)
        assert png.startswith(b"\x89PNG\r\n\x1a\n") and b"IEND" in png[-12:]
        assert b"Software" not in png and b"tIME" not in png


def test_template_is_strict(paper_page):
    import jinja2

    from fbagen.report.html import render_report
    _, summary = paper_page
    broken = dict(summary, board={"name": "x"})                # no "part"
    with pytest.raises(jinja2.UndefinedError):
        render_report(broken, {"bode": b"", "squares": b"", "sines": b""})


def test_render_is_deterministic(paper_page):
    from fbagen.report.html import render_report
    html, summary = paper_page
    plots = {"bode": b"\x89PNG1", "squares": b"\x89PNG2", "sines": b"\x89PNG3"}
    assert render_report(summary, plots) == render_report(summary, plots)


@needs_chromium
def test_renders_in_chromium(paper_page, tmp_path):
    html, _ = paper_page
    page = tmp_path / "report.html"
    page.write_text(html)
    check_in_chromium(page, tmp_path, 3)


@needs_chromium
def test_chromium_check_sees_a_broken_image(paper_page, tmp_path):
    html, _ = paper_page
    page = tmp_path / "report.html"
    page.write_text(html.replace('<img src="data:image/png;base64,', '<img src="data:image/png;base64,AAAA', 1))
    with pytest.raises(AssertionError):
        check_in_chromium(page, tmp_path, 3)


def test_a_failing_cosimulation_links_its_waveform(paper_page):
    from fbagen.report.html import render_report
    _, summary = paper_page
    run = {"level": "core", "backend": "amaranth", "samples": 30, "latency_cycles": 9,
           "latency_ns": 90.0, "period_cycles": 10, "mismatches": 3, "saturation_events": 0,
           "first_mismatch": {"sample": 12, "node": "u (dac_data)", "expected": 1, "got": 2},
           "passed": False}
    plots = {"bode": b"\x89PNG1", "squares": b"\x89PNG2", "sines": b"\x89PNG3"}
    bad = dict(summary, cosim={"runs": [dict(run, wave="cosim_core.vcd")], "note": None})
    assert '<a href="cosim_core.vcd">cosim_core.vcd</a>' in render_report(bad, plots)
    good = dict(summary, cosim={"runs": [dict(run, passed=True)], "note": None})
    assert "cosim_core.vcd" not in render_report(good, plots)


def test_the_supervisor_cost_table(paper_page):
    from fbagen.report.html import render_report
    _, summary = paper_page
    row = {"architecture": "parallel", "lanes": 1, "label": "parallel", "configured": True,
           "latency_cycles": 9, "latency_ns": 90.0, "accel_latency_cycles": 8,
           "interval_cycles": 13, "pipeline_latency_cycles": 40, "pipeline_latency_ns": 400.0,
           "analog_delay_s": 1e-6, "multipliers": 90, "DSP48E1": 93, "LUT": 3333, "FF": 4687,
           "fits_device": True}
    sup = [{"architecture": "parallel", "lanes": 1, "supervisor": on, "latency_cycles": 9,
            "interval_cycles": 13, "DSP48E1": 93 - (not on), "LUT": 3333 if on else 3082,
            "FF": 4687 if on else 4461} for on in (True, False)]
    plots = {"bode": b"\x89PNG1", "squares": b"\x89PNG2", "sines": b"\x89PNG3"}
    arch = {"rows": [row], "device": "xc7a35t", "note": "", "timing_note": ""}
    summary = dict(summary, generate={"top": {"clock_hz": 100e6}, "files": []})
    page = render_report(dict(summary, architectures=dict(arch, supervisor=sup)), plots)
    assert ('<td class="">parallel, supervisor off</td><td class="num">9</td>'
            '<td class="num">13</td><td class="num">92</td><td class="num">3082</td>'
            '<td class="num">4461</td>') in page
    assert "supervisor off" not in render_report(dict(summary, architectures=arch), plots)


def test_an_unsynthesised_fit_is_the_cost_models_labelled(paper_page):
    """Issue 28: no Yosys count, so the verdict shows the cost model's estimate, said so."""
    from fbagen.report.html import render_report
    _, summary = paper_page
    note = "cost model: 43 DSP48E1, 2406 LUT, 3818 FF, core alone; not synthesised"
    plots = {"bode": b"\x89PNG1", "squares": b"\x89PNG2", "sines": b"\x89PNG3"}
    page = render_report(dict(summary, verdict=dict(summary["verdict"], fits_board=True,
                                                    fits_board_note=note)), plots)
    assert ('<div class="value">yes (cost model)</div>\n      <div class="detail">'
            f"{note}</div>") in page


@pytest.mark.parametrize("mode, says", [
    ("full_state", "This is the paper's own idealisation (every state measured): a row that "
                   "disagrees is a figure of the paper that fbagen does not reproduce."),
    ("kalman", "so its figures are <em>expected</em> to differ from the paper's"),
])
def test_the_paper_section_says_whether_a_difference_is_expected(paper_page, mode, says):
    """Issue 27: a design that is not the paper's is expected to differ, and the report
    says so; the paper's own design says that a disagreement is not reproduced."""
    from fbagen.report.html import render_report
    _, summary = paper_page
    plots = {"bode": b"\x89PNG1", "squares": b"\x89PNG2", "sines": b"\x89PNG3"}
    page = render_report(dict(summary, design=dict(summary["design"], observer_mode=mode)),
                         plots)
    section = page[page.index('<section id="paper">'):]
    assert " ".join(says.split()) in " ".join(section.split())
