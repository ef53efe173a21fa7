"""The resource columns of a table's rows, filled in from their synthesis jobs."""

from __future__ import annotations

from concurrent.futures import Future

__all__ = ["filled_rows"]


def filled_rows(rows: tuple[dict, ...], futures: tuple[Future | None, ...]) -> list[dict]:
    """Wait for each row's synthesis (None: no synthesis) and fill in DSP48E1, LUT and FF."""
    out = []
    for row, fut in zip(rows, futures):
        row = dict(row)
        if fut is not None:
            res = fut.result()
            row.update({"DSP48E1": res.dsp48e1, "LUT": res.lut, "FF": res.ff})
        out.append(row)
    return out
