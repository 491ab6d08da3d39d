"""Reactions of the surveillance system to a new target (paper section II.C.4).

(a) Closest: the idle unit with the shortest path to the target follows it; the other idle
    units re-divide the area (division.divide_area on them). Path length is the geodesic on
    the division's grid graph, by one Dijkstra from the target's cell (the graph is
    undirected, so the distance from the target to a unit is the unit's to the target).
    Ties go to the lowest unit id; a unit with no path is never chosen.
(b) Zones: the zones stay fixed; the owner of the zone the target is in follows it. When the
    target crosses into another zone, that zone's owner takes over and the previous follower
    returns to its patrol. On a cell of no zone (blocked, or outside the map: a noisy
    estimate) the follower does not change. There is no hysteresis: a target that weaves
    along a border hands over at each crossing (the caller may filter the track first).

The target's position is the track's estimate (world frame, m), mapped to a cell by the grid.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix

from agent.planning.grid import GridSpec
from central.surveillance.division import geodesic_distances_m


@dataclass(frozen=True)
class ClosestReaction:
    """follower_id: the unit sent (None if no idle unit can reach the target);
    path_m: its path length (m, inf if none); redivide_ids: the idle units left to re-divide."""

    follower_id: int | None
    path_m: float
    redivide_ids: tuple[int, ...]


@dataclass(frozen=True)
class ZoneReaction:
    """follower_id: who follows now (None if nobody); handed_over_from: the previous follower
    when it changed, else None; returning_to_patrol: units that stop following."""

    follower_id: int | None
    handed_over_from: int | None
    returning_to_patrol: tuple[int, ...]


def closest_idle_unit(
    graph: csr_matrix,
    spec: GridSpec,
    unit_xy: Mapping[int, tuple[float, float]],
    idle_ids: Sequence[int],
    target_xy: tuple[float, float],
) -> ClosestReaction:
    """Reaction (a): of the idle units (ids into unit_xy, positions m), the one closest to the
    target by path on graph (division.grid_graph of the map of spec)."""
    target_cell = spec.world_to_cell(*target_xy)
    idle = sorted(idle_ids)
    if not spec.in_bounds(*target_cell) or not idle:
        return ClosestReaction(None, math.inf, tuple(idle))
    distances = geodesic_distances_m(graph, (spec.rows, spec.cols), [target_cell])[0]
    best_id, best_m = None, math.inf
    for unit_id in idle:
        cell = spec.world_to_cell(*unit_xy[unit_id])
        d = float(distances[cell]) if spec.in_bounds(*cell) else math.inf
        if d < best_m:
            best_id, best_m = unit_id, d
    rest = tuple(u for u in idle if u != best_id)
    return ClosestReaction(best_id, best_m, rest)


def zone_owner(
    labels: np.ndarray, zone_unit_ids: Sequence[int], spec: GridSpec, xy: tuple[float, float]
) -> int | None:
    """The unit whose zone holds the point xy (m); None off the zones. labels as in
    division.Division (index into zone_unit_ids, -1 for none)."""
    cell = spec.world_to_cell(*xy)
    if not spec.in_bounds(*cell) or labels[cell] < 0:
        return None
    return zone_unit_ids[int(labels[cell])]


def zone_reaction(
    labels: np.ndarray,
    zone_unit_ids: Sequence[int],
    spec: GridSpec,
    current_follower: int | None,
    target_xy: tuple[float, float],
) -> ZoneReaction:
    """Reaction (b): who follows the target at target_xy given who follows it now."""
    owner = zone_owner(labels, zone_unit_ids, spec, target_xy)
    if owner is None or owner == current_follower:
        return ZoneReaction(current_follower, None, ())
    if current_follower is None:
        return ZoneReaction(owner, None, ())
    return ZoneReaction(owner, current_follower, (current_follower,))
