"""Central as a message handler: the fleet registry and the closest-unit allocation.

`CentralNode.handle(now_s, message)` and `CentralNode.tick(now_s)` return (key, message) pairs
to publish; `now_s` is the host's monotonic clock, used only for deadlines and retries (bids
and commands travel in wall time even when the sim runs in lockstep). No Zenoh here.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from central.assignment.closest import closest_unit
from central.assignment.rendezvous import Candidate, plan_rendezvous
from central.config import CentralConfig
from messages.central import (
    Assignment,
    BidRequest,
    CentralStatus,
    TargetEntry,
    TargetInfo,
    VehicleEntry,
)
from messages.command import GoTo
from messages.header import Stamper
from messages.keys import Keys
from messages.scenario import TargetSpec
from messages.sim import CameraFrame
from messages.vehicle import Bid, BidCost, HealthLevel, Mode, VehicleState

_LOG = logging.getLogger("zenswarm.central")
FREE_MODES = (Mode.IDLE, Mode.ARRIVED)


@dataclass
class VehicleRecord:
    vehicle_id: int
    alive: bool = False
    state: VehicleState | None = None
    task_id: str = ""  # what central gave it and it has not finished


@dataclass
class Leg:
    """One unit's part in serving a target: its command and whether it got there."""

    vehicle_id: int
    command_id: int
    arrive_at_ns: int = 0  # a rendezvous time (sim ns); 0 for as soon as possible
    acknowledged: bool = False
    arrived_ns: int = 0
    last_sent_s: float = -math.inf


@dataclass
class TargetRecord:
    target_id: str
    x_m: float
    y_m: float
    seen_ns: int
    units: int = 1  # > 1: a rendezvous of that many units
    stagger_s: float = 0.0
    status: str = "pending"  # pending | bidding | assigned | reached
    legs: dict[int, Leg] = field(default_factory=dict)
    reached_ns: int = 0
    retry_after_s: float = -math.inf

    @property
    def vehicle_id(self) -> int:
        """The (first) unit serving the target, 0 when none."""
        return next(iter(self.legs), 0)


@dataclass
class BidRound:
    round_id: int
    target_id: str
    asked: set[int]
    deadline_s: float
    bids: dict[int, Bid] = field(default_factory=dict)


class CentralNode:
    """targets: the scenario's target specs (for rendezvous sizes), by id; unknown ids are
    single-unit targets. priorities: vehicle id -> priority for staggered arrivals."""

    def __init__(
        self,
        config: CentralConfig,
        keys: Keys,
        targets: Sequence[TargetSpec] = (),
        priorities: Mapping[int, int] | None = None,
    ) -> None:
        self.config = config
        self.keys = keys
        self.target_specs = {t.id: t for t in targets}
        self.priorities = dict(priorities or {})
        self.stamper = Stamper("central/0")
        self.vehicles: dict[int, VehicleRecord] = {}
        self.targets: dict[str, TargetRecord] = {}
        self.round: BidRound | None = None
        self.sim_ns = 0
        self._next_round = 1
        self._next_command = 1

    # -- inputs ----------------------------------------------------------------------------
    def on_alive(self, vehicle_id: int, alive: bool) -> None:
        """A vehicle's liveliness token came or went; a vanished vehicle's task goes back."""
        record = self.vehicles.setdefault(vehicle_id, VehicleRecord(vehicle_id))
        record.alive = alive
        if not alive and record.task_id:
            target = self.targets.get(record.task_id)
            if target is not None and target.status == "assigned":
                _LOG.warning(
                    "vehicle %d is gone: target %s is pending again", vehicle_id, target.target_id
                )
                self._release(target)
            record.task_id = ""

    def handle(self, now_s: float, message: Any) -> list[tuple[str, Any]]:
        match message:
            case CameraFrame():
                self.sim_ns = max(self.sim_ns, message.capture_ns)
                self._on_camera(message)
            case VehicleState():
                self.sim_ns = max(self.sim_ns, message.header.stamp_ns)
                self._on_state(message)
            case Bid():
                current = self.round
                if (
                    current is not None
                    and message.round_id == current.round_id
                    and message.vehicle_id in current.asked
                ):
                    current.bids[message.vehicle_id] = message
        return self.tick(now_s)

    def _on_camera(self, frame: CameraFrame) -> None:
        for fix in frame.fixes:
            if fix.object_kind != "target" or fix.object_id in self.targets:
                continue
            spec = self.target_specs.get(fix.object_id)
            self.targets[fix.object_id] = TargetRecord(
                fix.object_id,
                fix.x_m,
                fix.y_m,
                seen_ns=frame.capture_ns,
                units=spec.units if spec else 1,
                stagger_s=spec.stagger_s if spec else 0.0,
            )
            _LOG.info(
                "new target %s at (%.2f, %.2f) t=%.2f s",
                fix.object_id,
                fix.x_m,
                fix.y_m,
                frame.capture_ns / 1e9,
            )

    def _on_state(self, state: VehicleState) -> None:
        record = self.vehicles.setdefault(state.vehicle_id, VehicleRecord(state.vehicle_id))
        record.state = state
        task = self.targets.get(record.task_id) if record.task_id else None
        if task is None or state.task_id != task.target_id or state.vehicle_id not in task.legs:
            return
        leg = task.legs[state.vehicle_id]
        leg.acknowledged = True
        if state.mode == Mode.ARRIVED and not leg.arrived_ns:
            leg.arrived_ns = state.header.stamp_ns
            record.task_id = ""
            _LOG.info(
                "vehicle %d at target %s, t=%.2f s",
                state.vehicle_id,
                task.target_id,
                leg.arrived_ns / 1e9,
            )
        if all(leg.arrived_ns for leg in task.legs.values()):
            task.status = "reached"
            task.reached_ns = max(leg.arrived_ns for leg in task.legs.values())
            _LOG.info("target %s reached at t=%.2f s", task.target_id, task.reached_ns / 1e9)

    def _release(self, target: TargetRecord) -> None:
        """Put a target back to pending and free the units still on their way to it."""
        for vehicle_id in target.legs:
            vehicle = self.vehicles.get(vehicle_id)
            if vehicle is not None and vehicle.task_id == target.target_id:
                vehicle.task_id = ""
        target.status, target.legs = "pending", {}

    # -- decisions -------------------------------------------------------------------------
    def free_vehicles(self) -> list[int]:
        """Live vehicles with a known state, no task from central, standing in a free mode."""
        return sorted(
            v.vehicle_id
            for v in self.vehicles.values()
            if v.alive and v.state is not None and not v.task_id and v.state.mode in FREE_MODES
        )

    def tick(self, now_s: float) -> list[tuple[str, Any]]:
        """Close a bidding round that is complete or late, open the next, resend commands."""
        out: list[tuple[str, Any]] = []
        current = self.round
        if current is not None and (
            set(current.bids) >= current.asked or now_s >= current.deadline_s
        ):
            out += self._decide(now_s, current)
            self.round = None
        if self.round is None:
            out += self._open_round(now_s)
        out += self._resend(now_s)
        return out

    def _open_round(self, now_s: float) -> list[tuple[str, Any]]:
        pending = [
            t for t in self.targets.values() if t.status == "pending" and now_s >= t.retry_after_s
        ]
        free = self.free_vehicles()
        if not pending or not free:
            return []
        target = min(pending, key=lambda t: (t.seen_ns, t.target_id))
        target.status = "bidding"
        self.round = BidRound(
            self._next_round, target.target_id, set(free), now_s + self.config.bid_deadline_s
        )
        self._next_round += 1
        key = self.keys.bid_request
        request = BidRequest(
            header=self.stamper.header(key, self.sim_ns),
            round_id=self.round.round_id,
            targets=(TargetInfo(target_id=target.target_id, x_m=target.x_m, y_m=target.y_m),),
        )
        return [(key, request)]

    def _decide(self, now_s: float, current: BidRound) -> list[tuple[str, Any]]:
        target = self.targets[current.target_id]
        still_free = set(self.free_vehicles())
        costs: dict[int, BidCost] = {
            vehicle_id: cost
            for vehicle_id, bid in current.bids.items()
            for cost in bid.costs
            if bid.available and cost.target_id == target.target_id
        }
        usable = {v: c for v, c in costs.items() if v in still_free and c.reachable}
        arrivals_ns: dict[int, int] = {}
        if target.units == 1:
            winner = closest_unit({v: c.path_length_m for v, c in usable.items()})
            chosen: tuple[int, ...] = () if winner is None else (winner,)
        else:
            meeting = plan_rendezvous(
                {
                    v: Candidate(c.path_length_m, c.min_travel_s, self.priorities.get(v, 0))
                    for v, c in usable.items()
                },
                target.units,
                target.stagger_s,
                self.config.rendezvous_margin_s,
            )
            chosen = meeting.units if meeting else ()
            if meeting:
                arrivals_ns = {v: self.sim_ns + int(t * 1e9) for v, t in meeting.arrival_s.items()}
        out: list[tuple[str, Any]] = []
        if not chosen:
            target.status, target.retry_after_s = "pending", now_s + self.config.bid_deadline_s
            _LOG.warning(
                "not enough free vehicles can reach target %s yet (%d needed)",
                target.target_id,
                target.units,
            )
        else:
            target.status = "assigned"
            for vehicle_id in chosen:
                target.legs[vehicle_id] = Leg(
                    vehicle_id, self._next_command, arrivals_ns.get(vehicle_id, 0)
                )
                self._next_command += 1
                self.vehicles[vehicle_id].task_id = target.target_id
                out += self._send_goto(now_s, target, target.legs[vehicle_id])
            _LOG.info(
                "target %s -> vehicles %s (bids %s)",
                target.target_id,
                list(chosen),
                {v: round(c.path_length_m, 3) for v, c in costs.items()},
            )
        key = self.keys.assignment
        out.append(
            (
                key,
                Assignment(
                    header=self.stamper.header(key, self.sim_ns),
                    round_id=current.round_id,
                    target_id=target.target_id,
                    vehicle_id=chosen[0] if chosen else 0,
                    bids=costs,
                    free_vehicles=tuple(sorted(current.asked)),
                    vehicle_ids=chosen,
                    arrivals_ns=arrivals_ns,
                ),
            )
        )
        return out

    def _send_goto(self, now_s: float, target: TargetRecord, leg: Leg) -> list[tuple[str, Any]]:
        leg.last_sent_s = now_s
        key = self.keys.command(leg.vehicle_id)
        return [
            (
                key,
                GoTo(
                    header=self.stamper.header(key, self.sim_ns),
                    vehicle_id=leg.vehicle_id,
                    command_id=leg.command_id,
                    target_id=target.target_id,
                    x_m=target.x_m,
                    y_m=target.y_m,
                    arrive_at_ns=leg.arrive_at_ns,
                ),
            )
        ]

    def _resend(self, now_s: float) -> list[tuple[str, Any]]:
        out: list[tuple[str, Any]] = []
        for target in self.targets.values():
            if target.status != "assigned":
                continue
            for leg in target.legs.values():
                if not leg.acknowledged and now_s - leg.last_sent_s >= self.config.command_retry_s:
                    out += self._send_goto(now_s, target, leg)
        return out

    # -- status ----------------------------------------------------------------------------
    def status(self) -> CentralStatus:
        vehicles = []
        for record in sorted(self.vehicles.values(), key=lambda r: r.vehicle_id):
            state = record.state
            vehicles.append(
                VehicleEntry(
                    vehicle_id=record.vehicle_id,
                    alive=record.alive,
                    x_m=state.x_m if state else math.nan,
                    y_m=state.y_m if state else math.nan,
                    yaw_rad=state.yaw_rad if state else math.nan,
                    mode=state.mode if state else Mode.IDLE,
                    task_id=record.task_id,
                    health=HealthLevel.OK,
                    last_seen_ns=state.header.stamp_ns if state else 0,
                )
            )
        targets = tuple(
            TargetEntry(
                target_id=t.target_id,
                x_m=t.x_m,
                y_m=t.y_m,
                status=t.status,
                vehicle_id=t.vehicle_id,
                seen_ns=t.seen_ns,
                reached_ns=t.reached_ns,
            )
            for t in sorted(self.targets.values(), key=lambda t: (t.seen_ns, t.target_id))
        )
        key = self.keys.central_status
        return CentralStatus(
            header=self.stamper.header(key, self.sim_ns), vehicles=tuple(vehicles), targets=targets
        )
