"""Avoid stage: collision avoidance between vehicles moves the tracker's carrot before
control (paper IV.B: DRCA applied to the carrot, which has no dynamics, not to the vehicle).

The neighbours come from their Intent messages (agent/neighbours.py). When DRCA changes
nothing, the tracker's command passes through untouched; when it moves the carrot or slows
down, the vehicle steers on the pure-pursuit arc through the moved carrot
(agent/guidance/steer.py). A vehicle standing still (no command) does not dodge: the others
see it parked and give way in full.

Below DRCA, a last-resort brake for a vehicle that cannot move sideways (differential drive):
DRCA plans with velocities the vehicle reaches only after turning, so its forward speed is
capped so that, within brake_lookahead_s, it closes on no neighbour to less than the bodies'
sum plus brake_margin_m. Each neighbour is taken at the nearer of its stamped and its
extrapolated position (a neighbour that stopped is not assumed gone). Turning in place moves
no centre, so a braked vehicle can still turn away and DRCA's carrot leads it out.

Frames: world frame x/y in metres, yaw in radians CCW from +x; velocities in m/s.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from agent.avoidance import Avoider, Neighbour, OwnVehicle
from agent.guidance.pure_pursuit import GuidanceOutput, PursuitParams
from agent.guidance.steer import steer_to, turn_toward
from messages.vehicle import Intent

NS = 1_000_000_000
MIN_HORIZON_S = 0.5  # the shortest look-ahead for conflicts, s (one safety horizon)
# How long DRCA's manoeuvre goes on once its conflict test clears, for a vehicle whose tracker
# turns in place (speed 0): that test depends on the vehicle's own velocity, which the
# manoeuvre's first forward step changes, so without a hold the two alternated every 2-3
# ticks (0.1-0.15 s): wheel setpoints jumping between 0 and full speed, the motors saturated,
# and a healthy robot's wheel residual read as a fault (return_to_base). 0.3 s is longer than
# that cycle; the brake below still guards every tick of it.
TURN_HOLD_S = 0.3


@dataclass(frozen=True)
class AvoidInput:
    """pose: estimated (x_m, y_m, yaw_rad). velocity_xy_mps: estimated world-frame velocity,
    speed * (cos yaw, sin yaw). command: the track stage's output (None: stand still).
    neighbours: the other vehicles within range. now_s: the time, s."""

    pose: tuple[float, float, float]
    velocity_xy_mps: tuple[float, float]
    command: GuidanceOutput | None
    neighbours: tuple[Neighbour, ...]
    now_s: float


@dataclass(frozen=True)
class AvoidOutput:
    """command: what control is to drive (None: stand still). active: avoidance changed it.
    conflicts: the neighbours in conflict now. stuck: no progress toward the carrot for the
    avoider's stuck_after_s."""

    command: GuidanceOutput | None
    active: bool = False
    conflicts: tuple[int, ...] = ()
    stuck: bool = False


def brake_speed_mps(
    position_xy: tuple[float, float],
    yaw_rad: float,
    speed_mps: float,
    body_radius_m: float,
    neighbours: tuple[Neighbour, ...],
    now_s: float,
    margin_m: float,
    lookahead_s: float,
) -> float:
    """The forward speed (<= speed_mps) with which driving straight on for lookahead_s enters
    no neighbour's guard circle (radius: the bodies' sum plus margin_m).

    For a neighbour at distance d and bearing theta off the heading, the straight line passes
    it at the miss distance d sin(theta); when that is under the guard radius G, the line
    enters the circle after s = d cos(theta) - sqrt(G^2 - miss^2) metres, so the speed is
    capped at s / lookahead_s (0 when already inside and closing). Moving away or past
    (cos(theta) <= 0, or miss >= G) is never capped.
    """
    if speed_mps <= 0.0 or not neighbours:
        return speed_mps
    here = np.array(position_xy)
    heading = np.array([np.cos(yaw_rad), np.sin(yaw_rad)])
    allowed = speed_mps
    for other in neighbours:
        stamped = np.asarray(other.position_m[:2], float)
        age_s = max(0.0, now_s - other.stamp_s)
        ahead = stamped + np.asarray(other.velocity_mps[:2], float) * age_s
        guard_m = body_radius_m + other.body_radius_m + margin_m
        for point in (stamped, ahead):
            offset = point - here
            along_m = float(heading @ offset)
            if along_m <= 0.0:
                continue  # behind or beside: driving on does not close in
            miss_sq = max(0.0, float(offset @ offset) - along_m * along_m)
            if miss_sq >= guard_m * guard_m:
                continue  # the line passes outside its guard circle
            free_m = along_m - float(np.sqrt(guard_m * guard_m - miss_sq))
            allowed = min(allowed, max(0.0, free_m) / lookahead_s)
    return allowed


def neighbour_from(intent: Intent, horizon_s: float, dims: int = 2) -> Neighbour:
    """A neighbour for the avoider, from its Intent: in the x-y plane (dims 2, ground
    vehicles) or in 3D (dims 3, the quadrotor's avoider; ground robots at z = 0).

    A neighbour that will stop at its goal within horizon_s is given the mean velocity that
    brings it there at the horizon's end, not its velocity extrapolated past its goal: two
    vehicles stopping on neighbouring points (rendezvous slots) are not in conflict.
    """
    velocity = np.array(intent.velocity_mps[:dims], dtype=float)
    speed = float(np.linalg.norm(velocity))
    if speed > 1e-6 and horizon_s > 0:
        velocity *= min(1.0, intent.remaining_m / (speed * horizon_s))
    return Neighbour(
        vehicle_id=intent.vehicle_id,
        position_m=np.array(intent.position_m[:dims], dtype=float),
        velocity_mps=velocity,
        stamp_s=intent.header.stamp_ns / NS,
        priority=intent.priority,
        body_radius_m=intent.body_radius_m,
        carrot_m=np.array(intent.carrot_m[:dims], dtype=float),
        stuck=intent.stuck,
        parked=intent.parked,
    )


class Avoidance:
    """The stage's state: this vehicle's avoider and what it is."""

    def __init__(
        self,
        avoider: Avoider,
        pursuit: PursuitParams,
        vehicle_id: int,
        priority: int,
        body_radius_m: float,
        is_free_xy: Callable[[float, float], bool],
        brake: tuple[float, float] = (0.03, 0.3),
    ) -> None:
        self.avoider, self.pursuit = avoider, pursuit
        self.vehicle_id, self.priority, self.body_radius_m = vehicle_id, priority, body_radius_m
        self.is_free_xy = is_free_xy
        self.brake_margin_m, self.brake_lookahead_s = brake
        self.turning_speed_mps = pursuit.max_speed_mps
        self.base_params = avoider.params
        self.last = AvoidOutput(command=None)
        # (until s, carrot, speed) of DRCA's last manoeuvre, kept TURN_HOLD_S for a tracker
        # that turns in place
        self._held: tuple[float, tuple[float, float], float] | None = None

    def _look_until_stop(self, remaining_m: float, speed_mps: float) -> None:
        """Conflicts are looked for until this vehicle stops at its goal, not beyond: once
        there it is parked and the others give way to it (and the brake still guards it).
        Without this, two units converging on neighbouring rendezvous slots see each other's
        velocity extrapolated past their slots and slow down for a conflict that never comes.
        """
        params = self.base_params
        until_stop_s = remaining_m / max(speed_mps, 1e-3)
        horizon_s = min(params.horizon_s, max(until_stop_s, MIN_HORIZON_S))
        if horizon_s < params.horizon_s:
            safety_s = min(params.safety_horizon_s, horizon_s)
            params = dataclasses.replace(params, horizon_s=horizon_s, safety_horizon_s=safety_s)
        self.avoider.params = params

    def step(self, inp: AvoidInput) -> AvoidOutput:
        command = inp.command
        if command is None:
            self.last = AvoidOutput(command=None)
            return self.last
        x, y, yaw = inp.pose
        own = OwnVehicle(
            vehicle_id=self.vehicle_id,
            position_m=np.array([x, y]),
            velocity_mps=np.array(inp.velocity_xy_mps),
            priority=self.priority,
            body_radius_m=self.body_radius_m,
        )
        # a turn in place (speed 0) still heads for the carrot: avoid at the speed it will take
        preferred = command.speed_mps if command.speed_mps > 0 else self.turning_speed_mps
        self._look_until_stop(command.remaining_m, preferred)
        result = self.avoider.step(
            own,
            np.array(command.carrot_xy),
            preferred,
            inp.neighbours,
            inp.now_s,
            lambda point: self.is_free_xy(float(point[0]), float(point[1])),
        )
        active, held = result.active, self._held
        if active:
            carrot = (float(result.carrot_m[0]), float(result.carrot_m[1]))
            speed_mps = result.speed_mps
            self._held = (inp.now_s + TURN_HOLD_S, carrot, speed_mps)
        elif held is not None and inp.now_s < held[0] and command.speed_mps == 0:
            (_, carrot, speed_mps), active = held, True  # a manoeuvre begun in a turn goes on
        else:
            self._held = None
        if active:
            speed, turn = steer_to(x, y, yaw, carrot, speed_mps, self.pursuit)
            command = dataclasses.replace(
                command, speed_mps=speed, turn_rate_radps=turn, carrot_xy=carrot
            )
        braked = brake_speed_mps(
            (x, y),
            yaw,
            command.speed_mps,
            self.body_radius_m,
            inp.neighbours,
            inp.now_s,
            self.brake_margin_m,
            self.brake_lookahead_s,
        )
        if braked < command.speed_mps:
            # keep the arc: scale the turn rate with the speed (a stop keeps turning in place
            # toward the carrot, so the vehicle can turn away)
            turn = command.turn_rate_radps * (braked / command.speed_mps)
            if braked == 0.0:  # stopped: turn in place toward the carrot
                turn = turn_toward(x, y, yaw, command.carrot_xy, self.pursuit)
            command = dataclasses.replace(command, speed_mps=braked, turn_rate_radps=turn)
            active = True
        self.last = AvoidOutput(command, active, result.conflicts, result.stuck)
        return self.last
