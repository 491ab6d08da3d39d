"""Messages that a vehicle's agent publishes about itself."""

from __future__ import annotations

import enum
from typing import Annotated

import msgspec

from messages.bounds import (
    COUNTER_MAX,
    FiniteFloat,
    Metres,
    Name,
    NonNegativeFinite,
    Point2,
    Point3,
    Serial,
    Vector3,
    VehicleId,
)
from messages.header import Header


class Mode(enum.Enum):
    """What the agent is doing."""

    IDLE = "idle"  # no task, standing still
    GOING = "going"  # following a path to its task's goal
    ARRIVED = "arrived"  # reached its task's goal, holding there
    HOLDING = "holding"  # told to hold
    LANDED = "landed"  # told to land (ground robots: stopped, actuators off)
    BLOCKED = "blocked"  # has a task but no path to it
    FOLLOWING = "following"  # trailing a moving target (command Follow, issue 12)
    PATROLLING = "patrolling"  # no task: driving its surveillance zone's loop (Patrol)
    DRIVEN = "driven"  # the operator drives it by hand (command Drive, `swarm drive`)


class HealthLevel(enum.Enum):
    OK = "ok"
    DEGRADED = "degraded"
    CRITICAL = "critical"


class VehicleState(msgspec.Struct, frozen=True, kw_only=True):
    """The agent's estimate of its vehicle, in the world frame, at header.stamp_ns.

    position_std_m: sqrt of the largest eigenvalue of the position covariance.
    carrot_*: the pure-pursuit carrot (equal to the position when there is none).
    task_id: the target the vehicle is working on ("" when none).
    path_remaining_m: path length left to the task's goal (0 when none).
    visited_ids: every target this vehicle has reached, in order (append-only), so that a lost
        state message loses nothing.
    last_command_id: the command_id of the last command applied (-1: none): the ack.
    stuck: collision avoidance has made no progress toward the carrot for
        `[agent.avoidance] stuck_after_s` (a deadlock: the next tie-break gives way to it).
    avoiding: the neighbours it is in conflict with now (collision avoidance active).
    z_m, carrot_z_m: a quadrotor's height and its carrot's (m, world z); 0 on the ground.
    manual_hold: driven by the operator, and no ManualControl has come for its dead-man
        time: the vehicle holds (zero speed).
    fence_version: the version of central's run-time Geofence it applied (0: the scenario's).
    """

    header: Header
    vehicle_id: VehicleId
    x_m: Metres
    y_m: Metres
    yaw_rad: FiniteFloat
    speed_mps: FiniteFloat
    turn_rate_radps: FiniteFloat
    position_std_m: FiniteFloat
    carrot_x_m: Metres
    carrot_y_m: Metres
    mode: Mode
    task_id: Name = ""
    path_remaining_m: FiniteFloat = 0.0
    distance_travelled_m: FiniteFloat = 0.0
    visited_ids: tuple[Name, ...] = ()
    last_command_id: Annotated[int, msgspec.Meta(ge=-1, le=COUNTER_MAX)] = -1
    stuck: bool = False
    avoiding: tuple[VehicleId, ...] = ()
    z_m: Metres = 0.0
    carrot_z_m: Metres = 0.0
    manual_hold: bool = False
    fence_version: Annotated[int, msgspec.Meta(ge=0, le=COUNTER_MAX)] = 0  # Geofence applied


class Intent(msgspec.Struct, frozen=True, kw_only=True):
    """What the neighbours need for collision avoidance (DRCA), published at
    `[agent.avoidance] share_rate_hz`: where this vehicle is, how it moves and where its carrot
    is, at header.stamp_ns (sim or vehicle time). World frame (ENU; z = 0 on the ground), m.

    stuck: it has made no progress toward its carrot for a while (a tie-break gives way to it).
    parked: it stands still on purpose (no task, arrived, holding, landed) and will not dodge.
    remaining_m: the path length left to where it will stop (its goal), m.
    """

    header: Header
    vehicle_id: VehicleId
    position_m: Point3
    velocity_mps: Vector3
    carrot_m: Point3
    priority: Annotated[int, msgspec.Meta(ge=-COUNTER_MAX, le=COUNTER_MAX)] = 0
    body_radius_m: NonNegativeFinite = 0.09
    stuck: bool = False
    parked: bool = False
    remaining_m: FiniteFloat = 0.0


class Health(msgspec.Struct, frozen=True, kw_only=True):
    """The agent's own diagnosis of its vehicle."""

    header: Header
    vehicle_id: VehicleId
    level: HealthLevel
    fault_codes: tuple[str, ...] = ()
    detail: str = ""
    # the agent's own view of its deadlines: ticks answered and answered late (the next reading
    # had already arrived, or a reading was skipped) since the start, and the wall latency
    # from a reading's arrival to its actuation, over the newest ticks (ms)
    ticks: int = 0
    late_ticks: int = 0
    latency_p50_ms: float = 0.0
    latency_p99_ms: float = 0.0


class BidCost(msgspec.Struct, frozen=True, kw_only=True):
    """One cost in a bid: the bidder's own A* path length to a target (m), if reachable."""

    target_id: Name
    reachable: bool
    path_length_m: FiniteFloat
    min_travel_s: FiniteFloat = 0.0  # the shortest time the bidder can cover that path in (s)


class Bid(msgspec.Struct, frozen=True, kw_only=True):
    """A vehicle's answer to a BidRequest: its costs, computed onboard.

    available: False when the vehicle is busy or cannot take tasks; costs are then empty.
    """

    header: Header
    vehicle_id: VehicleId
    round_id: Serial
    available: bool
    costs: tuple[BidCost, ...] = ()


class PathPlan(msgspec.Struct, frozen=True, kw_only=True):
    """A path the agent has just planned and follows (world frame, m), for logs and plots."""

    header: Header
    vehicle_id: VehicleId
    task_id: Name
    points_xy: tuple[Point2, ...]
