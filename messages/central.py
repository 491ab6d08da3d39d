"""Messages that central publishes or serves: bid requests, assignments, status."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from messages.bounds import COORD_M, Metres, Name, Serial
from messages.header import Header
from messages.operator import OperatorRecord
from messages.vehicle import BidCost, HealthLevel, Mode

CoordinationMode = Literal["auto", "closest", "auction", "routes"]
"""How central allocates fixed targets: the closest free unit per target (paper Fig. 2); an
auction over every known target, one per unit (II.C.2); routes of many targets per unit (Fig.
4, IV.B); or "auto": closest for one target, auction while targets <= units, routes beyond."""
ObjectiveName = Literal["minsum", "minmax"]
# What central does when a free agent's track is confirmed (paper II.C.4, central/config.py):
# "closest" (a), "zones" (b), "none".
ReactionName = Literal["closest", "zones", "none"]


class TargetInfo(msgspec.Struct, frozen=True, kw_only=True):
    """A target's id and position (world frame, m) as central knows it."""

    target_id: Name
    x_m: Metres
    y_m: Metres


class BidRequest(msgspec.Struct, frozen=True, kw_only=True):
    """Central asks every live agent for its path costs to these targets."""

    header: Header
    round_id: Serial
    targets: tuple[TargetInfo, ...]


class Assignment(msgspec.Struct, frozen=True, kw_only=True):
    """Central's decision for one target, with the bids it was made from (for logs and tests).

    vehicle_id: 0 when no vehicle could take the target (it stays pending); the first of
        vehicle_ids for a rendezvous.
    bids: vehicle id -> its cost to this target, for every bid that arrived in time.
    vehicle_ids: every unit sent (one, or the k of a rendezvous).
    arrivals_ns: rendezvous only: vehicle id -> the sim time (ns) it is to arrive at.
    method: the allocator ("closest", "rendezvous", "auction", "routes").
    objective: "minsum" or "minmax" for auction and routes.
    routes: routes only: vehicle id -> target ids in visiting order, for every unit allocated.
    route_lengths_m: routes only: vehicle id -> the route's length from the bids (m).
    unit_xy / target_xy: the snapshot the allocation was made from (positions, m).
    slots_xy: rendezvous only: vehicle id -> the point (m) it meets on, around the target.
    """

    header: Header
    round_id: int
    target_id: str
    vehicle_id: int
    bids: dict[int, BidCost]
    free_vehicles: tuple[int, ...]
    vehicle_ids: tuple[int, ...] = ()
    arrivals_ns: dict[int, int] = {}
    method: str = "closest"
    objective: str = "minsum"
    routes: dict[int, tuple[str, ...]] = {}
    route_lengths_m: dict[int, float] = {}
    unit_xy: dict[int, tuple[float, float]] = {}
    target_xy: dict[str, tuple[float, float]] = {}
    slots_xy: dict[int, tuple[float, float]] = {}


class SetMode(msgspec.Struct, frozen=True, kw_only=True):
    """The operator switches central's coordination mode at run time.

    mode: "auto", "closest", "auction" or "routes". objective: "minsum" or "minmax".
    reaction: to free agents, "closest", "zones" or "none" (None: unchanged); "zones" needs
    central's surveillance on (central refuses it otherwise, with a warning).
    """

    header: Header
    mode: CoordinationMode
    objective: ObjectiveName = "minsum"
    reaction: ReactionName | None = None


class AddTarget(msgspec.Struct, frozen=True, kw_only=True):
    """The operator adds a target at run time (world frame, m).

    for_vehicles: the vehicles it is for (empty: any); several make a rendezvous of all of
    them. `swarm goto --vehicle N X Y` sends one for vehicle N.
    units: how many units must meet there (a rendezvous when > 1); 0: one, or the number of
        for_vehicles. `swarm target add X Y --units K`.
    z_m: the height (m, world z) a quadrotor is to reach there; None: its cruise altitude.
    """

    header: Header
    target_id: Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_.-]{1,32}$")]
    x_m: Metres
    y_m: Metres
    for_vehicles: tuple[Annotated[int, msgspec.Meta(ge=1, le=9999)], ...] = ()
    units: Annotated[int, msgspec.Meta(ge=0, le=64)] = 0
    z_m: Annotated[float, msgspec.Meta(gt=0, le=COORD_M)] | None = None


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
    operator: str = ""  # "hold", "land" or "drive": the operator withholds it ("": not)
    late_ticks: int = 0  # of `ticks`, answered after their deadline (the agent's Health)
    ticks: int = 0
    latency_p50_ms: float = 0.0  # reading to actuation, wall ms (the agent's Health)
    latency_p99_ms: float = 0.0
    link_silent_s: float = 0.0  # wall s without a newer state while the sim ticks (0: fine)
    fence_version: int = 0  # the run-time Geofence version its state acknowledges (0: none)


class TargetEntry(msgspec.Struct, frozen=True, kw_only=True):
    """One row of central's registry of targets.

    status: "pending" (waiting for a free unit), "bidding", "assigned", "reached", "removed"
        (by the operator: never assigned again).
    """

    target_id: str
    x_m: float
    y_m: float
    status: str
    vehicle_id: int
    seen_ns: int
    reached_ns: int = 0


class ZoneEntry(msgspec.Struct, frozen=True, kw_only=True):
    """A unit's surveillance zone as central last sent it (its Patrol, or a follower's
    keep-in): rows x cols cells of cell_m on the scenario map's grid, zone_runs as in
    messages/zone.py (row-major, row 0 at y = 0, alternately outside and inside)."""

    vehicle_id: int
    rows: int
    cols: int
    cell_m: float
    zone_runs: tuple[int, ...]


class CentralStatus(msgspec.Struct, frozen=True, kw_only=True):
    """Central's view of the fleet, served by its status queryable."""

    header: Header
    vehicles: tuple[VehicleEntry, ...]
    targets: tuple[TargetEntry, ...]
    mode: str = ""
    objective: str = ""
    reaction: str = ""  # to free agents (SetMode), "" when central has no map to follow on
    warnings: tuple[str, ...] = ()  # the newest operator warnings, oldest first
    operator_log: tuple[OperatorRecord, ...] = ()  # the newest operator requests, oldest first
    sim_silent_s: float = 0.0  # wall s since the sim's clock last ticked, when over its bound
    zones: tuple[ZoneEntry, ...] = ()  # the live units' zones, by vehicle id (swarm watch)
    fence_version: int = 0  # central's run-time Geofence in force (0: the scenario's)
