"""Slots around a rendezvous target: k units meet on k distinct points, not on one.

The slots are the corners of a regular k-gon centred on the target whose side is
`spacing_m` (two body radii plus a margin), so adjacent units stand spacing_m apart centre to
centre: the circumradius is R = spacing_m / (2 sin(pi / k)). A slot inside an obstacle (by
the caller's `is_free`) is avoided by turning the ring, then by widening it; the units are
matched to the slots by least total straight-line distance (scipy's linear_sum_assignment)
from where each comes in (a point of its path shortly before the target), and of all the free
turns of the narrowest free ring the one with the least total is taken: each unit gets the
slot on its own side, so their last metres do not cross.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

Point = tuple[float, float]
RING_TURNS = 12  # rotations of the ring tried, over one slot's angle
RING_WIDENINGS = (1.0, 1.25, 1.5, 2.0)  # circumradius multipliers tried
# Gap (m) between two bodies on adjacent slots: wider than the separation that collision
# avoidance keeps between vehicles (agent [avoidance] separation_margin_m, 0.06 m by default),
# so that units standing on their slots are not in conflict with each other.
SLOT_MARGIN_M = 0.15


def slot_spacing_m(body_radius_m: float, margin_m: float = SLOT_MARGIN_M) -> float:
    """Centre-to-centre distance (m) of adjacent slots for bodies of body_radius_m."""
    return 2.0 * body_radius_m + margin_m


def ring_radius_m(units: int, spacing_m: float) -> float:
    """Circumradius (m) of the regular polygon with `units` corners spaced spacing_m apart."""
    if units < 2 or spacing_m <= 0:
        return 0.0
    return spacing_m / (2.0 * math.sin(math.pi / units))


def meeting_slots(
    target_xy: Point,
    units: int,
    spacing_m: float,
    is_free: Callable[[float, float], bool] | None = None,
) -> list[Point] | None:
    """`units` points around target_xy, pairwise at least spacing_m apart, each free.

    One unit (or spacing 0) meets on the target itself. None when no ring tried is free.
    """
    if units < 1:
        raise ValueError(f"units must be >= 1, got {units}")
    if units == 1 or spacing_m <= 0:
        return [target_xy] * units
    found = rings(target_xy, units, spacing_m, is_free)
    return found[0] if found else None


def rings(
    target_xy: Point,
    units: int,
    spacing_m: float,
    is_free: Callable[[float, float], bool] | None = None,
) -> list[list[Point]]:
    """Every free turn of the narrowest ring around target_xy that has one (empty if none)."""
    radius = ring_radius_m(units, spacing_m)
    step = 2.0 * math.pi / units
    for widen in RING_WIDENINGS:
        found = []
        for turn in range(RING_TURNS):
            offset = turn * step / RING_TURNS
            ring = [
                (
                    target_xy[0] + widen * radius * math.cos(offset + i * step),
                    target_xy[1] + widen * radius * math.sin(offset + i * step),
                )
                for i in range(units)
            ]
            if is_free is None or all(is_free(x, y) for x, y in ring):
                found.append(ring)
        if found:
            return found
    return []


def choose_slots(
    target_xy: Point,
    approach_xy: Mapping[int, Point],
    spacing_m: float,
    is_free: Callable[[float, float], bool] | None = None,
) -> dict[int, Point] | None:
    """Each unit's slot: over the free turns of the ring, the matching of least total
    distance from the units' approach points. None when no ring is free."""
    units = len(approach_xy)
    if units == 1 or spacing_m <= 0:
        return {u: target_xy for u in approach_xy}
    best: tuple[float, dict[int, Point]] | None = None
    for ring in rings(target_xy, units, spacing_m, is_free):
        chosen = assign_slots(approach_xy, ring)
        total = sum(math.dist(approach_xy[u], chosen[u]) for u in chosen)
        if best is None or total < best[0] - 1e-12:
            best = (total, chosen)
    return None if best is None else best[1]


def assign_slots(unit_xy: Mapping[int, Point], slots: Sequence[Point]) -> dict[int, Point]:
    """Each unit's slot: the matching of least total straight-line distance (ties by id)."""
    units = sorted(unit_xy)
    if len(units) != len(slots):
        raise ValueError(f"{len(units)} units for {len(slots)} slots")
    cost = np.array([[math.dist(unit_xy[u], s) for s in slots] for u in units])
    rows, cols = linear_sum_assignment(cost)
    return {units[r]: slots[c] for r, c in zip(rows, cols, strict=True)}
