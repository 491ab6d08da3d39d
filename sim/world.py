"""The world's geometry: obstacles (known and unknown), the range sensor and collisions."""

from __future__ import annotations

import math

import numpy as np

from messages.scenario import Box, MapSpec
from messages.validate import distance_to_box_m


class World:
    """Obstacles of a scenario's map, with the queries the sim needs each tick."""

    def __init__(self, spec: MapSpec) -> None:
        self.spec = spec
        self.boxes = spec.obstacles

    def range_hits(
        self, x_m: float, y_m: float, radius_m: float
    ) -> tuple[tuple[float, float], ...]:
        """Obstacle boundary points within radius_m, sampled every cell_m (no occlusion model)."""
        if radius_m <= 0:
            return ()
        hits: list[tuple[float, float]] = []
        step = self.spec.cell_m
        for box in self.boxes:
            if distance_to_box_m(x_m, y_m, box) > radius_m:
                continue
            for px, py in _boundary_points(box, step):
                if math.hypot(px - x_m, py - y_m) <= radius_m:
                    hits.append((round(px, 4), round(py, 4)))
        return tuple(hits)

    def in_collision(self, x_m: float, y_m: float, body_radius_m: float) -> bool:
        """True when a round body of body_radius_m overlaps an obstacle or leaves the map."""
        if not (body_radius_m <= x_m <= self.spec.width_m - body_radius_m):
            return True
        if not (body_radius_m <= y_m <= self.spec.height_m - body_radius_m):
            return True
        return any(distance_to_box_m(x_m, y_m, box) < body_radius_m for box in self.boxes)

    def in_collision_3d(
        self, x_m: float, y_m: float, bottom_m: float, body_radius_m: float
    ) -> bool:
        """A flying body (a vertical cylinder of body_radius_m whose bottom is at bottom_m, m)
        leaves the map's rectangle, or overlaps a box whose top is above its bottom (a wall,
        height None, always)."""
        spec = self.spec
        if not (body_radius_m <= x_m <= spec.width_m - body_radius_m):
            return True
        if not (body_radius_m <= y_m <= spec.height_m - body_radius_m):
            return True
        return any(
            box.top_m > bottom_m and distance_to_box_m(x_m, y_m, box) < body_radius_m
            for box in self.boxes
        )


def _boundary_points(box: Box, step_m: float) -> list[tuple[float, float]]:
    """Points on the box's surface every step_m, 1 mm inside it: a range return lies on the
    obstacle, so the cell that contains it is the obstacle's, not its free neighbour's."""
    inset = 1e-3
    xmin, xmax = box.xmin_m + inset, box.xmax_m - inset
    ymin, ymax = box.ymin_m + inset, box.ymax_m - inset
    xs = np.clip(np.arange(box.xmin_m, box.xmax_m + step_m / 2, step_m), xmin, xmax)
    ys = np.clip(np.arange(box.ymin_m, box.ymax_m + step_m / 2, step_m), ymin, ymax)
    points = [(float(x), ymin) for x in xs] + [(float(x), ymax) for x in xs]
    points += [(xmin, float(y)) for y in ys[1:-1]] + [(xmax, float(y)) for y in ys[1:-1]]
    return points
