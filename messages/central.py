"""Messages that central publishes or serves: bid requests, assignments, status."""

from __future__ import annotations

import msgspec

from messages.header import Header
from messages.vehicle import BidCost, HealthLevel, Mode


class TargetInfo(msgspec.Struct, frozen=True, kw_only=True):
    """A target's id and position (world frame, m) as central knows it."""

    target_id: str
    x_m: float
    y_m: float


class BidRequest(msgspec.Struct, frozen=True, kw_only=True):
    """Central asks every live agent for its path costs to these targets."""

    header: Header
    round_id: int
    targets: tuple[TargetInfo, ...]


class Assignment(msgspec.Struct, frozen=True, kw_only=True):
    """Central's decision for one target, with the bids it was made from (for logs and tests).

    vehicle_id: 0 when no vehicle could take the target (it stays pending); the first of
        vehicle_ids for a rendezvous.
    bids: vehicle id -> its cost to this target, for every bid that arrived in time.
    vehicle_ids: every unit sent (one, or the k of a rendezvous).
    arrivals_ns: rendezvous only: vehicle id -> the sim time (ns) it is to arrive at.
    """

    header: Header
    round_id: int
    target_id: str
    vehicle_id: int
    bids: dict[int, BidCost]
    free_vehicles: tuple[int, ...]
    vehicle_ids: tuple[int, ...] = ()
    arrivals_ns: dict[int, int] = {}


class VehicleEntry(msgspec.Struct, frozen=True, kw_only=True):
    """One row of central's registry of vehicles."""

    vehicle_id: int
    alive: bool
    x_m: float
    y_m: float
    yaw_rad: float
    mode: Mode
    task_id: str
    health: HealthLevel
    last_seen_ns: int


class TargetEntry(msgspec.Struct, frozen=True, kw_only=True):
    """One row of central's registry of targets.

    status: "pending" (waiting for a free unit), "bidding", "assigned", "reached".
    """

    target_id: str
    x_m: float
    y_m: float
    status: str
    vehicle_id: int
    seen_ns: int
    reached_ns: int = 0


class CentralStatus(msgspec.Struct, frozen=True, kw_only=True):
    """Central's view of the fleet, served by its status queryable."""

    header: Header
    vehicles: tuple[VehicleEntry, ...]
    targets: tuple[TargetEntry, ...]
