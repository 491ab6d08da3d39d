"""The agent's patrol of its surveillance zone (Patrol command, paper II.C.4).

On a Patrol the agent rebuilds its zone from the command's run lengths on its own map's grid,
plans the zone's coverage loop (agent/guidance/coverage.py) on its own planning map, and
follows first a lead-in from where it stands to the loop's nearest vertex, then the loop from
there, piece by piece (split where it turns back), lap after lap, until another command
replaces it.

The coverage loop assumes a sensor that sees a disc of radius r around the vehicle. A ground
robot's detection sensor sees a sector ahead, range R deep and of half-angle a: driving
along a straight lane it sees every point at a lateral offset h <= R sin a (at the moment
the point is at the sector's edge, h / sin a <= R ahead), so r = R sin(min(a, 90 deg)).
Boxes block its line of sight and the disc model does not know it: the loop's lanes are
spaced for r, and the repair of coverage.py only checks distances.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from agent.guidance.coverage import CoveragePath, coverage_path
from agent.planning.astar import PlanStatus, plan_path
from agent.planning.grid import GridSpec, OccupancyGrid
from messages.command import KeepIn, Patrol
from messages.scenario_free import GroundDetectionSpec
from messages.zone import zone_cells


def zone_problem(command: Patrol | KeepIn, spec: GridSpec) -> str | None:
    """Why this Patrol's zone (or a Follow's keep-in) cannot be rebuilt on this grid (None:
    it can)."""
    if (command.rows, command.cols) != (spec.rows, spec.cols):
        return f"zone grid {command.rows}x{command.cols}, the map's is {spec.rows}x{spec.cols}"
    if not math.isclose(command.cell_m, spec.cell_m, rel_tol=1e-9):
        return f"zone cell {command.cell_m:g} m, the map's is {spec.cell_m:g} m"
    if sum(command.zone_runs) != spec.rows * spec.cols:
        return f"zone runs cover {sum(command.zone_runs)} cells, not {spec.rows * spec.cols}"
    return None


def zone_mask(command: Patrol | KeepIn, spec: GridSpec) -> np.ndarray:
    """The zone of a Patrol (or a keep-in), bool (rows, cols); ValueError if it does not fit
    the grid."""
    problem = zone_problem(command, spec)
    if problem is not None:
        raise ValueError(problem)
    cells = zone_cells(command.zone_runs, spec.rows * spec.cols)
    return np.array(cells, dtype=bool).reshape(spec.rows, spec.cols)


def keep_in_test(
    keep_in: KeepIn | None, spec: GridSpec
) -> Callable[[float, float], bool] | None:
    """Reaction mode (b): is a world point (m) in a Follow's keep-in zone (None: no zone)?"""
    if keep_in is None:
        return None
    zone = zone_mask(keep_in, spec)

    def inside(x_m: float, y_m: float) -> bool:
        row, col = spec.world_to_cell(x_m, y_m)
        return spec.in_bounds(row, col) and bool(zone[row, col])

    return inside


def patrol_radius_m(detection: GroundDetectionSpec) -> float:
    """The coverage radius of a forward sector (see the module's docstring), m."""
    half_angle_rad = min(math.radians(detection.fov_deg) / 2.0, math.pi / 2.0)
    return detection.range_m * math.sin(half_angle_rad)


# A turn sharper than this (cos of the angle between the two legs) splits the loop: pure pursuit
# projects itself onto the leg it came by at a reversal and its carrot stalls there (seen at
# the map's corners, a robot spinning on the spot for 10 s), so each piece ends at a reversal
# and the next begins there, as a GoTo's leg begins: turn on the spot, then drive.
REVERSAL_COS = -0.9  # about 154 degrees
# A reversal whose shorter arm is at most this (m) is cut off instead: a piece that short is
# crawled (the pursuit slows within slow_radius_m, 0.4 m, of a path's end), and its tip is
# seen anyway by a sector 2 m deep; the lanes' radius shrinks by at most this at that tip.
SPIKE_M = 0.3
_SAME_M = 1e-3  # consecutive vertices closer than this are one


@dataclass(frozen=True)
class PatrolLoop:
    """coverage: the zone's loop; first: the pieces from where the unit stood, through the
    loop's nearest vertex, round one lap; pieces: one lap from that vertex, split at its
    reversals (closed: the last piece ends where the first begins). The unit follows first,
    then pieces in turn, forever."""

    coverage: CoveragePath
    first: tuple[np.ndarray, ...]
    pieces: tuple[np.ndarray, ...]

    def piece(self, k: int) -> np.ndarray:
        """The k-th path to follow (k >= 0)."""
        if k < len(self.first):
            return self.first[k]
        return self.pieces[(k - len(self.first)) % len(self.pieces)]

    @property
    def lead_m(self) -> float:
        """The length of first less one lap (m): the way onto the loop."""
        return _length_m(self.first) - _length_m(self.pieces)


def _length_m(pieces: tuple[np.ndarray, ...]) -> float:
    return sum(float(np.sum(np.hypot(*np.diff(p, axis=0).T))) for p in pieces)


def _reverses(points: np.ndarray, i: int) -> bool:
    a, b = points[i] - points[i - 1], points[i + 1] - points[i]
    return float(a @ b) < REVERSAL_COS * float(np.hypot(*a) * np.hypot(*b))


def cut_spikes(path_xy: np.ndarray) -> np.ndarray:
    """The polyline without its short reversals: a vertex where it turns back with an arm of
    at most SPIKE_M is dropped, until none is left (the ends are kept)."""
    steps = np.hypot(*np.diff(path_xy, axis=0).T)
    points = list(path_xy[np.concatenate([[True], steps > _SAME_M])])
    i = 1
    while i < len(points) - 1:
        arm_m = min(math.dist(points[i - 1], points[i]), math.dist(points[i], points[i + 1]))
        if arm_m <= SPIKE_M and _reverses(np.array(points), i):
            del points[i]
            i = max(1, i - 1)
        else:
            i += 1
    return np.array(points)


def split_at_reversals(path_xy: np.ndarray) -> tuple[np.ndarray, ...]:
    """The polyline cut at every vertex where it turns back (cos < REVERSAL_COS)."""
    steps = np.hypot(*np.diff(path_xy, axis=0).T)
    points = path_xy[np.concatenate([[True], steps > _SAME_M])]
    cuts = [0]
    for i in range(1, len(points) - 1):
        if _reverses(points, i):
            cuts.append(i)
    cuts.append(len(points) - 1)
    return tuple(points[i : j + 1] for i, j in zip(cuts[:-1], cuts[1:], strict=True) if j > i)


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
    first = split_at_reversals(cut_spikes(np.vstack([lead_xy, lap[1:]])))
    return PatrolLoop(coverage, first, split_at_reversals(cut_spikes(lap)))
