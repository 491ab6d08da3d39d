"""Operator -> central run-time commands, and central's record of what it did with them.

Every request carries a Header whose (sender, seq) names it: central applies a request once
(a CLI sends it again until central's status lists it), logs it with its sender, and lists
the outcome in CentralStatus.operator_log, with the reason when it refused.
"""

from __future__ import annotations

import typing
from typing import Annotated, Literal

import msgspec

from messages.header import Header

VehicleAction = Literal["hold", "land", "resume", "release", "drive"]
"""hold: stop where it is and keep the task (Hold); land: drop the task, which goes back to
the others, and land (Land); resume: a held vehicle goes on with the task it kept (a landed
or task-less one is released); release: drop any task and be free for allocation (Release);
drive: drop the task (back to the others) and follow the operator's ManualControl (Drive),
out of allocation until released or resumed."""
VEHICLE_ACTIONS: tuple[str, ...] = typing.get_args(VehicleAction)


class VehicleOrder(msgspec.Struct, frozen=True, kw_only=True):
    """The operator holds, lands, resumes, releases or drives vehicles (drive: one).

    vehicle_ids: the vehicles; empty means every vehicle central knows (`--all`).
    """

    header: Header
    action: VehicleAction
    vehicle_ids: tuple[Annotated[int, msgspec.Meta(ge=1, le=9999)], ...] = ()


class RemoveTarget(msgspec.Struct, frozen=True, kw_only=True):
    """The operator removes a target: central never assigns it again and frees its units."""

    header: Header
    target_id: Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_.-]{1,32}$")]


class OperatorRecord(msgspec.Struct, frozen=True, kw_only=True):
    """One operator request as central handled it.

    sender, seq: the request's header. stamp_ns: central's sim time when it came.
    request: what was asked, in words ("hold 2", "remove target T1").
    refused: why central refused it; "" when it was applied.
    """

    sender: str
    seq: int
    stamp_ns: int
    request: str
    refused: str = ""


# Bounds of a manual setpoint: above any vehicle's limits (the agent clips to its own), so
# that a sane request is never refused, while a forged 1e9 m/s is.
MANUAL_SPEED_MPS = 20.0
MANUAL_YAW_RATE_RADPS = 10.0
DEADMAN_MIN_S, DEADMAN_MAX_S = 0.05, 5.0


class ManualControl(msgspec.Struct, frozen=True, kw_only=True):
    """The operator's manual setpoint for one vehicle (`swarm drive`), heeded only while the
    vehicle is in mode "driven" (central's Drive command).

    forward_mps: speed along the vehicle's heading (body x, m/s; negative: backwards).
    yaw_rate_radps: turn rate about world z (rad/s, CCW positive).
    climb_mps: vertical speed (world z up, m/s); quadrotors only, ground robots ignore it.
    deadman_s: the vehicle holds (zero speed) once no ManualControl has come for this long,
        on its own clock (sim time).
    header.stamp_ns: the operator's newest sim time (its Clock), 0 before it has one.
    """

    header: Header
    vehicle_id: Annotated[int, msgspec.Meta(ge=1, le=9999)]
    forward_mps: Annotated[float, msgspec.Meta(ge=-MANUAL_SPEED_MPS, le=MANUAL_SPEED_MPS)]
    yaw_rate_radps: Annotated[
        float, msgspec.Meta(ge=-MANUAL_YAW_RATE_RADPS, le=MANUAL_YAW_RATE_RADPS)
    ]
    climb_mps: Annotated[float, msgspec.Meta(ge=-MANUAL_SPEED_MPS, le=MANUAL_SPEED_MPS)] = 0.0
    deadman_s: Annotated[float, msgspec.Meta(ge=DEADMAN_MIN_S, le=DEADMAN_MAX_S)] = 0.5
