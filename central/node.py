"""Central as a message handler: the fleet registry and the closest-unit allocation.

`CentralNode.handle(now_s, message)` and `CentralNode.tick(now_s)` return (key, message) pairs
to publish; `now_s` is the host's monotonic clock, used only for deadlines and retries (bids
and commands travel in wall time even when the sim runs in lockstep). No Zenoh here.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

from central.assignment.closest import closest_unit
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
class TargetRecord:
    target_id: str
    x_m: float
    y_m: float
    seen_ns: int
    status: str = "pending"  # pending | bidding | assigned | reached
    vehicle_id: int = 0
    reached_ns: int = 0
    command_id: int = 0
    acknowledged: bool = False
    last_sent_s: float = -math.inf
    retry_after_s: float = -math.inf


@dataclass
class BidRound:
    round_id: int
    target_id: str
    asked: set[int]
    deadline_s: float
    bids: dict[int, Bid] = field(default_factory=dict)


class CentralNode:
    def __init__(self, config: CentralConfig, keys: Keys) -> None:
        self.config = config
        self.keys = keys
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
                target.status, target.vehicle_id = "pending", 0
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
            self.targets[fix.object_id] = TargetRecord(
                fix.object_id, fix.x_m, fix.y_m, seen_ns=frame.capture_ns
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
        if task is None or state.task_id != task.target_id:
            return
        task.acknowledged = True
        if state.mode == Mode.ARRIVED:
            task.status, task.reached_ns = "reached", state.header.stamp_ns
            record.task_id = ""
            _LOG.info(
                "target %s reached by vehicle %d at t=%.2f s",
                task.target_id,
                state.vehicle_id,
                task.reached_ns / 1e9,
            )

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
        costs: dict[int, BidCost] = {}
        for vehicle_id, bid in current.bids.items():
            for cost in bid.costs:
                if bid.available and cost.target_id == target.target_id:
                    costs[vehicle_id] = cost
        still_free = set(self.free_vehicles())
        winner = closest_unit(
            {
                v: (c.path_length_m if c.reachable else None)
                for v, c in costs.items()
                if v in still_free
            }
        )
        out: list[tuple[str, Any]] = []
        if winner is None:
            target.status, target.retry_after_s = "pending", now_s + self.config.bid_deadline_s
            _LOG.warning("no free vehicle can reach target %s yet", target.target_id)
        else:
            target.status, target.vehicle_id = "assigned", winner
            target.command_id, target.acknowledged = self._next_command, False
            self._next_command += 1
            self.vehicles[winner].task_id = target.target_id
            _LOG.info(
                "target %s -> vehicle %d (bids %s)",
                target.target_id,
                winner,
                {v: round(c.path_length_m, 3) for v, c in costs.items()},
            )
            out += self._send_goto(now_s, target)
        key = self.keys.assignment
        out.append(
            (
                key,
                Assignment(
                    header=self.stamper.header(key, self.sim_ns),
                    round_id=current.round_id,
                    target_id=target.target_id,
                    vehicle_id=winner or 0,
                    bids=costs,
                    free_vehicles=tuple(sorted(current.asked)),
                ),
            )
        )
        return out

    def _send_goto(self, now_s: float, target: TargetRecord) -> list[tuple[str, Any]]:
        target.last_sent_s = now_s
        key = self.keys.command(target.vehicle_id)
        return [
            (
                key,
                GoTo(
                    header=self.stamper.header(key, self.sim_ns),
                    vehicle_id=target.vehicle_id,
                    command_id=target.command_id,
                    target_id=target.target_id,
                    x_m=target.x_m,
                    y_m=target.y_m,
                ),
            )
        ]

    def _resend(self, now_s: float) -> list[tuple[str, Any]]:
        out: list[tuple[str, Any]] = []
        for target in self.targets.values():
            if (
                target.status == "assigned"
                and not target.acknowledged
                and now_s - target.last_sent_s >= self.config.command_retry_s
            ):
                out += self._send_goto(now_s, target)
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
