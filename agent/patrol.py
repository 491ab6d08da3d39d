"""The agent's patrol of its surveillance zone (Patrol command, paper II.C.4).

On a Patrol the agent rebuilds its zone from the command's run lengths on its own map's grid,
plans the zone's coverage loop (agent/guidance/coverage.py) on its own planning map, and
follows first a lead-in from where it stands to the loop's nearest vertex and one lap from
there, then the same lap again each time it comes round, until another command replaces it.

The coverage loop assumes a sensor that sees a disc of radius r around the vehicle. A ground
robot's detection sensor sees a sector ahead, range R deep and of half-angle a: driving
along a straight lane it sees every point at a lateral offset h <= R sin a (at the moment
the point is at the sector's edge, h / sin a <= R ahead), so r = R sin(min(a, 90 deg)).
Boxes block its line of sight and the disc model does not know it: the loop's lanes are
spaced for r, and the repair of coverage.py only checks distances.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agent.guidance.coverage import CoveragePath, coverage_path
from agent.planning.astar import PlanStatus, plan_path
from agent.planning.grid import GridSpec, OccupancyGrid
from messages.command import Patrol
from messages.scenario_free import GroundDetectionSpec
from messages.zone import zone_cells


def zone_problem(command: Patrol, spec: GridSpec) -> str | None:
    """Why this Patrol's zone cannot be rebuilt on this grid (None: it can)."""
    if (command.rows, command.cols) != (spec.rows, spec.cols):
        return f"zone grid {command.rows}x{command.cols}, the map's is {spec.rows}x{spec.cols}"
    if not math.isclose(command.cell_m, spec.cell_m, rel_tol=1e-9):
        return f"zone cell {command.cell_m:g} m, the map's is {spec.cell_m:g} m"
    if sum(command.zone_runs) != spec.rows * spec.cols:
        return f"zone runs cover {sum(command.zone_runs)} cells, not {spec.rows * spec.cols}"
    return None


def zone_mask(command: Patrol, spec: GridSpec) -> np.ndarray:
    """The zone of a Patrol, bool (rows, cols); ValueError if it does not fit the grid."""
    problem = zone_problem(command, spec)
    if problem is not None:
        raise ValueError(problem)
    cells = zone_cells(command.zone_runs, spec.rows * spec.cols)
    return np.array(cells, dtype=bool).reshape(spec.rows, spec.cols)


def patrol_radius_m(detection: GroundDetectionSpec) -> float:
    """The coverage radius of a forward sector (see the module's docstring), m."""
    half_angle_rad = min(math.radians(detection.fov_deg) / 2.0, math.pi / 2.0)
    return detection.range_m * math.sin(half_angle_rad)


@dataclass(frozen=True)
class PatrolLoop:
    """coverage: the zone's loop; lap_xy: one lap (closed polyline) from the vertex where
    the unit joined it; first_xy: the lead-in from where it stood, then that lap."""

    coverage: CoveragePath
    lap_xy: np.ndarray
    first_xy: np.ndarray


def plan_patrol(
    grid: OccupancyGrid, zone: np.ndarray, radius_m: float, here_xy: tuple[float, float]
) -> PatrolLoop | None:
    """The patrol of zone from here_xy (world m); None when the zone has no loop."""
    coverage = coverage_path(grid, zone, radius_m)
    loop = coverage.path_xy
    if loop.shape[0] < 2 or coverage.length_m <= 0.0:
        return None
    k = int(np.argmin(np.hypot(*(loop - np.asarray(here_xy)).T)))
    lap = np.vstack([loop[k:-1], loop[: k + 1]])
    lead = plan_path(grid, here_xy, (float(lap[0][0]), float(lap[0][1])))
    lead_xy = lead.points_xy if lead.status is PlanStatus.OK else np.array([here_xy, lap[0]])
    return PatrolLoop(coverage, lap, np.vstack([lead_xy, lap[1:]]))
