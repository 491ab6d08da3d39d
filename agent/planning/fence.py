"""The geofence on a planning grid (issue 13, item 4): its cells, before inflation.

A keep-out zone blocks every cell whose square meets the polygon: its centre inside the polygon
(the even-odd rule of messages/fence.py, vectorised) or within half the cell's diagonal of an
edge. The keep-in blocks every cell whose square reaches outside it (the same, for its
complement). Marked into the raw `blocked` map before inflation, they are grown by the
vehicle's clearance like a box, so its body centre keeps at least the inflation less half a
diagonal from a keep-out zone and from the keep-in's edge. Quadrotors: a keep-out zone blocks
its columns only between its heights (voxel rows of the band).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from agent.planning.grid import GridSpec, OccupancyGrid, inflate_obstacles
from agent.planning.voxel import VoxelGrid, VoxelSpec, inflate_obstacles_3d, voxel_centres
from messages.fence import GeofenceSpec

Polygon = Sequence[tuple[float, float]]


def _centres(spec: GridSpec) -> tuple[np.ndarray, np.ndarray]:
    """World x (rows, cols) and y (rows, cols) of every cell centre, m."""
    xs = spec.origin_x_m + (np.arange(spec.cols) + 0.5) * spec.cell_m
    ys = spec.origin_y_m + (np.arange(spec.rows) + 0.5) * spec.cell_m
    return np.meshgrid(xs, ys)


def points_in_polygon(x_m: np.ndarray, y_m: np.ndarray, polygon: Polygon) -> np.ndarray:
    """Bool array of x_m's shape: the even-odd rule (a ray toward +x crosses an odd number of
    edges), the same as messages.fence.point_in_polygon."""
    inside = np.zeros(np.shape(x_m), dtype=bool)
    count = len(polygon)
    for k in range(count):
        (x0, y0), (x1, y1) = polygon[k], polygon[(k + 1) % count]
        if y0 == y1:
            continue  # a horizontal edge is never crossed (its ends' straddle test fails)
        straddles = (y0 > y_m) != (y1 > y_m)
        x_cross = x0 + (y_m - y0) * (x1 - x0) / (y1 - y0)
        inside ^= straddles & (x_m < x_cross)
    return inside


def distance_to_edges_m(x_m: np.ndarray, y_m: np.ndarray, polygon: Polygon) -> np.ndarray:
    """Distance (m) from every point to the polygon's nearest edge, x_m's shape."""
    best = np.full(np.shape(x_m), np.inf)
    count = len(polygon)
    for k in range(count):
        (x0, y0), (x1, y1) = polygon[k], polygon[(k + 1) % count]
        dx, dy = x1 - x0, y1 - y0
        length2 = dx * dx + dy * dy
        along = (x_m - x0) * dx + (y_m - y0) * dy
        t = np.clip(along / length2, 0.0, 1.0) if length2 > 0 else np.zeros(np.shape(x_m))
        best = np.minimum(best, np.hypot(x_m - (x0 + t * dx), y_m - (y0 + t * dy)))
    return best


def polygon_cells(spec: GridSpec, polygon: Polygon, outside: bool = False) -> np.ndarray:
    """Bool (rows, cols): the cells whose square meets the polygon (outside=False) or meets
    its outside (outside=True): centre on that side, or within half a diagonal of an edge."""
    x_m, y_m = _centres(spec)
    inside = points_in_polygon(x_m, y_m, polygon)
    near = distance_to_edges_m(x_m, y_m, polygon) <= spec.cell_m * math.sqrt(2.0) / 2.0
    return np.asarray(((~inside) if outside else inside) | near, dtype=bool)


def fence_cells(
    spec: GridSpec, keep_in: Polygon, keep_out: Sequence[Polygon]
) -> np.ndarray:
    """Bool (rows, cols): every cell the fence blocks (the keep-in's outside, the keep-out
    zones); keep_in empty: no keep-in."""
    blocked = np.zeros((spec.rows, spec.cols), dtype=bool)
    if keep_in:
        blocked |= polygon_cells(spec, keep_in, outside=True)
    for polygon in keep_out:
        blocked |= polygon_cells(spec, polygon)
    return blocked


def nearest_free_cell(free: np.ndarray, cell: tuple[int, int]) -> tuple[int, int] | None:
    """The free cell (True in `free`, (rows, cols)) nearest to `cell` by centre distance
    (ties: the first in row-major order); None when none is free."""
    rows, cols = np.nonzero(free)
    if rows.size == 0:
        return None
    best = int(np.argmin((rows - cell[0]) ** 2 + (cols - cell[1]) ** 2))
    return int(rows[best]), int(cols[best])


def ground_fence_cells(spec: GridSpec, fence: GeofenceSpec) -> np.ndarray:
    """fence_cells of the keep-in and of the keep-out zones that reach the ground (z_min_m
    <= 0: a ground robot, z = 0, is in their band)."""
    zones = [z.polygon_m for z in fence.keep_out if z.z_min_m <= 0.0]
    return fence_cells(spec, fence.keep_in_m, zones)


def fenced_grid(grid: OccupancyGrid, fence: GeofenceSpec, inflation_m: float) -> OccupancyGrid:
    """The grid with the fence's cells (the keep-in's outside, keep-out zones that reach the
    ground) marked as obstacles before inflation; the grid itself when there is no fence."""
    if not fence.active:
        return grid
    blocked = grid.blocked | ground_fence_cells(grid.spec, fence)
    inflated = inflate_obstacles(blocked, inflation_m, grid.spec.cell_m)
    return OccupancyGrid(spec=grid.spec, blocked=blocked, inflated=inflated)


def fence_voxels(spec: VoxelSpec, fence: GeofenceSpec) -> np.ndarray:
    """Bool (nz, ny, nx): the voxels a quadrotor's fence blocks. The keep-in's outside at
    every height; a keep-out zone's cells (polygon_cells, on the voxels' columns) in the voxel
    layers that meet its band z_min_m..z_max_m (a layer spans its centre +- half a voxel)."""
    blocked = np.zeros(spec.shape, dtype=bool)
    if not fence.active:
        return blocked
    columns = GridSpec(spec.origin_x_m, spec.origin_y_m, spec.cell_m, spec.ny, spec.nx)
    if fence.keep_in_m:
        blocked[:, polygon_cells(columns, fence.keep_in_m, outside=True)] = True
    _, _, zs = voxel_centres(spec)
    half = spec.cell_m / 2.0
    for zone in fence.keep_out:
        layers = (zs + half >= zone.z_min_m) & (zs - half <= zone.z_max_m)
        cells = polygon_cells(columns, zone.polygon_m)
        blocked[layers] |= cells[np.newaxis, :, :]
    return blocked


def fenced_voxel_grid(grid: VoxelGrid, fence: GeofenceSpec, clearance_m: float) -> VoxelGrid:
    """The voxel map with the fence's voxels marked before inflation (the grid itself when
    there is no fence): a quadrotor plans round a keep-out zone, or over or under its band."""
    if not fence.active:
        return grid
    blocked = grid.blocked | fence_voxels(grid.spec, fence)
    inflated = inflate_obstacles_3d(blocked, clearance_m, grid.spec.cell_m)
    return VoxelGrid(spec=grid.spec, blocked=blocked, inflated=inflated)
