"""Central's registry: what it knows of each vehicle and target, and its status view."""

from __future__ import annotations

import enum
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from messages.central import (
    CentralStatus,
    CoordinationMode,
    ObjectiveName,
    TargetEntry,
    VehicleEntry,
)
from messages.header import Header
from messages.operator import OperatorRecord
from messages.vehicle import Bid, HealthLevel, Mode, VehicleState

Point = tuple[float, float]
_LOG = logging.getLogger("zenswarm.central")
WARNINGS_KEPT = 20


class TargetStatus(enum.StrEnum):
    """Where a target stands in central's allocation (a str, so status views keep the text)."""

    PENDING = "pending"  # waiting for a free unit (or for its retry time)
    BIDDING = "bidding"  # named in the open bidding round
    ASSIGNED = "assigned"  # in some unit's plan
    REACHED = "reached"  # every unit it needed has arrived
    REMOVED = "removed"  # dropped by the operator


@dataclass
class VehicleRecord:
    vehicle_id: int
    alive: bool = False
    state: VehicleState | None = None
    health: HealthLevel = HealthLevel.OK
    fault_codes: tuple[str, ...] = ()
    last_state_ns: int = 0  # stamp (sim or vehicle time) of the newest state
    silent: bool = False  # no state for state_timeout_s: treated as lost
    plan: list[str] = field(default_factory=list)  # targets given and not reached, in order
    command: Any = None  # the last command sent, resent until acknowledged
    acknowledged: bool = True
    last_sent_s: float = -math.inf
    revoked: bool = False  # its targets went to others: it must ack a Release before new work
    revoke_id: int | None = None  # the command id of that Release


@dataclass
class TargetRecord:
    target_id: str
    x_m: float
    y_m: float
    seen_ns: int
    units: int = 1  # > 1: a rendezvous of that many units
    stagger_s: float = 0.0
    for_vehicles: tuple[int, ...] = ()  # only these vehicles may take it (empty: any)
    status: TargetStatus = TargetStatus.PENDING
    vehicle_ids: list[int] = field(default_factory=list)
    arrive_at_ns: dict[int, int] = field(default_factory=dict)  # rendezvous times
    arrived_ns: dict[int, int] = field(default_factory=dict)
    slots_xy: dict[int, Point] = field(default_factory=dict)  # rendezvous: each unit's slot
    reached_ns: int = 0
    retry_after_s: float = -math.inf
    z_m: float | None = None  # the height a quadrotor is to reach there (None: cruise)
    stalled_ids: set[int] = field(default_factory=set)  # gave it up (stall.py): left out

    @property
    def vehicle_id(self) -> int:
        return self.vehicle_ids[0] if self.vehicle_ids else 0

    @property
    def xy(self) -> Point:
        return (self.x_m, self.y_m)


@dataclass
class BidRound:
    round_id: int
    target_ids: tuple[str, ...]
    asked: set[int]
    deadline_s: float
    rendezvous: bool
    bids: dict[int, Bid] = field(default_factory=dict)
    named: bool = False  # a target for named vehicles: asked of them only, closest rule


@dataclass
class Board:
    """What central's parts share: the registry, the coordination mode, the sim time it has
    seen (sim_ns), whether the fleet's allocation must be redone (dirty), the open bidding
    round and the operator's warnings."""

    mode: CoordinationMode
    objective: ObjectiveName
    vehicles: dict[int, VehicleRecord] = field(default_factory=dict)
    targets: dict[str, TargetRecord] = field(default_factory=dict)
    sim_ns: int = 0
    dirty: bool = False
    round: BidRound | None = None
    warnings: list[str] = field(default_factory=list)

    def vehicle(self, vehicle_id: int) -> VehicleRecord:
        return self.vehicles.setdefault(vehicle_id, VehicleRecord(vehicle_id))

    def warn(self, text: str) -> None:
        """A warning for the operator: the log and `swarm status`."""
        stamped = f"t={self.sim_ns / 1e9:.1f} s: {text}"
        _LOG.warning(stamped)
        self.warnings.append(stamped)
        del self.warnings[:-WARNINGS_KEPT]

    def has_pending(self) -> bool:
        return any(t.status is TargetStatus.PENDING for t in self.targets.values())


def build_status(
    header: Header,
    vehicles: Mapping[int, VehicleRecord],
    targets: Mapping[str, TargetRecord],
    mode: str,
    objective: str,
    warnings: Sequence[str],
    withheld: Mapping[int, str] | None = None,
    operator_log: Sequence[OperatorRecord] = (),
) -> CentralStatus:
    """Central's view of the fleet, for `swarm status`. withheld: vehicle -> what the
    operator keeps it out of allocation for ("hold", "land")."""
    withheld = withheld or {}
    rows = []
    for record in sorted(vehicles.values(), key=lambda r: r.vehicle_id):
        state = record.state
        rows.append(
            VehicleEntry(
                vehicle_id=record.vehicle_id,
                alive=record.alive and not record.silent,
                x_m=state.x_m if state else math.nan,
                y_m=state.y_m if state else math.nan,
                yaw_rad=state.yaw_rad if state else math.nan,
                mode=state.mode if state else Mode.IDLE,
                # a follower or a patrolling unit has no plan of targets: its own task (the
                # free agent it follows) as it reports it
                task_id=record.plan[0] if record.plan else (state.task_id if state else ""),
                health=record.health,
                last_seen_ns=state.header.stamp_ns if state else 0,
                operator=withheld.get(record.vehicle_id, ""),
                fence_version=state.fence_version if state else 0,
            )
        )
    entries = tuple(
        TargetEntry(
            target_id=t.target_id,
            x_m=t.x_m,
            y_m=t.y_m,
            status=str(t.status),
            vehicle_id=t.vehicle_id,
            seen_ns=t.seen_ns,
            reached_ns=t.reached_ns,
        )
        for t in sorted(targets.values(), key=lambda t: (t.seen_ns, t.target_id))
    )
    return CentralStatus(
        header=header,
        vehicles=tuple(rows),
        targets=entries,
        mode=mode,
        objective=objective,
        warnings=tuple(warnings),
        operator_log=tuple(operator_log),
    )
