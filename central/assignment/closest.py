"""Closest unit for one target (paper Fig. 2): the unit with the shortest path gets it."""

from __future__ import annotations

import math
from collections.abc import Mapping


def closest_unit(path_lengths_m: Mapping[int, float | None]) -> int | None:
    """The unit id with the shortest finite path length, or None when no unit can reach it.

    path_lengths_m: unit id -> its own A* path length to the target (m); None or a non-finite
    value means unreachable. Ties go to the lowest unit id, so the result is deterministic.
    """
    best: tuple[float, int] | None = None
    for unit, length in path_lengths_m.items():
        if length is None or not math.isfinite(length) or length < 0:
            continue
        if best is None or (length, unit) < best:
            best = (length, unit)
    return None if best is None else best[1]
