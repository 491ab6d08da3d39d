"""Patrol of one surveillance zone (paper section II.C.4): a closed coverage loop that, flown
over and over, keeps every free cell of the zone within the sensor's footprint.

Construction (lanes, an order, then repair):
1. The traversable cells are the zone's cells free in the planning map (grid.inflated), in
   the connected part of that map that holds most of them (so every leg can be planned).
2. Lanes are grid rows spaced ``lane_fraction * 2 r`` apart (r = sensor_radius_m: a straight
   lane sees a strip of half-width r, so lanes up to 2 r apart leave no gap; the fraction
   keeps a margin for the grid). Each lane's runs of traversable cells give two waypoints,
   its ends.
3. Two orders of the runs are tried, and the shorter planned loop kept: the boustrophedon
   (lanes bottom to top, alternating direction) and a greedy nearest-run order (from the
   current end, the run whose nearer end is closest in a straight line). Among blocks the
   boustrophedon zig-zags around every block on every lane; the greedy order sweeps a street
   before moving on.
4. Consecutive waypoints (and the last back to the first) are joined by shortest paths
   (agent.planning.astar.plan_path) on a map where the cells outside the zone are blocked,
   so the patrol stays in its zone; a leg that cannot be planned there is planned on the full
   map.
5. Repair: the loop is rasterised (samples every cell_m / 2), and the zone cells farther than
   r from it (scipy.ndimage.distance_transform_edt) are covered by extra waypoints: for each
   uncovered cell in turn, its nearest traversable cell (if within r; else the nearest free
   cell of the same connected part outside the zone, if within r) becomes a waypoint, and
   the cells within r of it are taken as covered. The waypoints go where they lengthen the
   loop least (straight lines), except in the last of ``repair_rounds`` rounds, where each
   is visited as an out-and-back from the nearest waypoint: the old legs are kept, so
   coverage only grows and that round leaves no fixable cell unseen (a cheapest insertion
   replaces a leg, which may uncover cells it saw). Zone cells with no such cell within r
   cannot be seen from the loop and are counted in ``uncovered_cells``. A patrol may so step
   a little out of its zone, to see the zone's far corners.

World frame x/y in metres; cells (row, col) as in agent/planning/grid.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from agent.planning.astar import PlanStatus, plan_path
from agent.planning.grid import OccupancyGrid

# Sampling of the loop when it is rasterised, in cells.
_SAMPLE_CELLS = 0.5


@dataclass(frozen=True)
class CoveragePath:
    """waypoints_xy (K, 2): the loop's waypoints in visit order (m); path_xy (M, 2): the closed
    polyline through them, path_xy[0] == path_xy[-1]; length_m: one loop (m);
    uncovered_cells: zone cells farther than the sensor radius from the loop."""

    waypoints_xy: np.ndarray
    path_xy: np.ndarray
    length_m: float
    uncovered_cells: int


def _lane_runs(traversable: np.ndarray, lane_step_cells: int) -> list[list[tuple[int, int]]]:
    """Per lane, bottom to top, its runs of traversable cells, each as its end cells."""
    rows = np.flatnonzero(traversable.any(axis=1))
    if rows.size == 0:
        return []
    first = rows[0] + min(lane_step_cells // 2, rows[-1] - rows[0])
    runs: list[list[tuple[int, int]]] = []
    for row in range(int(first), int(rows[-1]) + 1, lane_step_cells):
        line = np.concatenate([[False], traversable[row], [False]]).astype(np.int8)
        edges = np.flatnonzero(np.diff(line))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            runs.append([(row, int(a))] if a == b - 1 else [(row, int(a)), (row, int(b) - 1)])
    return runs


def _boustrophedon(runs: list[list[tuple[int, int]]]) -> list[tuple[int, int]]:
    """Lane by lane, alternating direction."""
    out: list[tuple[int, int]] = []
    lanes: dict[int, list[list[tuple[int, int]]]] = {}
    for run in runs:
        lanes.setdefault(run[0][0], []).append(run)
    for k, row in enumerate(sorted(lanes)):
        ends = [cell for run in lanes[row] for cell in run]
        out.extend(reversed(ends) if k % 2 else ends)
    return out


def _nearest_run_order(runs: list[list[tuple[int, int]]]) -> list[tuple[int, int]]:
    """Greedy: from the first run, always the run with the nearest end (straight line),
    entered by that end."""
    left = list(range(1, len(runs)))
    out = list(runs[0]) if runs else []
    while left:
        here = np.array(out[-1])
        best, flip, best_d = left[0], False, math.inf
        for i in left:
            for end, reverse in ((runs[i][0], False), (runs[i][-1], True)):
                d = float(np.hypot(*(np.array(end) - here)))
                if d < best_d:
                    best, flip, best_d = i, reverse, d
        left.remove(best)
        out.extend(reversed(runs[best]) if flip else runs[best])
    return out


def _rasterise(path_xy: np.ndarray, grid: OccupancyGrid) -> np.ndarray:
    spec = grid.spec
    mask = np.zeros((spec.rows, spec.cols), dtype=bool)
    for a, b in zip(path_xy[:-1], path_xy[1:], strict=True):
        steps = max(1, math.ceil(np.hypot(*(b - a)) / (_SAMPLE_CELLS * spec.cell_m)))
        t = np.linspace(0.0, 1.0, steps + 1)[:, None]
        pts = a + t * (b - a)
        cols = np.floor((pts[:, 0] - spec.origin_x_m) / spec.cell_m).astype(int)
        rows = np.floor((pts[:, 1] - spec.origin_y_m) / spec.cell_m).astype(int)
        ok = (rows >= 0) & (rows < spec.rows) & (cols >= 0) & (cols < spec.cols)
        mask[rows[ok], cols[ok]] = True
    return mask


def _loop(
    grid: OccupancyGrid, zone_grid: OccupancyGrid, points: list[tuple[float, float]]
) -> np.ndarray:
    """Closed polyline through the points, legs planned in the zone (else on the full map)."""
    if len(points) == 1:
        return np.array([points[0], points[0]])
    pieces = [np.array([points[0]])]
    for a, b in zip(points, points[1:] + points[:1], strict=True):
        leg = plan_path(zone_grid, a, b)
        if leg.status is not PlanStatus.OK:
            leg = plan_path(grid, a, b)
        pieces.append(leg.points_xy[1:] if leg.status is PlanStatus.OK else np.array([b]))
    return np.vstack(pieces)


def _main_component(zone: np.ndarray, free: np.ndarray) -> np.ndarray:
    """The 8-connected component of the free map holding most of the zone's free cells."""
    labels, count = ndimage.label(free, structure=np.ones((3, 3), dtype=bool))
    if count == 0:
        return np.zeros_like(free)
    votes = np.bincount(labels[zone & free], minlength=count + 1)
    votes[0] = 0
    return np.asarray(labels == int(np.argmax(votes)), dtype=bool)


def _repair_waypoints(
    fixable: np.ndarray, nearest: np.ndarray, radius_cells: float, grid: OccupancyGrid
) -> list[tuple[float, float]]:
    """Waypoints (m) that see every fixable cell: for each still unseen one in row-major
    order, its nearest usable cell, which sees the cells within r of it."""
    fixable = fixable.copy()
    span = math.ceil(radius_cells)
    out = []
    for row, col in np.argwhere(fixable):
        if not fixable[row, col]:
            continue
        wr, wc = int(nearest[0][row, col]), int(nearest[1][row, col])
        r0, c0 = max(0, wr - span), max(0, wc - span)
        window = fixable[r0 : wr + span + 1, c0 : wc + span + 1]
        d_row, d_col = np.indices(window.shape)
        window &= np.hypot(d_row + r0 - wr, d_col + c0 - wc) > radius_cells
        out.append(grid.spec.cell_to_world(wr, wc))
    return out


def _cheapest_insertion(points: list[tuple[float, float]], new: tuple[float, float]) -> int:
    """Where in the cycle new lengthens it least (straight lines)."""
    p = np.array(points)
    q = np.roll(p, -1, axis=0)
    extra = np.hypot(*(p - new).T) + np.hypot(*(q - new).T) - np.hypot(*(q - p).T)
    return int(np.argmin(extra)) + 1


def _insert_detour(points: list[tuple[float, float]], new: tuple[float, float]) -> None:
    """Visit new as an out-and-back from the nearest waypoint (straight line): A -> new -> A
    before A's old leg, which is kept, so the loop only gains coverage."""
    k = int(np.argmin(np.hypot(*(np.array(points) - new).T)))
    points[k + 1 : k + 1] = [new, points[k]]


def coverage_path(
    grid: OccupancyGrid,
    zone: np.ndarray,
    sensor_radius_m: float,
    lane_fraction: float = 0.9,
    repair_rounds: int = 3,
) -> CoveragePath:
    """The patrol loop of a zone (bool (rows, cols), True in the zone) for a sensor that sees
    a disc of sensor_radius_m (m) around the vehicle."""
    spec = grid.spec
    zone = np.asarray(zone, dtype=bool) & ~grid.blocked
    reachable = _main_component(zone, ~grid.inflated)
    traversable = zone & reachable
    if not traversable.any():
        return CoveragePath(np.zeros((0, 2)), np.zeros((0, 2)), 0.0, int(zone.sum()))
    zone_grid = OccupancyGrid(spec=spec, blocked=grid.blocked, inflated=grid.inflated | ~zone)
    step = max(1, math.floor(lane_fraction * 2.0 * sensor_radius_m / spec.cell_m))
    runs = _lane_runs(traversable, step)
    orders = [_boustrophedon(runs), _nearest_run_order(runs)]
    loops = [
        (_loop(grid, zone_grid, pts), pts)
        for pts in ([spec.cell_to_world(r, c) for r, c in cells] for cells in orders)
    ]
    path, points = min(loops, key=lambda lp: float(np.sum(np.hypot(*np.diff(lp[0], axis=0).T))))
    radius_cells = sensor_radius_m / spec.cell_m
    # For each cell, the nearest traversable cell (indices) and the distance to it (cells).
    reach, nearest = ndimage.distance_transform_edt(~traversable, return_indices=True)
    # A zone corner seen from nowhere inside the zone may be seen from just outside it.
    reach_out, nearest_out = ndimage.distance_transform_edt(~reachable, return_indices=True)
    use_out = reach > radius_cells
    reach = np.where(use_out, reach_out, reach)
    nearest = np.where(use_out[None], nearest_out, nearest)
    for round_index in range(repair_rounds):
        fixable = _uncovered(path, grid, zone, radius_cells) & (reach <= radius_cells)
        if not fixable.any():
            break
        detour = round_index == repair_rounds - 1
        for new in _repair_waypoints(fixable, nearest, radius_cells, grid):
            if detour:
                _insert_detour(points, new)
            else:
                points.insert(_cheapest_insertion(points, new), new)
        path = _loop(grid, zone_grid, points)
    uncovered = _uncovered(path, grid, zone, radius_cells)
    length = float(np.sum(np.hypot(*np.diff(path, axis=0).T)))
    return CoveragePath(np.array(points), path, length, int(uncovered.sum()))


def _uncovered(
    path_xy: np.ndarray, grid: OccupancyGrid, zone: np.ndarray, radius_cells: float
) -> np.ndarray:
    """Zone cells whose centre is farther than radius_cells from every cell the loop crosses."""
    return zone & (ndimage.distance_transform_edt(~_rasterise(path_xy, grid)) > radius_cells)
