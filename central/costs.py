"""Path-length costs on central's copy of the map, with the planner the agents use.

Central needs target-to-target lengths when a unit visits several targets (the agents give
their own start-to-target lengths in their bids); `swarm assign` needs both.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from agent.planning.astar import PlanStatus, plan_path
from agent.planning.grid import OccupancyGrid

Point = tuple[float, float]
APPROACH_BACK_M = 1.0  # how far before the goal a vehicle's approach direction is taken, m


class PlannerCosts:
    """Shortest collision-free path lengths (m) between world points on an inflated grid;
    +inf where there is none. Without a grid: straight-line distances."""

    def __init__(self, grid: OccupancyGrid | None) -> None:
        self.grid = grid

    def length(self, a: Point, b: Point) -> float:
        if self.grid is None:
            return math.dist(a, b)
        path = plan_path(self.grid, a, b)
        return path.length_m if path.status is PlanStatus.OK else math.inf

    def approach_point(self, start: Point, goal: Point, back_m: float = APPROACH_BACK_M) -> Point:
        """Where a vehicle going from start to goal comes in from: the point of its planned
        path back_m before the goal (the start when the path is shorter, or without a map)."""
        if self.grid is None:
            return start
        path = plan_path(self.grid, start, goal)
        if path.status is not PlanStatus.OK or len(path.points_xy) < 2:
            return start
        points = path.points_xy[::-1]
        left = back_m
        for a, b in zip(points[:-1], points[1:], strict=True):
            step = math.dist(a, b)
            if step >= left:
                t = left / step
                return (float(a[0] + t * (b[0] - a[0])), float(a[1] + t * (b[1] - a[1])))
            left -= step
        return start

    def is_free(self, x_m: float, y_m: float) -> bool:
        """Inside the map and outside every inflated obstacle (always, without a grid)."""
        return self.grid is None or self.grid.is_free_xy(x_m, y_m)

    def between(self, points: Sequence[Point]) -> np.ndarray:
        """(n, n) symmetric matrix of lengths between points, zero diagonal."""
        n = len(points)
        costs = np.zeros((n, n))
        for i in range(n):
            for j in range(i + 1, n):
                costs[i, j] = costs[j, i] = self.length(points[i], points[j])
        return costs

    def from_to(self, sources: Sequence[Point], targets: Sequence[Point]) -> np.ndarray:
        """(len(sources), len(targets)) matrix of lengths."""
        return np.array([[self.length(s, t) for t in targets] for s in sources]).reshape(
            len(sources), len(targets)
        )
