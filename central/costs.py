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

    def is_free(self, x_m: float, y_m: float) -> bool:
        """Inside the map and outside every inflated obstacle (always, without a grid)."""
        if self.grid is None:
            return True
        row, col = self.grid.spec.world_to_cell(x_m, y_m)
        return self.grid.spec.in_bounds(row, col) and not bool(self.grid.inflated[row, col])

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
