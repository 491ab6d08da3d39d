"""What the agent publishes: its actuation and bids, and reports about itself (state, health,
path), each under a header with a sequence number per key; state and health on a change,
else periodically."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from agent.guidance.pure_pursuit import GuidanceOutput
from agent.health.deadlines import DeadlineMonitor
from agent.health.diagnosis import Diagnosis
from agent.mission import MOVING, Mission
from agent.pipeline import NS
from agent.pipeline.estimate import Estimation
from agent.pipeline.track import Tracking
from messages.header import Header, Stamper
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

HEALTH_PERIOD_NS = NS  # Health at 1 Hz, and at once on every change


@dataclass(frozen=True)
class Before:
    """What a step started from: a change of any of these is reported at once."""

    mode: Mode
    visited: int
    health: tuple[str, tuple[str, ...]]

    @classmethod
    def of(cls, mission: Mission, health: Diagnosis) -> Before:
        return cls(mission.mode, len(mission.visited), (health.level, health.codes))


class Outbox:
    """One agent's outgoing messages: their headers, and when the reports are due."""

    def __init__(self, vehicle_id: int, keys: Keys, state_rate_hz: float) -> None:
        self.vehicle_id, self.keys = vehicle_id, keys
        self.stamper = Stamper(f"agent/{vehicle_id}")
        self.last_health_ns = self.last_state_ns = -(10**18)
        self.state_period_ns = int(NS / state_rate_hz)
        self.last_intent_ns = -(10**18)
        self.new_path = False  # a path to publish with the next reports

    def actuation(
        self, stamp_ns: int, tick: int, duty_left: float, duty_right: float
    ) -> tuple[str, Actuation]:
        key = self.keys.actuation(self.vehicle_id)
        return key, Actuation(
            header=self.stamper.header(key, stamp_ns),
            tick=tick,
            vehicle_id=self.vehicle_id,
            duty_left=duty_left,
            duty_right=duty_right,
        )

    def intent_due(self, stamp_ns: int, period_ns: int, changed: bool) -> bool:
        """Intent is due every period_ns, and at once when the vehicle starts or stops."""
        return changed or stamp_ns - self.last_intent_ns >= period_ns

    def intent(
        self,
        stamp_ns: int,
        position_xy: tuple[float, float],
        velocity_xy: tuple[float, float],
        carrot_xy: tuple[float, float],
        own: tuple[int, float],
        flags: tuple[bool, bool],
        remaining_m: float,
    ) -> tuple[str, Intent]:
        """What the neighbours need (own = (priority, body radius m), flags = (stuck,
        parked)), on the ground: z = 0."""
        self.last_intent_ns = stamp_ns
        key = self.keys.intent(self.vehicle_id)
        return key, Intent(
            header=self.stamper.header(key, stamp_ns),
            vehicle_id=self.vehicle_id,
            position_m=(position_xy[0], position_xy[1], 0.0),
            velocity_mps=(velocity_xy[0], velocity_xy[1], 0.0),
            carrot_m=(carrot_xy[0], carrot_xy[1], 0.0),
            priority=own[0],
            body_radius_m=own[1],
            stuck=flags[0],
            parked=flags[1],
            remaining_m=remaining_m,
        )

    def bid(
        self, stamp_ns: int, round_id: int, available: bool, costs: tuple[BidCost, ...]
    ) -> tuple[str, Bid]:
        return bid_message(
            self.stamper, self.keys, self.vehicle_id, stamp_ns, round_id, available, costs
        )

    def reports(
        self,
        before: Before,
        mission: Mission,
        estimation: Estimation,
        tracking: Tracking,
        health: Diagnosis,
        avoiding: tuple[bool, tuple[int, ...]] = (False, ()),
        deadlines: DeadlineMonitor | None = None,
    ) -> list[tuple[str, Any]]:
        """Health (on a change, else at 1 Hz), a new path, the state (on a change of mode or
        of the stops visited, else at state_rate_hz); none before the first reading, but
        the path."""
        out: list[tuple[str, Any]] = []
        vid, stamp = self.vehicle_id, estimation.last_stamp_ns
        if stamp is not None and (
            (health.level, health.codes) != before.health
            or stamp - self.last_health_ns >= HEALTH_PERIOD_NS
        ):
            self.last_health_ns = stamp
            key = self.keys.health(vid)
            report = health_report(self.stamper.header(key, stamp), vid, health, deadlines)
            out.append((key, report))
        if self.new_path:
            self.new_path = False
            key = self.keys.path(vid)
            header = self.stamper.header(key, stamp or 0)
            out.append((key, path_plan(header, vid, mission.task_id, tracking.path_xy)))
        if stamp is not None and (
            mission.mode != before.mode
            or len(mission.visited) != before.visited
            or stamp - self.last_state_ns >= self.state_period_ns
        ):
            self.last_state_ns = stamp
            key = self.keys.state(vid)
            header = self.stamper.header(key, stamp)
            ekf, distance_m = estimation.ekf, estimation.distance_travelled_m
            state = vehicle_state(
                header, vid, ekf.pose, ekf.covariance, tracking.last, mission, distance_m, avoiding
            )
            out.append((key, state))
        return out


def bid_message(
    stamper: Stamper,
    keys: Keys,
    vehicle_id: int,
    stamp_ns: int,
    round_id: int,
    available: bool,
    costs: tuple[BidCost, ...],
) -> tuple[str, Bid]:
    """A vehicle's Bid (ground or flying) under its header."""
    key = keys.bid(vehicle_id)
    return key, Bid(
        header=stamper.header(key, stamp_ns),
        vehicle_id=vehicle_id,
        round_id=round_id,
        available=available,
        costs=costs,
    )


def vehicle_state(
    header: Header,
    vehicle_id: int,
    pose: tuple[float, float, float],
    covariance: np.ndarray,
    guidance: GuidanceOutput | None,
    mission: Mission,
    distance_travelled_m: float,
    avoiding: tuple[bool, tuple[int, ...]] = (False, ()),
) -> VehicleState:
    """The state report: the pose (world frame) and the sqrt of the largest eigenvalue of its
    3x3 covariance's position block, the newest guidance while going (else standing at the
    pose), and the mission."""
    x, y, yaw = pose
    position_std = float(math.sqrt(max(np.linalg.eigvalsh(covariance[:2, :2]))))
    guidance = guidance if mission.mode in MOVING else None
    carrot = guidance.carrot_xy if guidance is not None else (x, y)
    return VehicleState(
        header=header,
        vehicle_id=vehicle_id,
        x_m=x,
        y_m=y,
        yaw_rad=yaw,
        speed_mps=guidance.speed_mps if guidance else 0.0,
        turn_rate_radps=guidance.turn_rate_radps if guidance else 0.0,
        position_std_m=position_std,
        carrot_x_m=carrot[0],
        carrot_y_m=carrot[1],
        mode=mission.mode,
        task_id=mission.task_id,
        path_remaining_m=guidance.remaining_m if guidance else 0.0,
        distance_travelled_m=distance_travelled_m,
        visited_ids=tuple(mission.visited),
        last_command_id=mission.last_command_id,
        stuck=avoiding[0],
        avoiding=avoiding[1],
        manual_hold=mission.manual_hold and mission.mode is Mode.DRIVEN,
    )


def health_report(
    header: Header, vehicle_id: int, health: Diagnosis, deadlines: DeadlineMonitor | None = None
) -> Health:
    """The Health message; with the deadline monitor, how the agent met its ticks."""
    timing: dict[str, Any] = {}
    if deadlines is not None:
        timing = {
            "ticks": deadlines.ticks,
            "late_ticks": deadlines.late_ticks,
            "latency_p50_ms": deadlines.latency_percentile_s(0.5) * 1e3,
            "latency_p99_ms": deadlines.latency_percentile_s(0.99) * 1e3,
        }
    return Health(
        header=header,
        vehicle_id=vehicle_id,
        level=HealthLevel(health.level),
        fault_codes=health.codes,
        detail=health.detail,
        **timing,
    )


def path_plan(header: Header, vehicle_id: int, task_id: str, path_xy: np.ndarray) -> PathPlan:
    return PathPlan(
        header=header,
        vehicle_id=vehicle_id,
        task_id=task_id,
        points_xy=tuple((float(x), float(y)) for x, y in path_xy),
    )
