"""Map and plan stage: the agent's occupancy grid, its paths, and their repair.

The prior map is the scenario's known obstacles inflated by the body radius plus a margin.
Range hits add obstacles as they are seen; when one lands on the path being followed, the
path is planned again from the vehicle, by an incremental replanner that repairs its search
tree toward the task's goal instead of searching afresh (paper II.B's brute-force
replanning, made incremental).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agent.planning.astar import PlanStatus, WorldPath, plan_path
from agent.planning.fence import fenced_grid, ground_fence_cells
from agent.planning.grid import OccupancyGrid, inflate_obstacles, scenario_grid
from agent.planning.incremental import IncrementalPlanner
from messages.fence import GeofenceSpec
from messages.scenario import MapSpec, Scenario


def build_grid(scenario: Scenario, inflation_radius_m: float) -> OccupancyGrid:
    """The agent's prior map: the scenario's known obstacles and its geofence (the keep-in's
    outside, the keep-out zones: agent/planning/fence.py), inflated."""
    open_grid = scenario_grid(scenario.map, inflation_radius_m)
    return fenced_grid(open_grid, scenario.geofence, inflation_radius_m)


@dataclass(frozen=True)
class MapInput:
    """One reading's news for the map: the vehicle's position (m, world frame), its range
    hits (world-frame points, m), the path it follows ((N, 2), m), and the task's goal when
    a blocked path is to be replanned (None: not following a task's path)."""

    position_xy: tuple[float, float]
    range_hits_xy: tuple[tuple[float, float], ...]
    path_xy: np.ndarray
    replan_goal_xy: tuple[float, float] | None


@dataclass(frozen=True)
class MapOutput:
    """replanned: the new path when a hit blocked the old one (None: nothing to replan)."""

    replanned: WorldPath | None = None


class MapAndPlan:
    """The grid, the replanner of the current task, and how often a path was replanned."""

    def __init__(self, scenario: Scenario, inflation_m: float) -> None:
        self.inflation_m = inflation_m
        self.grid = build_grid(scenario, inflation_m)
        self.world: MapSpec = scenario.map
        self.fence = scenario.geofence
        self.replanner: IncrementalPlanner | None = None
        self.replans = 0

    def plan(self, start_xy: tuple[float, float], goal_xy: tuple[float, float]) -> WorldPath:
        """A fresh shortest path on the current map."""
        return plan_path(self.grid, start_xy, goal_xy)

    def plan_leg(
        self,
        start_xy: tuple[float, float],
        goal_xy: tuple[float, float],
        path: WorldPath | None = None,
    ) -> WorldPath:
        """A leg's path (`path` when one is already planned, else a fresh one), and the
        replanner that will repair it toward goal_xy (none when there is no path)."""
        path = path if path is not None else self.plan(start_xy, goal_xy)
        self.replanner = None
        if path.status is PlanStatus.OK:
            goal_cell = self.grid.spec.world_to_cell(*goal_xy)
            self.replanner = IncrementalPlanner(self.grid.inflated, goal_cell)
        return path

    def set_fence(self, fence: GeofenceSpec) -> None:
        """A new geofence (central's, at run time): the map again from the known obstacles,
        the new fence and the range hits found so far (those inside the old fence's cells are
        lost with them). The replanner is dropped: the caller plans afresh."""
        prior = scenario_grid(self.world, self.inflation_m).blocked
        old = ground_fence_cells(self.grid.spec, self.fence)
        hits = self.grid.blocked & ~prior & ~old
        blocked = prior | ground_fence_cells(self.grid.spec, fence) | hits
        inflated = inflate_obstacles(blocked, self.inflation_m, self.grid.spec.cell_m)
        self.grid = OccupancyGrid(spec=self.grid.spec, blocked=blocked, inflated=inflated)
        self.fence, self.replanner = fence, None

    def warm_up(self, xy: tuple[float, float]) -> None:
        """Run every compiled planner once (numba compiles on first use, or loads its cache)."""
        plan_path(self.grid, xy, xy)
        repair = IncrementalPlanner(np.zeros((3, 3), dtype=bool), (2, 2))
        repair.plan((0, 0))
        repair.add_obstacles([(1, 1)])  # and its repair of the search tree
        repair.plan((0, 0))

    def update(self, inp: MapInput) -> MapOutput:
        """Add the range hits to the map; replan when one blocks the path ahead."""
        if not inp.range_hits_xy:
            return MapOutput()
        changed = self.grid.add_obstacle_points(inp.range_hits_xy, self.inflation_m)
        if not changed.size:
            return MapOutput()
        if self.replanner is not None:
            self.replanner.add_obstacles([(int(r), int(c)) for r, c in changed])
        here = inp.position_xy
        goal = inp.replan_goal_xy
        if goal is None or not path_blocked(self.grid, inp.path_xy, here, self.inflation_m):
            return MapOutput()
        self.replans += 1
        search = None
        if self.replanner is not None:
            replanner = self.replanner
            search = lambda start, _goal: replanner.plan(start)  # noqa: E731 - goal is fixed
        return MapOutput(replanned=plan_path(self.grid, here, goal, search=search))

    def is_clear(self, points_xy: np.ndarray) -> bool:
        """The tracker's map check: see path_clear."""
        return path_clear(self.grid, points_xy)

    def is_free_xy(self, x_m: float, y_m: float) -> bool:
        """Collision avoidance's map check: the point is inside the map and in no inflated
        cell of this vehicle's map (known obstacles and those its range sensor found)."""
        return self.grid.is_free_xy(x_m, y_m)


def path_blocked(
    grid: OccupancyGrid,
    points_xy: np.ndarray,
    position_xy: tuple[float, float],
    inflation_m: float,
) -> bool:
    """True when an inflated cell lies on the polyline (N, 2), metres, sampled every half
    cell, farther than inflation_m from the vehicle at position_xy (the start may sit in the
    margin: only cells ahead of the vehicle count)."""
    spec = grid.spec
    for (x0, y0), (x1, y1) in zip(points_xy[:-1], points_xy[1:], strict=True):
        samples = max(2, int(math.hypot(x1 - x0, y1 - y0) / (spec.cell_m / 2)) + 1)
        for t in np.linspace(0.0, 1.0, samples):
            row, col = spec.world_to_cell(x0 + t * (x1 - x0), y0 + t * (y1 - y0))
            if spec.in_bounds(row, col) and grid.inflated[row, col]:
                away_m = math.hypot(
                    x0 + t * (x1 - x0) - position_xy[0], y0 + t * (y1 - y0) - position_xy[1]
                )
                if away_m > inflation_m:
                    return True
    return False


def path_clear(grid: OccupancyGrid, points_xy: np.ndarray) -> bool:
    """True when no inflated cell lies on the polyline (N, 2), metres, sampled every half
    cell, beyond the cell of its first point (the vehicle's own)."""
    spec = grid.spec
    steps = np.hypot(*np.diff(points_xy, axis=0).T)
    per_segment = np.maximum(2, np.ceil(steps / (spec.cell_m / 2)).astype(int) + 1)
    t = np.concatenate([np.linspace(0.0, 1.0, n) for n in per_segment])
    start = np.repeat(points_xy[:-1], per_segment, axis=0)
    end = np.repeat(points_xy[1:], per_segment, axis=0)
    sampled = start + t[:, None] * (end - start)
    cols = np.floor((sampled[:, 0] - spec.origin_x_m) / spec.cell_m).astype(int)
    rows = np.floor((sampled[:, 1] - spec.origin_y_m) / spec.cell_m).astype(int)
    away = (rows != rows[0]) | (cols != cols[0])
    inside = (rows >= 0) & (rows < spec.rows) & (cols >= 0) & (cols < spec.cols)
    return not bool(np.any(grid.inflated[rows[away & inside], cols[away & inside]]))
