"""A surveillance zone on the wire: the run lengths of a grid's row-major cells (Patrol).

Runs alternate outside / inside the zone, starting outside (so a zone whose first cell is in
it starts with a run of 0); they sum to rows x cols. Pure Python: messages imports no numpy.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from itertools import groupby


def zone_runs(cells: Iterable[bool]) -> tuple[int, ...]:
    """Run lengths of cells (row-major, True inside), alternately outside and inside."""
    runs: list[int] = []
    inside = False
    for value, group in groupby(bool(c) for c in cells):
        if value != inside:
            runs.append(0)  # only possible for the first group: it is inside
        runs.append(sum(1 for _ in group))
        inside = not value
    return tuple(runs)


def zone_cells(runs: Sequence[int], size: int) -> list[bool]:
    """The row-major cells (True inside) of runs; ValueError naming the problem when they do
    not cover exactly size cells."""
    if any(r < 0 for r in runs):
        raise ValueError("zone_runs: a negative run length")
    total = sum(runs)
    if total != size:
        raise ValueError(f"zone_runs: runs cover {total} cells, the grid has {size}")
    out: list[bool] = []
    for k, length in enumerate(runs):
        out.extend([k % 2 == 1] * length)
    return out
