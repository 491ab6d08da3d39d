"""What a quadrotor's agent publishes, with its headers: rotor speeds (the lockstep ack),
bids, Intent for the neighbours (3D), and its reports (state with z, health, path), each
when due (state on a change or at state_rate_hz, Intent at share_rate_hz or on a change,
health at 1 Hz)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from agent.estimation.quad_estimator import QuadEstimate
from agent.guidance.carrot3d import CarrotOutput
from agent.health.escalation import Diagnosis
from agent.mission import Mission
from agent.pipeline import NS
from agent.reports import HEALTH_PERIOD_NS, bid_message
from messages.header import Stamper
from messages.keys import Keys
from messages.sim import Actuation
from messages.vehicle import (
    Bid,
    BidCost,
    Health,
    HealthLevel,
    Intent,
    Mode,
    PathPlan,
    VehicleState,
)

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Flying:
    """The vehicle now, for its reports: position (m, estimate or start), the estimate (None
    while aligning), the carrot while going, and its avoidance flags."""

    position_m: Vec3
    estimate: QuadEstimate | None
    guidance: CarrotOutput | None
    priority: int
    body_radius_m: float
    stuck: bool
    conflicts: tuple[int, ...]
    distance_m: float


class QuadOutbox:
    """One quadrotor agent's outgoing messages and when its reports are due."""

    def __init__(self, vehicle_id: int, keys: Keys, state_rate_hz: float, share_rate_hz: float):
        self.vehicle_id, self.keys = vehicle_id, keys
        self.stamper = Stamper(f"agent/{vehicle_id}")
        self.state_period_ns = int(NS / state_rate_hz)
        self.intent_period_ns = int(NS / share_rate_hz)
        self.last_state_ns = self.last_health_ns = self.last_intent_ns = -(10**18)
        self.new_path = False

    def actuation(
        self, stamp_ns: int, tick: int, rotors: tuple[float, float, float, float]
    ) -> tuple[str, Actuation]:
        key = self.keys.actuation(self.vehicle_id)
        return key, Actuation(
            header=self.stamper.header(key, stamp_ns),
            tick=tick,
            vehicle_id=self.vehicle_id,
            duty_left=0.0,
            duty_right=0.0,
            rotor_speeds_radps=rotors,
        )

    def bid(
        self, stamp_ns: int, round_id: int, available: bool, costs: tuple[BidCost, ...]
    ) -> tuple[str, Bid]:
        return bid_message(
            self.stamper, self.keys, self.vehicle_id, stamp_ns, round_id, available, costs
        )

    def intent(self, stamp_ns: int, changed: bool, now: Flying) -> list[tuple[str, Any]]:
        """Intent at share_rate_hz, and at once on a mode change; parked unless going."""
        if not changed and stamp_ns - self.last_intent_ns < self.intent_period_ns:
            return []
        self.last_intent_ns = stamp_ns
        velocity = now.estimate.velocity_mps if now.estimate is not None else np.zeros(3)
        guidance = now.guidance
        key = self.keys.intent(self.vehicle_id)
        intent = Intent(
            header=self.stamper.header(key, stamp_ns),
            vehicle_id=self.vehicle_id,
            position_m=now.position_m,
            velocity_mps=vec3(velocity),
            carrot_m=guidance.carrot_m if guidance is not None else now.position_m,
            priority=now.priority,
            body_radius_m=now.body_radius_m,
            stuck=now.stuck,
            parked=guidance is None,
            remaining_m=guidance.remaining_m if guidance is not None else 0.0,
        )
        return [(key, intent)]

    def reports(
        self,
        stamp: int | None,
        changed: bool,
        mission: Mission,
        now: Flying,
        path_m: np.ndarray,
        diagnosis: Diagnosis,
    ) -> list[tuple[str, Any]]:
        """Health at 1 Hz, a new path, the state on a change (mode, stops visited) or at
        state_rate_hz; nothing before the first reading."""
        out: list[tuple[str, Any]] = []
        vid = self.vehicle_id
        if stamp is None:
            return out
        if stamp - self.last_health_ns >= HEALTH_PERIOD_NS:
            self.last_health_ns = stamp
            key = self.keys.health(vid)
            health = Health(
                header=self.stamper.header(key, stamp),
                vehicle_id=vid,
                level=HealthLevel(diagnosis.level),
                fault_codes=diagnosis.codes,
                detail=diagnosis.detail,
            )
            out.append((key, health))
        if self.new_path:
            self.new_path = False
            key = self.keys.path(vid)
            plan = PathPlan(
                header=self.stamper.header(key, stamp),
                vehicle_id=vid,
                task_id=mission.task_id,
                points_xy=tuple((float(p[0]), float(p[1])) for p in path_m),
            )
            out.append((key, plan))
        if changed or stamp - self.last_state_ns >= self.state_period_ns:
            self.last_state_ns = stamp
            key = self.keys.state(vid)
            out.append((key, quad_state(self.stamper.header(key, stamp), vid, mission, now)))
        return out


def quad_state(header: Any, vehicle_id: int, mission: Mission, now: Flying) -> VehicleState:
    """The state report: the estimate (world ENU), its position std (sqrt of the largest
    eigenvalue of the 3x3 position covariance), the carrot while going, the mission."""
    x, y, z = now.position_m
    estimate = now.estimate
    yaw = estimate.attitude_rad[2] if estimate is not None else 0.0
    speed = float(np.linalg.norm(estimate.velocity_mps)) if estimate is not None else 0.0
    std = 0.0
    if estimate is not None:
        std = float(math.sqrt(max(np.linalg.eigvalsh(estimate.position_covariance_m2))))
    guidance = now.guidance if mission.mode is Mode.GOING else None
    carrot = guidance.carrot_m if guidance is not None else now.position_m
    return VehicleState(
        header=header,
        vehicle_id=vehicle_id,
        x_m=x,
        y_m=y,
        yaw_rad=yaw,
        speed_mps=speed,
        turn_rate_radps=0.0,
        position_std_m=std,
        carrot_x_m=carrot[0],
        carrot_y_m=carrot[1],
        mode=mission.mode,
        task_id=mission.task_id,
        path_remaining_m=guidance.remaining_m if guidance is not None else 0.0,
        distance_travelled_m=now.distance_m,
        visited_ids=tuple(mission.visited),
        last_command_id=mission.last_command_id,
        stuck=now.stuck,
        avoiding=now.conflicts,
        z_m=z,
        carrot_z_m=carrot[2],
        manual_hold=mission.manual_hold and mission.mode is Mode.DRIVEN,
    )


def vec3(v: Any) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))
