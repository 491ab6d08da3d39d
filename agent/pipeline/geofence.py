"""Geofence stage (issue 13, item 4): is the vehicle outside its keep-in, and the way back.

The planning map already holds the fence (agent/planning/fence.py: keep-out zones as
obstacles, the keep-in's outside blocked), so a vehicle inside the keep-in never plans out of
it. One that finds its estimate outside (pushed, kidnapped, an estimate that jumped) holds: its
path is dropped, and it plans back on a map of the obstacles and keep-out zones only (the
keep-in's outside free, which the fenced map forbids) to the nearest point that is free on the
fenced map; there it goes on with its task. While outside it reports the condition
`geofence_breach` (degraded) to self-diagnosis, which raises it after its confirmation time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agent.health.escalation import Condition
from agent.pipeline.plan import path_clear
from agent.planning.astar import PlanStatus, WorldPath, plan_path
from agent.planning.fence import fenced_grid, nearest_free_cell
from agent.planning.grid import OccupancyGrid, scenario_grid
from messages.fence import GEOFENCE_BREACH, GeofenceSpec
from messages.scenario import MapSpec

RETRY_S = 1.0  # a way back not found is sought again this often (s, sim time)


@dataclass(frozen=True)
class FenceOutput:
    """outside: the estimate is outside the keep-in now. way_back: the path to follow back,
    planned this tick (None: none planned this tick). condition: for self-diagnosis."""

    outside: bool = False
    way_back: WorldPath | None = None
    condition: Condition | None = None


class FenceGuard:
    """The keep-in watch: whether the vehicle is on its way back, and when it last tried.

    fenced: the vehicle's planning map (with the fence); open_grid: the map of its obstacles
    and keep-out zones only, on which the way back is planned."""

    def __init__(self, fence: GeofenceSpec, open_grid: OccupancyGrid) -> None:
        self.fence, self.open_grid = fence, open_grid
        self.returning = False
        self.breaches = 0  # times the vehicle was found outside (each start of a way back)
        self._retry_at_s = -math.inf

    @classmethod
    def on(cls, world: MapSpec, fence: GeofenceSpec, inflation_m: float) -> FenceGuard:
        """The watch of a vehicle with this inflation (m) on this map: its way back is planned
        on the known obstacles and the keep-out zones, not the keep-in."""
        open_map = scenario_grid(world, inflation_m)
        keep_out = GeofenceSpec(keep_out=fence.keep_out)
        return cls(fence, fenced_grid(open_map, keep_out, inflation_m))

    def step(self, x_m: float, y_m: float, now_s: float, fenced: OccupancyGrid) -> FenceOutput:
        """Watch the estimate (m, world frame) at now_s (s); plan the way back on a breach."""
        if not self.fence.outside_keep_in(x_m, y_m):
            return FenceOutput()
        condition = Condition(
            GEOFENCE_BREACH, "degraded", f"outside the keep-in at ({x_m:.2f}, {y_m:.2f}) m"
        )
        if self.returning or now_s < self._retry_at_s:
            return FenceOutput(outside=True, condition=condition)
        self._retry_at_s = now_s + RETRY_S
        path = self.way_back((x_m, y_m), fenced)
        if path is not None:
            self.returning = True
            self.breaches += 1
        return FenceOutput(outside=True, way_back=path, condition=condition)

    def way_back(self, here_xy: tuple[float, float], fenced: OccupancyGrid) -> WorldPath | None:
        """A path from here to the nearest free cell of the fenced map, on the open map."""
        spec = fenced.spec
        here = spec.world_to_cell(*here_xy)
        reachable = ~fenced.inflated & ~self.open_grid.inflated
        cell = nearest_free_cell(reachable, here)
        if cell is None:
            return None
        path = plan_path(self.open_grid, here_xy, spec.cell_to_world(*cell))
        return path if path.status is PlanStatus.OK else None

    def is_clear(self, points_xy: np.ndarray) -> bool:
        """The tracker's map check on the way back: the open map."""
        return path_clear(self.open_grid, points_xy)

    def back(self) -> None:
        """The way back is done (arrived) or given up (a new command)."""
        self.returning = False

