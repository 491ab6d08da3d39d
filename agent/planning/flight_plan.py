"""A quadrotor's 3D plans over the scenario's map: the voxel map of its buildings and legs
from wherever the vehicle is (on the ground or flying) to a goal in the air.

The map: every box of the scenario stands on the ground up to its height (a wall, height None,
up to above the ceiling), the volume is the map's rectangle from the ground to ceiling_m, the
voxels below floor_m and above ceiling_m are blocked, and everything is inflated by the
vehicle's clearance (rotor span + margin; the map's edges too). A leg from the ground is a
vertical climb to the cruise altitude, then the A* path (agent/planning/astar3d.py) from
there; a leg from the air starts the A* path where the vehicle is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agent.planning.astar import PlanStatus
from agent.planning.astar3d import VoxelPlanner, WorldPath3D, plan_path_3d
from agent.planning.voxel import Box3D, VoxelGrid, VoxelSpec
from messages.scenario import MapSpec


@dataclass(frozen=True)
class FlightMapParams:
    """voxel_m: cell (m). clearance_m: inflation radius (m). floor_m / ceiling_m: the flyable
    band (m, world z). cruise_m: take-off altitude (m)."""

    voxel_m: float
    clearance_m: float
    floor_m: float
    ceiling_m: float
    cruise_m: float


def flight_grid(spec: MapSpec, params: FlightMapParams) -> VoxelGrid:
    """The inflated voxel map of the scenario's known boxes (see the module docstring)."""
    cell = params.voxel_m
    nx = max(1, round(spec.width_m / cell))
    ny = max(1, round(spec.height_m / cell))
    nz = max(1, round((params.ceiling_m + cell) / cell))
    volume = VoxelSpec(0.0, 0.0, 0.0, cell, nx, ny, nz)
    top = params.ceiling_m + 2 * cell
    boxes: list[Box3D] = [
        (b.xmin_m, b.ymin_m, -cell, b.xmax_m, b.ymax_m, min(b.top_m, top))
        for b in spec.obstacles
        if b.known
    ]
    return VoxelGrid.from_boxes(
        volume, boxes, params.clearance_m, floor_m=params.floor_m, ceiling_m=params.ceiling_m
    )


def segment_free(grid: VoxelGrid, a_m: np.ndarray, b_m: np.ndarray) -> bool:
    """True when every point of the segment a-b (sampled every quarter voxel) lies in a free
    voxel of grid.inflated (and in the volume)."""
    spec = grid.spec
    count = max(2, int(np.ceil(np.linalg.norm(b_m - a_m) / (0.25 * spec.cell_m))) + 1)
    for t in np.linspace(0.0, 1.0, count):
        cell = spec.world_to_voxel(*(float(v) for v in a_m + t * (b_m - a_m)))
        if not spec.in_bounds(*cell) or grid.inflated[cell]:
            return False
    return True


def shortcut(grid: VoxelGrid, points_m: np.ndarray) -> np.ndarray:
    """String-pulling of a voxel path (N, 3): from each kept vertex, jump to the farthest later
    vertex that it sees along a free segment. The path gets shorter, never blocked, and loses
    the 45-degree zigzags of the voxel moves (fewer corners for the carrot to slow at)."""
    kept, i = [0], 0
    while i < len(points_m) - 1:
        j = len(points_m) - 1
        while j > i + 1 and not segment_free(grid, points_m[i], points_m[j]):
            j -= 1
        kept.append(j)
        i = j
    return points_m[kept]


class FlightPlanner:
    """Legs on one map, with the voxel search reused between them."""

    def __init__(self, grid: VoxelGrid, params: FlightMapParams) -> None:
        self.grid, self.params = grid, params
        self.planner = VoxelPlanner(grid.inflated)

    def leg(
        self, here_m: tuple[float, float, float], goal_m: tuple[float, float, float]
    ) -> WorldPath3D:
        """The path from here (m) to goal (m): a climb to cruise first when on the ground."""
        x, y, z = here_m
        grounded = z < self.params.floor_m
        start = (x, y, self.params.cruise_m) if grounded else here_m
        path = plan_path_3d(self.grid, start, goal_m, snap_radius_m=1.0, planner=self.planner)
        if path.status is not PlanStatus.OK:
            return path
        points = shortcut(self.grid, path.points_xyz)
        length_m = float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))
        path = WorldPath3D(PlanStatus.OK, points, length_m, path.expanded)
        if not grounded:
            return path
        points = np.vstack([np.array([here_m]), path.points_xyz])
        climb_m = float(np.linalg.norm(points[1] - points[0]))
        return WorldPath3D(PlanStatus.OK, points, path.length_m + climb_m, path.expanded)
