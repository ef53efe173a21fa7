"""A sweep's outputs: ``results.csv``, ``results.json`` and two PNG plots.

The plots (matplotlib, Agg backend):

- ``pareto.png``: left, F_hat bandwidth against F_hat noise floor, coloured by
  delay margin; right, U bandwidth against delay margin, coloured by F_hat
  bandwidth. The Pareto-optimal cases (no other case is at least as good in
  all four figures, to 4 significant digits, and better in one) are ringed in both and labelled with
  their parameters on the right; the bandwidth-floor front is drawn.
- ``yield.png``: the fraction of cases that pass (stable at the true plant, no
  saturation in the bit-true step) against each swept uncertainty.
"""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..config.sweep import SweepSpec, Uncertainty  # noqa: E402
from ..records import Document
from ..report.names import f_hat_bandwidth_name  # noqa: E402
from .evaluate import CaseResult  # noqa: E402

__all__ = ["results_document", "results_csv", "pareto_mask", "point_label", "pareto_plot",
           "yield_plot",
           "write_outputs", "summary_line", "FILES"]

#: The files :func:`write_outputs` writes.
FILES = ("results.csv", "results.json", "pareto.png", "yield.png")

_FIGURES = ("spectral_radius_nominal", "spectral_radius", "stable", "bandwidth_u_hz",
            "bandwidth_f_hat_hz", "noise_floor_u_ug", "noise_floor_f_hat_ug",
            "delay_margin_samples", "x_peak", "u_peak", "saturation_events",
            "relocked", "recovery_ms", "overflow_proved", "proof_margin")


def results_document(results: tuple[CaseResult, ...]) -> Document:
    """``{"cases": N, "results": [...]}``, sorted by case id (what ``--json`` prints)."""
    rows = sorted(results, key=lambda r: r.case_id)
    return {"cases": len(rows), "results": [r.as_json() for r in rows]}


def results_csv(results: tuple[CaseResult, ...], spec: SweepSpec) -> str:
    """One row a case: its id, status, parameters (in sweep-file order), uncertainty,
    figures and reason."""
    rows = sorted(results, key=lambda r: r.case_id)
    params = [a.column for a in spec.parameters]
    uncs = [u.value for u in Uncertainty]
    head = ["case_id", "draw", "status", "passed", *params, *uncs, *_FIGURES, "reason"]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(head)
    for r in rows:
        d = r.as_json()
        w.writerow([r.case_id, r.draw, d["status"], r.passed,
                    *(_cell(r.parameters.get(p)) for p in params),
                    *(r.uncertainty.get(u, 0.0) for u in uncs),
                    *(_cell(d[f]) for f in _FIGURES), r.reason or ""])
    return buf.getvalue()


def _cell(v):
    """A CSV cell: empty for None, JSON for a list (a ``set`` value like ``q_state``)."""
    return "" if v is None else json.dumps(v) if isinstance(v, list) else v


def pareto_mask(points: np.ndarray) -> np.ndarray:
    """Which rows of ``points`` (n, k), every column to maximise, no other row dominates."""
    n = len(points)
    keep = np.ones(n, bool)
    for i in range(n):
        ge = np.all(points >= points[i], axis=1)
        gt = np.any(points > points[i], axis=1)
        keep[i] = not np.any(ge & gt)
    return keep


def _evaluated(results) -> list[CaseResult]:
    return [r for r in results if r.stable and r.bandwidth_f_hat_hz is not None]


def _significant(a: np.ndarray, digits: int) -> np.ndarray:
    """``a`` rounded to ``digits`` significant digits, element-wise."""
    return np.array([[float(f"{v:.{digits}g}") for v in row] for row in a])


def point_label(parameters: dict) -> str:
    """A case's parameters in a few characters: ``q_state 2e+08, mu_step_std 0.1``
    (a list by its first element)."""
    parts = []
    for col, v in parameters.items():
        name = col.split(":", 1)[-1].rsplit(".", 1)[-1]
        first = v[0] if isinstance(v, list) and v else v
        parts.append(f"{name} {first:.3g}" if isinstance(first, (int, float))
                     and not isinstance(first, bool) else f"{name} {first}")
    return ", ".join(parts)


def pareto_plot(results: tuple[CaseResult, ...], path: Path, title: str,
                level_db: float = -10.0) -> None:
    """F_hat bandwidth, noise floor, delay margin and U bandwidth (see the module docstring)."""
    ok = _evaluated(results)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13.0, 5.4))
    if ok:
        bw = np.array([r.bandwidth_f_hat_hz for r in ok])
        floor = np.array([r.noise_floor_f_hat_ug for r in ok])
        margin = np.array([-1.0 if r.delay_margin_samples is None else r.delay_margin_samples
                           for r in ok])
        bw_u = np.array([np.nan if r.bandwidth_u_hz is None else r.bandwidth_u_hz for r in ok])
        # compared at 4 significant digits: floors that differ by rounding noise tie
        front = pareto_mask(_significant(np.column_stack([bw, -floor, margin,
                                                          np.nan_to_num(bw_u)]), 4))
        sc = ax.scatter(bw, floor, c=margin, cmap="viridis", s=28, zorder=2)
        ax.scatter(bw[front], floor[front], s=90, facecolors="none", edgecolors="C3",
                   lw=1.2, zorder=3, label="Pareto-optimal (4 figures)")
        two = pareto_mask(np.column_stack([bw, -floor]))
        order = np.argsort(bw[two])
        ax.step(bw[two][order], floor[two][order], where="post", color="C3", lw=0.8,
                ls="--", zorder=1, label="front: bandwidth vs floor")
        fig.colorbar(sc, ax=ax, label="delay margin (samples)")
        ax.legend(fontsize=7, loc="best")
        sc2 = ax2.scatter(bw_u, margin, c=bw, cmap="plasma", s=28, zorder=2)
        ax2.scatter(bw_u[front], margin[front], s=90, facecolors="none", edgecolors="C3",
                    lw=1.2, zorder=3, label="Pareto-optimal (4 figures)")
        for k in np.flatnonzero(front)[:40]:
            ax2.annotate(point_label(ok[k].parameters).replace(", ", "\n"),
                         (bw_u[k], margin[k]), textcoords="offset points", xytext=(0, 8),
                         fontsize=7, ha="center")
        ax2.set_ylim(min(margin.min(), 0.0) - 0.1, margin.max() + 0.45)
        fig.colorbar(sc2, ax=ax2, label=f"{f_hat_bandwidth_name(level_db)} (Hz)")
        ax2.legend(fontsize=7, loc="best")
    else:
        ax.text(0.5, 0.5, "no stable case", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel(f"{f_hat_bandwidth_name(level_db)} (Hz)")
    ax.set_ylabel("F_hat in-band noise floor (ug/rtHz)")
    ax2.set_xlabel(f"U {format(level_db, 'g')} dB bandwidth (Hz)")
    ax2.set_ylabel("delay margin (samples, -1: unstable at the design delay)")
    for a in (ax, ax2):
        a.grid(True, alpha=0.3)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def yield_plot(results: tuple[CaseResult, ...], spec: SweepSpec, path: Path,
               title: str) -> None:
    """The pass fraction against each swept uncertainty (bins of 10 or the grid values)."""
    axes_u = [a.name for a in spec.uncertainties] or [None]
    fig, axes = plt.subplots(1, len(axes_u), figsize=(4.2 * len(axes_u), 3.8), squeeze=False)
    passed = np.array([r.passed for r in results], float)
    for ax, u in zip(axes[0], axes_u):
        if u is None:
            ax.bar([0], [passed.mean() if len(passed) else 0.0], width=0.5)
            ax.set_xticks([0], ["all cases"])
        else:
            v = np.array([r.uncertainty[u.value] for r in results])
            uniq = np.unique(v)
            if len(uniq) <= 12:
                centres, idx = uniq, np.searchsorted(uniq, v)
            else:
                edges = np.linspace(v.min(), v.max(), 11)
                idx = np.clip(np.digitize(v, edges) - 1, 0, 9)
                centres = 0.5 * (edges[1:] + edges[:-1])
            frac = [passed[idx == i].mean() if np.any(idx == i) else np.nan
                    for i in range(len(centres))]
            count = [int(np.sum(idx == i)) for i in range(len(centres))]
            ax.plot(centres, frac, "o-")
            for x, y, n in zip(centres, frac, count):
                if np.isfinite(y):
                    ax.annotate(str(n), (x, y), textcoords="offset points", xytext=(0, 5),
                                fontsize=6, ha="center")
            ax.set_xlabel(u.value.replace("_pct", " (%)").replace("_", " "))
        ax.set_ylim(-0.05, 1.1)
        ax.set_ylabel("yield (stable, no saturation)")
        ax.grid(True, alpha=0.3)
    fig.suptitle(title + " (labels: cases per point)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _atomic(path: Path, data: bytes | str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    if isinstance(data, str):
        tmp.write_text(data, encoding="utf-8")
    else:
        tmp.write_bytes(data)
    os.replace(tmp, path)


def write_outputs(results: tuple[CaseResult, ...], spec: SweepSpec, out_dir: Path,
                  level_db: float = -10.0) -> list[Path]:
    """Write :data:`FILES` into ``out_dir`` (each atomically); return their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    doc = {"design": spec.design_name, "sweep": spec.sweep_name, **results_document(results)}
    _atomic(out_dir / "results.json", json.dumps(doc, indent=1, sort_keys=True) + "\n")
    _atomic(out_dir / "results.csv", results_csv(results, spec))
    title = f"{spec.design_name} / {spec.sweep_name}: {len(results)} cases"
    for name, fn in (("pareto.png", lambda p: pareto_plot(results, p, title, level_db)),
                     ("yield.png", lambda p: yield_plot(results, spec, p, title))):
        tmp = out_dir / f".{name}.tmp{os.getpid()}.png"
        fn(tmp)
        os.replace(tmp, out_dir / name)
    return [out_dir / f for f in FILES]


def summary_line(results: tuple[CaseResult, ...]) -> str:
    """``64 cases: 60 passed (93.8 % yield), 3 unstable, 1 refused``."""
    n = len(results)
    refused = sum(r.reason is not None for r in results)
    unstable = sum(r.stable is False for r in results)
    sat = sum(bool(r.stable) and not r.passed for r in results)
    passed = sum(r.passed for r in results)
    pct = 100.0 * passed / n if n else 0.0
    return (f"{n} cases: {passed} passed ({pct:.1f} % yield), {unstable} unstable, "
            f"{sat} saturated in the bit-true step, {refused} refused")
