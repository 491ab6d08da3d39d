"""A* shortest paths on an 8-connected occupancy grid (paper section II.B).

Moves: orthogonal steps cost 1 cell, diagonal steps sqrt(2) cells. A diagonal step is allowed
only when both orthogonal cells it passes between are free (the MovingAI no-corner-cutting
rule), so a path never squeezes between two obstacles touching at a corner. The octile
heuristic is consistent for this graph, so the first expansion of the goal is optimal.

Cells are ``(row, col)``; rows run along +y and columns along +x (see ``grid.py``).
"""

from __future__ import annotations

import enum
import heapq
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from agent.planning.grid import OccupancyGrid

_SQRT2 = math.sqrt(2.0)


class PlanStatus(enum.Enum):
    """Outcome of a planning query."""

    OK = "ok"
    START_BLOCKED = "start_blocked"
    GOAL_BLOCKED = "goal_blocked"
    UNREACHABLE = "unreachable"
    OUT_OF_BOUNDS = "out_of_bounds"


@dataclass(frozen=True)
class GridPath:
    """A path of cells.

    status: outcome; cells: (row, col) from start to goal inclusive, empty unless OK;
    length_cells: path cost in cell lengths, inf unless OK; expanded: nodes closed by the search.
    """

    status: PlanStatus
    cells: list[tuple[int, int]]
    length_cells: float
    expanded: int


@dataclass(frozen=True)
class WorldPath:
    """A path in the world frame.

    status: outcome; points_xy: (N, 2) vertices in metres, from the exact start point to the
    exact goal point, shape (0, 2) unless OK; length_m: polyline length in metres, inf unless
    OK; expanded: nodes closed by the grid search.
    """

    status: PlanStatus
    points_xy: np.ndarray
    length_m: float
    expanded: int


def _failed(status: PlanStatus, expanded: int = 0) -> GridPath:
    return GridPath(status=status, cells=[], length_cells=math.inf, expanded=expanded)


def _octile_table(rows: int, cols: int, goal_row: int, goal_col: int) -> list[float]:
    """Octile distance (cells) to the goal for every cell of the padded (rows+2, cols+2) grid."""
    row_index, col_index = np.indices((rows + 2, cols + 2))
    d_row = np.abs(row_index - (goal_row + 1))
    d_col = np.abs(col_index - (goal_col + 1))
    octile = (d_row + d_col) + (_SQRT2 - 2.0) * np.minimum(d_row, d_col)
    return [float(value) for value in octile.ravel()]


def _search(
    free: bytearray, width: int, heuristic: list[float], start: int, goal: int
) -> tuple[list[int], list[float], int, bool]:
    """A* over flat indices of the padded grid; returns (parent, g, expanded, goal_reached)."""
    orthogonal = (1, -1, width, -width)
    # (offset, the two orthogonal offsets whose cells must be free for the diagonal move)
    diagonal = tuple(
        (d_row * width + d_col, d_row * width, d_col) for d_row in (1, -1) for d_col in (1, -1)
    )
    size = len(free)
    g = [math.inf] * size
    parent = [-1] * size
    closed = bytearray(size)
    g[start] = 0.0
    # Entries (f, -g, index): equal f pops the larger g first, i.e. the node nearer the goal.
    heap: list[tuple[float, float, int]] = [(heuristic[start], -0.0, start)]
    expanded = 0
    while heap:
        _, _, current = heapq.heappop(heap)
        if closed[current]:
            continue  # stale entry left by a later improvement
        closed[current] = 1
        expanded += 1
        if current == goal:
            return parent, g, expanded, True
        g_current = g[current]
        for offset in orthogonal:
            neighbour = current + offset
            if free[neighbour] and not closed[neighbour] and g_current + 1.0 < g[neighbour]:
                g_new = g_current + 1.0
                g[neighbour] = g_new
                parent[neighbour] = current
                heapq.heappush(heap, (g_new + heuristic[neighbour], -g_new, neighbour))
        for offset, side_a, side_b in diagonal:
            neighbour = current + offset
            if (
                free[neighbour]
                and not closed[neighbour]
                and free[current + side_a]
                and free[current + side_b]
                and g_current + _SQRT2 < g[neighbour]
            ):
                g_new = g_current + _SQRT2
                g[neighbour] = g_new
                parent[neighbour] = current
                heapq.heappush(heap, (g_new + heuristic[neighbour], -g_new, neighbour))
    return parent, g, expanded, False


def astar_grid(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> GridPath:
    """Shortest 8-connected, no-corner-cutting path of free cells from start to goal.

    blocked: bool (rows, cols), True = not traversable. start/goal: (row, col). Never raises
    on unreachable goals: the status says why no path exists (bounds are checked first, then
    start, then goal).
    """
    grid = np.asarray(blocked, dtype=bool)
    rows, cols = grid.shape
    if not all(0 <= r < rows and 0 <= c < cols for r, c in (start, goal)):
        return _failed(PlanStatus.OUT_OF_BOUNDS)
    if grid[start]:
        return _failed(PlanStatus.START_BLOCKED)
    if grid[goal]:
        return _failed(PlanStatus.GOAL_BLOCKED)
    # A ring of blocked cells around the map removes all bounds checks from the inner loop.
    width = cols + 2
    padded = np.zeros((rows + 2, width), dtype=np.uint8)
    padded[1:-1, 1:-1] = ~grid
    start_index = (start[0] + 1) * width + start[1] + 1
    goal_index = (goal[0] + 1) * width + goal[1] + 1
    heuristic = _octile_table(rows, cols, goal[0], goal[1])
    parent, g, expanded, reached = _search(
        bytearray(padded.tobytes()), width, heuristic, start_index, goal_index
    )
    if not reached:
        return _failed(PlanStatus.UNREACHABLE, expanded)
    cells: list[tuple[int, int]] = []
    index = goal_index
    while index != -1:
        padded_row, padded_col = divmod(index, width)
        cells.append((padded_row - 1, padded_col - 1))
        index = parent[index]
    cells.reverse()
    return GridPath(
        status=PlanStatus.OK, cells=cells, length_cells=g[goal_index], expanded=expanded
    )


def _snap_to_free(
    grid: OccupancyGrid, x_m: float, y_m: float, snap_radius_m: float
) -> tuple[int, int] | None:
    """Free cell of grid.inflated whose centre is nearest (x_m, y_m), within snap_radius_m."""
    spec = grid.spec
    row, col = spec.world_to_cell(x_m, y_m)
    reach = math.ceil(snap_radius_m / spec.cell_m) + 1
    row_lo, row_hi = max(0, row - reach), min(spec.rows, row + reach + 1)
    col_lo, col_hi = max(0, col - reach), min(spec.cols, col + reach + 1)
    if row_lo >= row_hi or col_lo >= col_hi:
        return None
    rows, cols = np.mgrid[row_lo:row_hi, col_lo:col_hi]
    dx_m = spec.origin_x_m + (cols + 0.5) * spec.cell_m - x_m
    dy_m = spec.origin_y_m + (rows + 0.5) * spec.cell_m - y_m
    distance_m = np.hypot(dx_m, dy_m)
    distance_m[grid.inflated[row_lo:row_hi, col_lo:col_hi]] = np.inf
    best = int(np.argmin(distance_m))
    if not distance_m.flat[best] <= snap_radius_m:
        return None
    return int(rows.flat[best]), int(cols.flat[best])


def _corner_cells(cells: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """The cells with collinear interior cells removed (first and last kept)."""
    if len(cells) <= 2:
        return list(cells)
    kept = [cells[0]]
    for before, here, after in zip(cells, cells[1:], cells[2:], strict=False):
        incoming = (here[0] - before[0], here[1] - before[1])
        outgoing = (after[0] - here[0], after[1] - here[1])
        if incoming != outgoing:
            kept.append(here)
    kept.append(cells[-1])
    return kept


def _world_failed(status: PlanStatus, expanded: int = 0) -> WorldPath:
    return WorldPath(status, np.zeros((0, 2)), math.inf, expanded)


CellSearch = Callable[[tuple[int, int], tuple[int, int]], GridPath]
"""search(start_cell, goal_cell) -> GridPath on the grid's inflated map."""


def plan_path(
    grid: OccupancyGrid,
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    snap_radius_m: float = 0.5,
    search: CellSearch | None = None,
) -> WorldPath:
    """Shortest collision-free polyline (metres, world frame) on grid.inflated.

    The search is jump point search (jps.py, same graph and lengths as astar_grid, compiled)
    unless `search` is given (an incremental replanner, say).
    A start inside the inflation margin (a vehicle may sit there) is snapped to the nearest
    free cell centre within snap_radius_m; the path then leaves from start_xy towards that
    centre. A goal in a blocked cell of grid.inflated gives GOAL_BLOCKED. The polyline is the
    cell centres with collinear interior points removed, the first replaced by start_xy (unless
    snapped) and the last by goal_xy.
    """
    spec = grid.spec
    start_cell = spec.world_to_cell(*start_xy)
    goal_cell = spec.world_to_cell(*goal_xy)
    if not (spec.in_bounds(*start_cell) and spec.in_bounds(*goal_cell)):
        return _world_failed(PlanStatus.OUT_OF_BOUNDS)
    snapped = bool(grid.inflated[start_cell])
    if snapped:
        snap_cell = _snap_to_free(grid, start_xy[0], start_xy[1], snap_radius_m)
        if snap_cell is None:
            return _world_failed(PlanStatus.START_BLOCKED)
        start_cell = snap_cell
    if grid.inflated[goal_cell]:
        return _world_failed(PlanStatus.GOAL_BLOCKED)
    cell_path = (search or grid.planner().search)(start_cell, goal_cell)
    if cell_path.status is not PlanStatus.OK:
        return _world_failed(cell_path.status, cell_path.expanded)
    centres = [spec.cell_to_world(row, col) for row, col in _corner_cells(cell_path.cells)]
    # Snapped: keep the free centre so the vehicle first backs out of the margin towards it.
    body = centres if snapped else centres[1:]
    vertices = [(float(start_xy[0]), float(start_xy[1])), *body]
    goal_point = (float(goal_xy[0]), float(goal_xy[1]))
    if len(vertices) == 1:
        vertices.append(goal_point)
    else:
        vertices[-1] = goal_point
    points_xy = np.array(vertices, dtype=float)
    length_m = float(np.sum(np.hypot(*np.diff(points_xy, axis=0).T)))
    return WorldPath(PlanStatus.OK, points_xy, length_m, cell_path.expanded)
