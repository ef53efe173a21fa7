"""The overload recovery table as text and as a PNG (:mod:`fbagen.fixed.overload`).

The text and the plot only present an :class:`~fbagen.fixed.overload.OverloadTable`;
they compute nothing.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..fixed.overload import OverloadTable  # noqa: E402

__all__ = ["overload_text", "overload_plot"]


def _ms(v) -> str:
    return "-" if v is None else f"{v:.2f} ms"


def overload_text(table: OverloadTable, *, unit: str = "g", x_unit: str = "um",
                  ell: int = 0) -> str:
    """The table: one line per case (shocks on the sine merged over their phases)."""
    c = table.criterion
    lines = [f"locked: rms of e = F - U(k-{ell}) over {c.window}-sample windows <= "
             f"max({c.factor:g} x the pre-fault rms, {c.floor:.3g} {unit}) from s* to the run's "
             f"end (>= {c.hold} samples); recovery = s* - the overload's end",
             f"{'group':<11s} {'case':<28s} {'background':<10s} {'re-locked':>9s} "
             f"{'worst recovery':>14s} {'clip flagged':>12s} {'peak |X|':>12s}"]
    for g in table.groups():
        lines.append(f"{g['group']:<11s} {g['name']:<28s} {g['background']:<10s} "
                     f"{g['relocked']:>4d}/{g['cases']:<4d} {_ms(g['worst_recovery_ms']):>14s} "
                     f"{100 * g['flagged_min']:>10.0f} % {g['peak_x']:>9.4g} {x_unit}")
    lines.append(f"re-locked: {table.relocked}/{len(table.rows)} cases; worst recovery "
                 f"{_ms(table.worst_recovery_ms)}; {table.samples} samples in "
                 f"{table.wall_s:.1f} s ({table.samples_per_s:.0f} samples/s, bit-true, "
                 f"{table.engine} engine)")
    for s in table.spot_checks:
        lines.append(f"co-simulated ({s.backend}): {s.name} ({s.background}), {s.samples} "
                     f"samples: {'bit-exact' if s.bit_exact else 'NOT BIT-EXACT'}, DAC codes "
                     f"{'equal to' if s.loop_equal else 'DIFFERENT from'} the table's run "
                     f"({s.wall_s:.1f} s)")
    return "\n".join(lines)


def overload_plot(table: OverloadTable, path: Path, title: str = "") -> Path:
    """Recovery time per case (not re-locked at the top), grouped and coloured by group."""
    rows = table.rows
    groups = list(dict.fromkeys(r.group for r in rows))
    fig, ax = plt.subplots(figsize=(11, 4.5))
    done = [r.recovery_ms for r in rows if r.relocked]
    top = max(max(done) * 1.15 if done else 1.0, 1.0)
    for gi, g in enumerate(groups):
        idx = [i for i, r in enumerate(rows) if r.group == g]
        ok = [i for i in idx if rows[i].relocked]
        bad = [i for i in idx if not rows[i].relocked]
        col = f"C{gi}"
        ax.plot(ok, [rows[i].recovery_ms for i in ok], "o", color=col, ms=4,
                label=f"{g}: re-locked {len(ok)}/{len(idx)}")
        ax.plot(bad, [top] * len(bad), "x", color=col, ms=6)
    ax.axhline(top, color="0.6", lw=0.6)
    if top > 20:
        ax.axhline(20.0, color="C3", lw=0.8, ls=":", label="20 ms (issue 11's acceptance)")
    ax.text(0, top, " x: not re-locked", va="bottom", fontsize=8)
    ax.set_xlabel("case (the order of the table)")
    ax.set_ylabel("recovery after the overload ends (ms)")
    ax.set_ylim(bottom=-0.02 * top, top=top * 1.08)
    ax.set_title(title or "overload recovery (bit-true loop)")
    ax.legend(fontsize=8, loc="center right")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
