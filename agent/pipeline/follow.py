"""Follow stage (issue 12, paper II.C.3): in mode "following" it stands where the track stage's
carrot would come from, and hands avoidance (DRCA) a command like the tracker's.

The vehicle estimates its target itself: a constant-velocity Kalman filter (filterpy, the
same as central's, agent/estimation/cv_filter.py) on the camera's fixes of that id (object_kind
"free_agent") and on its own detection sensor's sightings of it. Each tick:

1. the filter predicted to now gives the target's position and velocity; V_free of eq. 3 is
   taken as the velocity's component along the vehicle -> target axis (signed), not its
   magnitude: then the vehicle, once aligned, has dD/dt = -k_Hd (D - d_trail) whatever way the
   target goes. With the magnitude, a target crossing the axis or turning back toward the
   vehicle (a random arc does) makes eq. 3 drive on at |V_free| while D shrinks: in the
   follow run it drove into the target (D down to 0.01 m); for a target driving straight away
   the two are equal;
2. eq. 3-4 (agent/guidance/follow.py): K_Hd from D - d_trail, K_Hphi from the bearing error;
3. eq. 5-7 (agent/guidance/potential_field.py): K_obst from the known boxes, the map's edges
   (four boxes just outside it) and the other vehicles (their Intents' positions);
4. eq. 8: wheel speeds (m/s, the turn first under the wheel limit), turned into the body
   speed v = (V_L + V_R) / 2 and turn rate omega = (V_R - V_L) / axle;
5. a carrot where that arc leads in carrot_s seconds, so that DRCA, when a neighbour is in
   conflict, has a point to move (agent/pipeline/avoid.py; it passes an unchanged command
   through untouched).

In reaction mode (b) the Follow names a keep-in zone: a command whose speed would take the
vehicle's front (or back, reversing) out of the zone within KEEP_IN_S, plus KEEP_IN_MARGIN_M,
is cut to turning on the spot: the follower stops at its zone's edge, facing the target, and
central hands the target to the next zone's owner. A vehicle already outside its zone is not
held (it could not come back).

After coast_s without any fix of its target the stage gives no command (stand still): a
prediction that old is no place to drive to. Frames: world x/y (m), yaw CCW from +x (rad).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import KalmanFilter

from agent.estimation import cv_filter
from agent.estimation.cv_filter import FilterState
from agent.guidance.follow import FollowParams, follow_terms
from agent.guidance.potential_field import FieldParams, k_obst_mps, wheel_speeds_mps
from agent.guidance.pure_pursuit import GuidanceOutput
from agent.pipeline import NS
from messages.scenario import MapSpec
from messages.scenario_follow import FollowSpec
from messages.sightings import TargetSighting
from messages.sim import CameraFrame

CARROT_S = 1.0  # s: how far along the commanded arc the carrot for DRCA is put
MIN_CARROT_M = 0.05  # m: a carrot this far ahead when the law asks for no speed
EDGE_M = 1.0  # m: thickness of the boxes that stand for the map's edges
INIT_SPEED_STD_MPS = 1.0  # prior velocity std of a fresh filter (a ground target's speed)
# Keep-in: the look-ahead (s) at the commanded speed, as the carrot's; and a margin (m) for the
# body (0.09 m by default) and the wheel loops' lag in stopping (at 0.45 m/s wheels and the
# default 1.5 m/s^2 of the wheel PI's reach, a stop takes about 0.07 m).
KEEP_IN_S = 1.0
KEEP_IN_MARGIN_M = 0.2


def follow_params(spec: FollowSpec) -> tuple[FollowParams, FieldParams]:
    """The scenario's [follow] as the guidance laws' parameters."""
    follow = FollowParams(
        d_trail_m=spec.d_trail_m,
        k_hd_per_s=spec.k_hd_per_s,
        k_hphi_mps_per_rad=spec.k_hphi_mps_per_rad,
        allow_reverse=spec.allow_reverse,
    )
    field = FieldParams(
        d0_m=spec.d0_m,
        gamma=spec.gamma,
        beta=spec.beta,
        k_obst=spec.k_obst,
        min_distance_m=spec.min_distance_m,
        min_alpha_rad=spec.min_alpha_rad,
    )
    return follow, field


def field_boxes(world: MapSpec) -> np.ndarray:
    """(N, 4) boxes (xmin, ymin, xmax, ymax) the field repels from: the known obstacles and
    four slabs just outside the map's edges."""
    w, h, e = world.width_m, world.height_m, EDGE_M
    edges = [
        (-e, -e, 0.0, h + e),
        (w, -e, w + e, h + e),
        (-e, -e, w + e, 0.0),
        (-e, h, w + e, h + e),
    ]
    boxes = [(b.xmin_m, b.ymin_m, b.xmax_m, b.ymax_m) for b in world.obstacles if b.known]
    return np.array(boxes + edges, dtype=float).reshape(-1, 4)


@dataclass(frozen=True)
class FollowInput:
    """pose: estimated (x_m, y_m, yaw_rad). now_s: the reading's time (s).
    others_xy: the other vehicles' positions (m) that the field repels from."""

    pose: tuple[float, float, float]
    now_s: float
    others_xy: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class TargetEstimate:
    """The filter's target at stamp_s: position (m), velocity (m/s), age of its last fix (s)."""

    stamp_s: float
    x_m: float
    y_m: float
    vx_mps: float
    vy_mps: float
    age_s: float


class TargetEstimator:
    """The followed target's filter (None: no target): its fixes in, its estimate out. The
    ground robot's Following and the quadrotor's follower (agent/quad_tasks.py) share it."""

    def __init__(self, spec: FollowSpec) -> None:
        self.spec = spec
        self.target_id: str | None = None
        self.state: FilterState | None = None
        self.last_fix_s = -math.inf
        self.fixes = 0
        self._kf: KalmanFilter = cv_filter.make_filter()
        # reaction mode (b): is a world point (m) inside the follower's zone (None: no zone)
        self.inside: Callable[[float, float], bool] | None = None

    def start(self, target_id: str) -> None:
        """Follow target_id; a new target forgets the old one's filter."""
        if target_id != self.target_id:
            self.target_id, self.state, self.last_fix_s, self.fixes = target_id, None, -math.inf, 0

    def stop(self) -> None:
        self.target_id, self.state, self.last_fix_s = None, None, -math.inf
        self.inside = None

    def add_frame(self, frame: CameraFrame) -> None:
        """The camera's fixes of the target (it shows a free agent once someone saw it), with
        the noise the frame states."""
        stamp_s = frame.capture_ns / NS
        for fix in frame.fixes:
            if fix.object_kind == "free_agent" and fix.object_id == self.target_id:
                self._update(fix.x_m, fix.y_m, stamp_s, frame.position_std_m)

    def add_sightings(self, sightings: Iterable[TargetSighting]) -> None:
        """This vehicle's own sightings of the target (anonymous ones are not used)."""
        for s in sightings:
            if s.target_id and s.target_id == self.target_id:
                self._update(s.x_m, s.y_m, s.stamp_ns / NS, s.noise_std_m)

    def _update(self, x_m: float, y_m: float, stamp_s: float, noise_std_m: float) -> None:
        noise = max(noise_std_m, 1e-3)  # a perfect fix would make S singular
        if self.state is None:
            self.state = cv_filter.initial_state(x_m, y_m, stamp_s, noise, INIT_SPEED_STD_MPS)
        else:  # a fix older than the estimate is taken as of now (dt 0): at most a tick old
            q = self.spec.accel_psd_m2ps3
            self.state, _ = cv_filter.update(
                self._kf, self.state, (x_m, y_m), noise, max(stamp_s, self.state.stamp_s), q
            )
        self.last_fix_s = max(self.last_fix_s, stamp_s)
        self.fixes += 1

    def estimate(self, now_s: float) -> TargetEstimate | None:
        """The target predicted to now_s; None before any fix."""
        if self.state is None:
            return None
        s = cv_filter.predict(self.state, max(now_s, self.state.stamp_s), self.spec.accel_psd_m2ps3)
        x = s.x
        return TargetEstimate(
            s.stamp_s, float(x[0]), float(x[2]), float(x[1]), float(x[3]), now_s - self.last_fix_s
        )

    def current(self, now_s: float) -> TargetEstimate | None:
        """The estimate, unless there is none or its newest fix is older than coast_s."""
        target = self.estimate(now_s)
        return None if target is None or target.age_s > self.spec.coast_s else target


class Following(TargetEstimator):
    """The ground robot's stage: the target's filter, the trailing law's parameters."""

    def __init__(
        self,
        spec: FollowSpec,
        world: MapSpec,
        axle_length_m: float,
        max_wheel_mps: float,
    ) -> None:
        super().__init__(spec)
        self.params, self.field = follow_params(spec)
        self.boxes = field_boxes(world)
        self.axle_length_m, self.max_wheel_mps = axle_length_m, max_wheel_mps

    def step(self, inp: FollowInput) -> GuidanceOutput | None:
        """The command toward the trailing point (None: stand still: no target, or lost)."""
        target = self.current(inp.now_s)
        if target is None:
            return None
        x, y, yaw = inp.pose
        dx, dy = target.x_m - x, target.y_m - y
        distance = math.hypot(dx, dy)
        v_free = (target.vx_mps * dx + target.vy_mps * dy) / distance if distance > 0 else 0.0
        terms = follow_terms(inp.pose, (target.x_m, target.y_m), v_free, self.params)
        k_obst = k_obst_mps(inp.pose, self.boxes, inp.others_xy, self.field)
        left, right = wheel_speeds_mps(terms.k_hd_mps, terms.k_hphi_mps, k_obst, self.max_wheel_mps)
        speed_mps = 0.5 * (left + right)
        turn_rate_radps = (right - left) / self.axle_length_m
        if self._leaves_zone(inp.pose, speed_mps):
            speed_mps = 0.0
        ahead_m = speed_mps * CARROT_S if abs(speed_mps) * CARROT_S > MIN_CARROT_M else MIN_CARROT_M
        heading = yaw + turn_rate_radps * CARROT_S
        carrot = (x + ahead_m * math.cos(heading), y + ahead_m * math.sin(heading))
        return GuidanceOutput(
            speed_mps=speed_mps,
            turn_rate_radps=turn_rate_radps,
            carrot_xy=carrot,
            cross_track_m=0.0,
            remaining_m=terms.distance_m,
            arrived=False,
        )

    def _leaves_zone(self, pose: tuple[float, float, float], speed_mps: float) -> bool:
        """Would this speed take the vehicle out of its keep-in zone (see the docstring)?"""
        inside = self.inside
        if inside is None or speed_mps == 0.0 or not inside(pose[0], pose[1]):
            return False
        reach_m = math.copysign(abs(speed_mps) * KEEP_IN_S + KEEP_IN_MARGIN_M, speed_mps)
        x_m, y_m, yaw_rad = pose
        return not inside(x_m + reach_m * math.cos(yaw_rad), y_m + reach_m * math.sin(yaw_rad))
