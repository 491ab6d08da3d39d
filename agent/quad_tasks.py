"""A quadrotor's surveillance tasks (issue 12): patrolling a zone and following a free agent.

Patrol: the zone's coverage loop (agent/patrol.py, on the 2D map of the buildings' footprints,
inflated by the body and its margin) flown at the cruise altitude, piece after piece, lap
after lap. Its lanes are spaced for the downward cone's footprint at that altitude:
r = cruise altitude x tan(half angle) (sim/targets/detection.py DownwardSensor). The way onto
the loop is a leg of the 3D planner, so a vehicle on the ground climbs first.

Following: the trailing law of eq. 3 turned into a horizontal velocity setpoint along the
vehicle -> target axis (the issue's "for a quadrotor: into the velocity setpoint"): speed =
V_free + k_Hd (D - d_trail) with D and V_free horizontal, V_free the target's velocity along
the axis, as on the ground (agent/pipeline/follow.py); the heading law (eq. 4) is the yaw,
which turns toward travel as on any leg. The trailing distance is at most half the footprint
radius, so that the target stays in the downward cone (at the default 2 m and 30 degrees the
footprint is 1.15 m across in radius: d_trail 1 m would keep the target at its edge). The
height is held at the cruise altitude by a proportional climb rate. The speed is limited to
the flight's max_speed_mps, and nothing horizontal is commanded below CLIMB_FIRST of the
cruise altitude (a vehicle that takes off to follow climbs first, clear of the buildings).
Frames: world ENU, m, m/s.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from agent.config import FlightConfig
from agent.patrol import PatrolLoop, plan_patrol, zone_mask
from agent.pipeline.follow import KEEP_IN_MARGIN_M, KEEP_IN_S, TargetEstimate, TargetEstimator
from agent.planning.astar import PlanStatus
from agent.planning.flight_plan import FlightPlanner
from agent.planning.grid import OccupancyGrid, scenario_grid
from messages.command import Patrol
from messages.scenario import Scenario
from messages.scenario_free import DownwardDetectionSpec

CLIMB_FIRST = 0.8  # of the cruise altitude: below it a follower only climbs
CLIMB_GAIN_PER_S = 1.0  # climb rate per metre of height error (1/s)


def footprint_radius_m(altitude_m: float, detection: DownwardDetectionSpec) -> float:
    """The downward cone's radius on the ground from altitude_m (m)."""
    return altitude_m * math.tan(math.radians(detection.half_angle_deg))


def lifted(points_xy: np.ndarray, z_m: float) -> np.ndarray:
    """A 2D polyline (N, 2) at height z_m: (N, 3)."""
    points = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    return np.column_stack([points, np.full(len(points), z_m)])


@dataclass(frozen=True)
class TrailParams:
    """d_trail_m: the horizontal trailing distance (m); k_hd_per_s: eq. 3's gain (1/s);
    max_speed_mps, max_climb_mps: the flight's limits; cruise_m: the height to hold (m)."""

    d_trail_m: float
    k_hd_per_s: float
    max_speed_mps: float
    max_climb_mps: float
    cruise_m: float


def trail_params(
    d_trail_m: float,
    k_hd_per_s: float,
    max_speed_mps: float,
    max_climb_mps: float,
    cruise_m: float,
    detection: DownwardDetectionSpec,
) -> TrailParams:
    """The follower's parameters; the trailing distance kept inside the cone's footprint."""
    d_trail = min(d_trail_m, 0.5 * footprint_radius_m(cruise_m, detection))
    return TrailParams(d_trail, k_hd_per_s, max_speed_mps, max_climb_mps, cruise_m)


def trail_velocity_mps(
    here_m: np.ndarray, target: TargetEstimate, params: TrailParams
) -> np.ndarray:
    """The velocity setpoint (3,) that trails the target from here (see the docstring)."""
    climb = float(np.clip(CLIMB_GAIN_PER_S * (params.cruise_m - here_m[2]), -1.0, 1.0))
    velocity = np.array([0.0, 0.0, climb * params.max_climb_mps])
    if here_m[2] < CLIMB_FIRST * params.cruise_m:
        return velocity
    dx, dy = target.x_m - float(here_m[0]), target.y_m - float(here_m[1])
    distance = math.hypot(dx, dy)
    if distance < 1e-9:
        velocity[:2] = (target.vx_mps, target.vy_mps)
    else:
        ux, uy = dx / distance, dy / distance
        v_free = target.vx_mps * ux + target.vy_mps * uy
        speed = v_free + params.k_hd_per_s * (distance - params.d_trail_m)
        velocity[:2] = (speed * ux, speed * uy)
    horizontal = math.hypot(velocity[0], velocity[1])
    if horizontal > params.max_speed_mps:
        velocity[:2] *= params.max_speed_mps / horizontal
    return velocity


class QuadSurveillance:
    """A quadrotor's surveillance state: the followed target's filter (agent/pipeline/follow.py
    TargetEstimator, with its keep-in test), the trailing law's parameters, and the patrol's
    loop on the buildings' footprints (the grid built on the first Patrol) with the piece
    flown (-1: the climb onto the loop)."""

    def __init__(self, scenario: Scenario, flight: FlightConfig, body_radius_m: float) -> None:
        self.scenario, self.cruise_m = scenario, flight.cruise_altitude_m
        self.clearance_m = body_radius_m + flight.inflation_margin_m
        self.target = TargetEstimator(scenario.follow)
        self.trail = trail_params(
            scenario.follow.d_trail_m,
            scenario.follow.k_hd_per_s,
            flight.max_speed_mps,
            flight.max_climb_mps,
            flight.cruise_altitude_m,
            scenario.detection.quadrotor,
        )
        self._grid: OccupancyGrid | None = None
        self.loop: PatrolLoop | None = None
        self.piece = -1

    # -- patrol ----------------------------------------------------------------------------
    def plan(self, command: Patrol, here_m: tuple[float, float, float]) -> bool:
        """Plan the Patrol's loop from here; False when the zone has none."""
        if self._grid is None:
            self._grid = scenario_grid(self.scenario.map, self.clearance_m)
        zone = zone_mask(command, self._grid.spec)
        radius_m = footprint_radius_m(self.cruise_m, self.scenario.detection.quadrotor)
        self.loop = plan_patrol(self._grid, zone, radius_m, (here_m[0], here_m[1]))
        self.piece = -1
        return self.loop is not None

    def points(
        self, piece: int, here_m: tuple[float, float, float], planner: FlightPlanner
    ) -> np.ndarray:
        """The 3D path of piece k (agent/patrol.py PatrolLoop.piece) at the cruise altitude;
        -1: the 3D planner's leg from here to the loop's first point (a straight line if it
        finds none)."""
        assert self.loop is not None
        self.piece = piece
        if piece >= 0:
            return lifted(self.loop.piece(piece), self.cruise_m)
        start = self.loop.piece(0)[0]
        goal = (float(start[0]), float(start[1]), self.cruise_m)
        leg = planner.leg(here_m, goal)
        if leg.status is PlanStatus.OK and len(leg.points_xyz) >= 2:
            return np.asarray(leg.points_xyz, dtype=float)
        return np.array([here_m, goal], dtype=float)

    # -- following -------------------------------------------------------------------------
    def feed(
        self, here_m: np.ndarray, now_s: float, is_free: Callable[[np.ndarray], bool]
    ) -> np.ndarray | None:
        """The trailing velocity setpoint (3,), m/s; its horizontal part cut to 0 when it
        would take the vehicle into a building (is_free: the 3D map's test) or out of its
        keep-in zone within KEEP_IN_S plus KEEP_IN_MARGIN_M, as on the ground. None with no
        fresh estimate of the target (the vehicle then hovers)."""
        target = self.target.current(now_s)
        if target is None:
            return None
        feed = trail_velocity_mps(here_m, target, self.trail)
        speed = math.hypot(feed[0], feed[1])
        ahead = here_m + feed * KEEP_IN_S
        if speed > 0.0:
            ahead[:2] += feed[:2] / speed * KEEP_IN_MARGIN_M
        inside = self.target.inside
        leaves = inside is not None and inside(here_m[0], here_m[1])
        if not is_free(ahead) or (leaves and inside is not None and not inside(ahead[0], ahead[1])):
            feed[:2] = 0.0  # stop at the building or the zone's edge, keep the height
        return feed
