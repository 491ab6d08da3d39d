"""Occupancy grids for path planning: the C-space cell decomposition of paper section II.B.

Conventions: world frame x/y in metres. A grid is indexed ``[row, col]``; rows run along +y and
columns along +x, so cell (0, 0) is the lower-left cell, whose lower-left corner is the grid
origin. Boolean maps are ``True`` where a cell is blocked.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage

from messages.scenario import MapSpec

# Slack on "distance <= radius" comparisons so that a radius that is an exact multiple of the
# cell size is not lost to floating-point rounding (units: cells).
_DISTANCE_SLACK_CELLS = 1e-9


@dataclass(frozen=True)
class GridSpec:
    """Geometry of a regular grid in the world frame.

    origin_x_m, origin_y_m: world position of the grid's lower-left corner, metres.
    cell_m: side length of a square cell, metres (> 0).
    rows: number of cells along +y; cols: number of cells along +x (both >= 1).
    """

    origin_x_m: float
    origin_y_m: float
    cell_m: float
    rows: int
    cols: int

    def __post_init__(self) -> None:
        if not self.cell_m > 0.0:
            raise ValueError(f"cell_m must be > 0, got {self.cell_m}")
        if self.rows < 1 or self.cols < 1:
            raise ValueError(f"rows and cols must be >= 1, got {self.rows}x{self.cols}")

    def world_to_cell(self, x_m: float, y_m: float) -> tuple[int, int]:
        """(row, col) of the cell containing the world point (floor); may be out of bounds."""
        col = math.floor((x_m - self.origin_x_m) / self.cell_m)
        row = math.floor((y_m - self.origin_y_m) / self.cell_m)
        return row, col

    def cell_to_world(self, row: int, col: int) -> tuple[float, float]:
        """World (x_m, y_m) of the centre of cell (row, col)."""
        return (
            self.origin_x_m + (col + 0.5) * self.cell_m,
            self.origin_y_m + (row + 0.5) * self.cell_m,
        )

    def in_bounds(self, row: int, col: int) -> bool:
        """True if (row, col) is a cell of this grid."""
        return 0 <= row < self.rows and 0 <= col < self.cols

    @staticmethod
    def covering(
        width_m: float,
        height_m: float,
        cell_m: float,
        origin_x_m: float = 0.0,
        origin_y_m: float = 0.0,
    ) -> GridSpec:
        """Smallest grid of cell_m cells covering a width_m x height_m rectangle at the origin."""
        # The slack keeps e.g. 1.1 m / 0.1 m (= 11.000000000000002) at 11 cells.
        cols = max(1, math.ceil(width_m / cell_m - _DISTANCE_SLACK_CELLS))
        rows = max(1, math.ceil(height_m / cell_m - _DISTANCE_SLACK_CELLS))
        return GridSpec(origin_x_m, origin_y_m, cell_m, rows, cols)


def _cell_centres(spec: GridSpec) -> tuple[np.ndarray, np.ndarray]:
    """World x of every column centre (cols,) and y of every row centre (rows,), metres."""
    xs = spec.origin_x_m + (np.arange(spec.cols) + 0.5) * spec.cell_m
    ys = spec.origin_y_m + (np.arange(spec.rows) + 0.5) * spec.cell_m
    return xs, ys


def rasterize_boxes(
    spec: GridSpec, boxes: Sequence[tuple[float, float, float, float]]
) -> np.ndarray:
    """Bool map (rows, cols), True where a cell centre lies inside a box (boundary included).

    boxes are axis-aligned ``(xmin_m, ymin_m, xmax_m, ymax_m)`` in the world frame; swapped
    bounds are accepted.
    """
    blocked = np.zeros((spec.rows, spec.cols), dtype=bool)
    xs, ys = _cell_centres(spec)
    for x_a, y_a, x_b, y_b in boxes:
        in_x = (xs >= min(x_a, x_b)) & (xs <= max(x_a, x_b))
        in_y = (ys >= min(y_a, y_b)) & (ys <= max(y_a, y_b))
        blocked |= in_y[:, np.newaxis] & in_x[np.newaxis, :]
    return blocked


def inflate_obstacles(
    blocked: np.ndarray, radius_m: float, cell_m: float, border_blocked: bool = True
) -> np.ndarray:
    """Grow obstacles by radius_m: True where a cell centre is within radius_m of a blocked one.

    Distances are Euclidean between cell centres (cells * cell_m), the comparison inclusive.
    With border_blocked, every cell outside the map counts as blocked, so cells within
    radius_m of the map edge are blocked too. Returns a new bool array of blocked's shape.
    Any number of dimensions works (voxel.inflate_obstacles_3d uses it for volumes).
    """
    source = np.asarray(blocked, dtype=bool)
    if border_blocked:
        # One ring of outside cells suffices: the nearest outside cell is always in it.
        source = np.pad(source, 1, mode="constant", constant_values=True)
    if not source.any():
        inflated = np.zeros(source.shape, dtype=bool)
    else:
        # distance_transform_edt measures, for each non-zero (free) cell, the distance in
        # cells to the nearest zero (blocked) cell.
        distance_cells = ndimage.distance_transform_edt(~source)
        inflated = distance_cells <= max(radius_m, 0.0) / cell_m + _DISTANCE_SLACK_CELLS
    if border_blocked:
        inflated = inflated[(slice(1, -1),) * inflated.ndim]
    return np.asarray(inflated, dtype=bool)


def _disc_offsets(radius_m: float, cell_m: float) -> np.ndarray:
    """(k, 2) integer (d_row, d_col) offsets whose centre distance is within radius_m."""
    reach_cells = max(0.0, radius_m / cell_m) + _DISTANCE_SLACK_CELLS
    span = math.floor(reach_cells)
    d_row, d_col = np.mgrid[-span : span + 1, -span : span + 1]
    inside = d_row**2 + d_col**2 <= reach_cells**2
    return np.stack([d_row[inside], d_col[inside]], axis=1)


@dataclass(eq=False)
class OccupancyGrid:
    """A planning map: raw obstacles and their inflation, on one grid (compared by identity).

    spec: the grid geometry.
    blocked: raw obstacles, bool (rows, cols).
    inflated: the planning map, bool (rows, cols): obstacles grown by the vehicle's clearance.
    Change the maps through add_obstacle_points (which also drops the cached planner).
    """

    spec: GridSpec
    blocked: np.ndarray
    inflated: np.ndarray
    _planner: Any = field(default=None, init=False, repr=False)

    def planner(self) -> Any:
        """The JumpPointPlanner of the current `inflated` map, rebuilt after a change."""
        if self._planner is None:
            from agent.planning.jps import JumpPointPlanner  # jps imports this module

            self._planner = JumpPointPlanner(self.inflated)
        return self._planner

    @classmethod
    def from_boxes(
        cls,
        spec: GridSpec,
        boxes: Sequence[tuple[float, float, float, float]],
        inflation_radius_m: float,
        border_blocked: bool = True,
    ) -> OccupancyGrid:
        """Map of axis-aligned boxes (xmin_m, ymin_m, xmax_m, ymax_m) inflated by a radius (m)."""
        blocked = rasterize_boxes(spec, boxes)
        inflated = inflate_obstacles(blocked, inflation_radius_m, spec.cell_m, border_blocked)
        return cls(spec=spec, blocked=blocked, inflated=inflated)

    def is_free_xy(self, x_m: float, y_m: float) -> bool:
        """The world point is inside the grid and in no inflated cell."""
        row, col = self.spec.world_to_cell(x_m, y_m)
        return self.spec.in_bounds(row, col) and not bool(self.inflated[row, col])

    def add_obstacle_points(
        self, points_xy: Sequence[tuple[float, float]], inflation_radius_m: float
    ) -> np.ndarray:
        """Mark the cells containing world points (metres) as blocked; returns the cells of
        `inflated` that became blocked, (k, 2) of (row, col), empty when nothing changed.

        Points outside the grid are ignored. ``inflated`` is updated incrementally by stamping
        a disc of inflation_radius_m around each new cell, which equals a full re-inflation
        because inflation is a union of such discs.
        """
        cells = [self.spec.world_to_cell(x_m, y_m) for x_m, y_m in points_xy]
        inside = [(row, col) for row, col in cells if self.spec.in_bounds(row, col)]
        if not inside:
            return np.zeros((0, 2), dtype=np.intp)
        index = np.array(inside, dtype=np.intp)
        new_cells = index[~self.blocked[index[:, 0], index[:, 1]]]
        if new_cells.size == 0:
            return np.zeros((0, 2), dtype=np.intp)
        self.blocked[new_cells[:, 0], new_cells[:, 1]] = True
        disc = _disc_offsets(inflation_radius_m, self.spec.cell_m)
        stamped = (new_cells[:, np.newaxis, :] + disc[np.newaxis, :, :]).reshape(-1, 2)
        rows, cols = stamped[:, 0], stamped[:, 1]
        keep = (rows >= 0) & (rows < self.spec.rows) & (cols >= 0) & (cols < self.spec.cols)
        rows, cols = rows[keep], cols[keep]
        fresh = ~self.inflated[rows, cols]
        changed = np.unique(np.column_stack([rows[fresh], cols[fresh]]), axis=0)
        self.inflated[rows, cols] = True
        if changed.size:
            self._planner = None
        return changed


def scenario_grid(world: MapSpec, inflation_radius_m: float) -> OccupancyGrid:
    """The map of a scenario's known obstacles, inflated by inflation_radius_m."""
    spec = GridSpec.covering(world.width_m, world.height_m, world.cell_m)
    boxes = [(b.xmin_m, b.ymin_m, b.xmax_m, b.ymax_m) for b in world.obstacles if b.known]
    return OccupancyGrid.from_boxes(spec, boxes, inflation_radius_m)
