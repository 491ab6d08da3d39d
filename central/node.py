"""Central as a message handler: it routes each input to the part that owns it.

`CentralNode.handle(now_s, message)` and `CentralNode.tick(now_s)` return (key, message) pairs
to publish. `now_s` is central's clock, used only for deadlines and retries: sim time in
lockstep (from the sim's ticks, so that a seed reproduces a run), the host's monotonic clock
otherwise (central/process.py chooses). No Zenoh here.

The parts, each a module: the registry and shared board (central/registry.py), bidding
rounds (central/rounds.py), decisions (central/decide.py), commands and their acks
(central/commands.py), the health policy (central/health_policy.py), the operator's desk
(central/operator.py), and the journal that a restarted central rebuilds from
(central/journal.py). A unit reports the targets it reached in its state (visited_ids).
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import msgspec
import numpy as np

from central.allocate import euclidean_matrix
from central.commands import Commands, Out
from central.config import CentralConfig
from central.decide import Decider, DecideSettings
from central.fence_desk import FenceDesk
from central.follow_policy import FollowPolicy
from central.health_policy import HealthPolicy
from central.homing import Homing
from central.journal import FleetRow, Snapshot, TargetRow, VehicleRow
from central.operator import OperatorDesk, OperatorHooks
from central.patrols import Patrols, zone_entries
from central.registry import (
    BidRound,
    Board,
    Point,
    TargetRecord,
    TargetStatus,
    VehicleRecord,
    build_status,
)
from central.rounds import Rounds
from central.stall import StallWatch
from central.surveillance.policy import SurveillancePolicy
from messages.central import AddTarget, CentralStatus, SetMode
from messages.command import Land, Release
from messages.fence import SetGeofence
from messages.header import Stamper
from messages.keys import Keys
from messages.operator import RemoveTarget, VehicleOrder
from messages.scenario import TargetSpec
from messages.sightings import Sightings
from messages.sim import CameraFrame
from messages.vehicle import Bid, Health, Mode, VehicleState

_LOG = logging.getLogger("zenswarm.central")


class CentralNode:
    """targets: the scenario's target specs (rendezvous sizes, named vehicles), by id.
    priorities: vehicle id -> priority for staggered arrivals. between: path lengths between
    points on central's map (default: straight lines). slot_spacing_m: how far apart (centre
    to centre, m) the units of a rendezvous stand around its target (0: on the target).
    is_free(x_m, y_m): False inside an inflated obstacle of central's map (slots avoid it).
    surveillance: the area-division policy ([central] surveillance; central/patrols.py)."""

    def __init__(
        self,
        config: CentralConfig,
        keys: Keys,
        targets: Sequence[TargetSpec] = (),
        priorities: Mapping[int, int] | None = None,
        between: Callable[[Sequence[Point]], np.ndarray] = euclidean_matrix,
        ranges_m: Mapping[int, float] | None = None,
        slot_spacing_m: float = 0.0,
        is_free: Callable[[float, float], bool] | None = None,
        approach: Callable[[Point, Point], Point] | None = None,
        follow: FollowPolicy | None = None,
        surveillance: SurveillancePolicy | None = None,
        map_size_m: tuple[float, float] = (math.inf, math.inf),
    ) -> None:
        self.config, self.keys = config, keys
        self.follow = follow  # free agents: tracks and followers (central/follow_policy.py)
        self.board = Board(config.mode, config.objective)
        self.sightings_heard: Counter[int] = Counter()  # by vehicle; tracking is issue 12's
        self.homing = Homing(config.return_to_base, dict(ranges_m or {}))
        self.target_specs = {t.id: t for t in targets}
        self.stamper = Stamper("central/0")
        self.commands = Commands(
            self.board, keys, self.stamper, self.homing, config.command_retry_s
        )
        self.health_policy = HealthPolicy(self.board, self.commands, config.state_timeout_s)
        self.stall = StallWatch(self.board, self.commands, config.stall_s, config.stall_progress_m)
        self.rounds = Rounds(
            self.board,
            keys,
            self.stamper,
            config.bid_deadline_s,
            lambda v: self.operator.withholds(v),
            lambda t: self.operator.reserves(t),
        )
        settings = DecideSettings(
            config.bid_deadline_s,
            config.rendezvous_margin_s,
            priorities or {},
            between,
            slot_spacing_m,
            is_free,
            approach,
        )
        self.decider = Decider(
            self.board, keys, self.stamper, self.rounds, self.commands, self.homing, settings
        )
        hooks = OperatorHooks(
            self.commands.order,
            self.commands.plan,
            self.health_policy.lose,
            self.rounds.cancel,
            is_free,
        )
        self.operator = OperatorDesk(  # central/operator.py
            self.board.vehicles, self.board.targets, hooks, frozenset(self.target_specs)
        )
        self.fence = FenceDesk(keys, self.stamper, *map_size_m)  # `swarm fence`
        self.patrols = (  # [central] surveillance: central/patrols.py
            Patrols(
                surveillance,
                self.board,
                self.commands,
                self.free_vehicles,
                self.rounds.followers,
                lambda: follow is not None and follow.reaction == "zones",
            )
            if surveillance is not None
            else None
        )
        if follow is not None and surveillance is not None:
            follow.zones = lambda: surveillance.zones  # reaction "zones" follows the division
        self.settling: set[int] = set()  # after a restart: journaled vehicles not heard yet
        self.settle_until_s: float | None = None
        self.settle_s = 0.0

    # -- what the shell, the tests and the status read -------------------------------------
    @property
    def vehicles(self) -> dict[int, VehicleRecord]:
        return self.board.vehicles

    @property
    def targets(self) -> dict[str, TargetRecord]:
        return self.board.targets

    @property
    def round(self) -> BidRound | None:
        return self.board.round

    @property
    def mode(self) -> str:
        return self.board.mode

    @property
    def objective(self) -> str:
        return self.board.objective

    @property
    def sim_ns(self) -> int:
        return self.board.sim_ns

    @property
    def warnings(self) -> list[str]:
        return self.board.warnings

    def warn(self, text: str) -> None:
        self.board.warn(text)

    def has_pending(self) -> bool:
        return self.board.has_pending()

    def free_vehicles(self) -> list[int]:
        return self.rounds.free_vehicles()

    # -- inputs ----------------------------------------------------------------------------
    def on_alive(self, vehicle_id: int, alive: bool) -> None:
        """A vehicle's liveliness token came or went; a vanished vehicle's targets go back."""
        record = self.board.vehicle(vehicle_id)
        record.alive = alive
        self.board.dirty = True
        if not alive:
            self.health_policy.lose(record, "its liveliness token is gone")

    def handle(self, now_s: float, message: Any) -> Out:
        board = self.board
        match message:
            case CameraFrame():
                board.sim_ns = max(board.sim_ns, message.capture_ns)
                self._on_camera(message)
                if self.follow is not None:
                    self.follow.on_camera(message)
            case VehicleState():  # its stamp never moves the clock: only the sim's camera does
                self._on_state(message)
                self.homing.note_position(message.vehicle_id, (message.x_m, message.y_m))
                if self.homing.reached_home(message.vehicle_id, message.visited_ids):
                    record = board.vehicles[message.vehicle_id]
                    return self.commands.order(now_s, record, Land) + self.tick(now_s)
            case Bid():
                self.rounds.on_bid(message)
            case Sightings():
                self.sightings_heard[message.vehicle_id] += 1
                if self.follow is not None:
                    self.follow.on_sightings(message)
            case Health():
                return self.health_policy.on_health(now_s, message) + self.tick(now_s)
            case AddTarget():
                board.dirty |= self.operator.add_target(message, board.sim_ns)
            case RemoveTarget():
                out = self.operator.remove_target(now_s, message, board.sim_ns)
                board.dirty = True
                return out + self.tick(now_s)
            case VehicleOrder():
                out = self.operator.order(now_s, message, board.sim_ns)
                board.dirty = True
                return out + self.tick(now_s)
            case SetGeofence():
                self.fence.set(message, self.operator, board.vehicles, board.sim_ns)
            case SetMode():
                _LOG.info(
                    "mode %s, objective %s (was %s, %s)",
                    message.mode,
                    message.objective,
                    board.mode,
                    board.objective,
                )
                board.mode, board.objective, board.dirty = message.mode, message.objective, True
                if message.reaction is not None:
                    self._set_reaction(message.reaction)
        return self.tick(now_s)

    def _set_reaction(self, reaction: str) -> None:
        """Switch the reaction to free agents (SetMode.reaction), or warn why not."""
        follow = self.follow
        if follow is None:
            self.board.warn(f"reaction {reaction} refused: central has no map to follow on")
        elif reaction == "zones" and self.patrols is None:
            self.board.warn("reaction zones refused: it needs [central] surveillance = true")
        elif reaction != follow.reaction:
            _LOG.info("reaction %s (was %s)", reaction, follow.reaction)
            follow.reaction = reaction

    def _on_camera(self, frame: CameraFrame) -> None:
        for fix in frame.fixes:
            if fix.object_kind != "target" or fix.object_id in self.board.targets:
                continue
            spec = self.target_specs.get(fix.object_id)
            self.board.targets[fix.object_id] = TargetRecord(
                fix.object_id,
                fix.x_m,
                fix.y_m,
                frame.capture_ns,
                units=spec.units if spec else 1,
                stagger_s=spec.stagger_s if spec else 0.0,
                for_vehicles=spec.for_vehicles if spec else (),
            )
            self.board.dirty = True
            _LOG.info(
                "new target %s at (%.2f, %.2f) t=%.2f s",
                fix.object_id,
                fix.x_m,
                fix.y_m,
                frame.capture_ns / 1e9,
            )

    def _on_state(self, state: VehicleState) -> None:
        record = self.board.vehicle(state.vehicle_id)
        record.state = state
        record.last_state_ns = max(record.last_state_ns, state.header.stamp_ns)
        self.commands.note_acked(state.last_command_id)  # ids continue above any it applied
        command_id = getattr(record.command, "command_id", -1)
        if state.last_command_id >= command_id:
            record.acknowledged = True
        if record.revoked and record.revoke_id is not None:
            if state.last_command_id >= record.revoke_id:
                record.revoked, record.revoke_id = False, None  # told: free for new work
                self.board.dirty = True
        for target_id in state.visited_ids:
            if target_id in record.plan:
                record.plan.remove(target_id)
                self._on_arrival(self.board.targets[target_id], state)
        if not record.plan and self.board.has_pending():
            self.board.dirty = True

    def _on_arrival(self, target: TargetRecord, state: VehicleState) -> None:
        target.arrived_ns[state.vehicle_id] = state.header.stamp_ns
        if set(target.arrived_ns) >= set(target.vehicle_ids):
            target.status, target.reached_ns = TargetStatus.REACHED, max(target.arrived_ns.values())
            _LOG.info("target %s reached at t=%.2f s", target.target_id, target.reached_ns / 1e9)

    # -- the loop --------------------------------------------------------------------------
    def tick(self, now_s: float) -> Out:
        """Close a bidding round that is complete or late, open the next, resend commands."""
        out: Out = []
        if self._settling(now_s):
            return self.commands.resend(now_s)
        self.health_policy.check_silence()
        out += self.stall.check(now_s)
        out += self._resynchronise(now_s)
        if self.follow is not None:  # before any round: a unit sent to follow is not free
            out += self.follow.tick(now_s, self.board, self.commands, self.free_vehicles())
        current = self.rounds.closing(now_s)
        if current is not None:
            out += self.decider.decide(now_s, current)
        if self.board.round is None:
            out += self.rounds.open(now_s)
        if self.patrols is not None:
            out += self.patrols.step(now_s)
        out += self.commands.resend(now_s)
        out += self.fence.send(now_s, self.board.sim_ns, self.board.vehicles)
        return out

    def _resynchronise(self, now_s: float) -> Out:
        """Vehicles whose idea of their task may be stale are told what it is.

        A revoked vehicle (its targets went to others while it was silent, frozen or cut
        off) gets a Release as soon as it is heard, and takes no new work until it has
        acknowledged it. A vehicle that holds on its own (central's loss made it stop, or it
        saw a gap in its own running) and that the operator does not hold gets its plan again,
        or a Release when it has none."""
        out: Out = []
        for record in sorted(self.board.vehicles.values(), key=lambda r: r.vehicle_id):
            heard = record.alive and record.state is not None and not record.silent
            if not heard or not record.acknowledged or record.state is None:
                continue
            if record.revoked and record.revoke_id is None:
                out += self.commands.order(now_s, record, Release)
            elif (
                record.state.mode is Mode.HOLDING
                and not record.revoked
                and not self.operator.withholds(record.vehicle_id)
            ):
                plan, record.plan = record.plan, []
                out += (
                    self.commands.plan(now_s, record, plan)
                    if plan
                    else self.commands.order(now_s, record, Release)
                )
        return out

    # -- restart ---------------------------------------------------------------------------
    def snapshot(self) -> Snapshot:
        """What the journal keeps (central/journal.py)."""
        board = self.board
        fleet = FleetRow(
            mode=board.mode,
            objective=board.objective,
            sim_ns=board.sim_ns,
            next_command_id=self.commands.next_command_id,
            next_round_id=self.rounds.next_round_id,
            homes=dict(self.homing.homes),
            awaited_homes=dict(self.homing.awaited),
            withheld=dict(self.operator.withheld),
            operator_log=tuple(self.operator.log),
        )
        targets = tuple(
            TargetRow(
                target_id=t.target_id,
                x_m=t.x_m,
                y_m=t.y_m,
                seen_ns=t.seen_ns,
                units=t.units,
                stagger_s=t.stagger_s,
                for_vehicles=tuple(t.for_vehicles),
                status=str(t.status),
                vehicle_ids=tuple(t.vehicle_ids),
                arrive_at_ns=dict(t.arrive_at_ns),
                arrived_ns=dict(t.arrived_ns),
                slots_xy=dict(t.slots_xy),
                reached_ns=t.reached_ns,
                z_m=t.z_m,
            )
            for t in sorted(board.targets.values(), key=lambda t: (t.seen_ns, t.target_id))
        )
        vehicles = tuple(
            VehicleRow(
                vehicle_id=v.vehicle_id,
                plan=tuple(v.plan),
                command=v.command,
                acknowledged=v.acknowledged,
                revoked=v.revoked,
            )
            for v in sorted(board.vehicles.values(), key=lambda v: v.vehicle_id)
        )
        return Snapshot(fleet=fleet, targets=targets, vehicles=vehicles)

    def restore(self, snapshot: Snapshot, settle_s: float) -> None:
        """Take up a journaled mission after a restart. Nothing is allocated until every
        journaled vehicle is heard again (liveliness and a state) or settle_s of central's
        clock pass; then the ones still missing lose their targets to the others. A target
        bid for when central stopped waits again; reached ones stay reached."""
        board, fleet = self.board, snapshot.fleet
        board.mode, board.objective, board.sim_ns = fleet.mode, fleet.objective, fleet.sim_ns
        self.commands.next_command_id = fleet.next_command_id
        self.rounds.next_round_id = fleet.next_round_id
        self.homing.homes.update(fleet.homes)
        self.homing.awaited.update(fleet.awaited_homes)
        self.operator.withheld.update(fleet.withheld)  # type: ignore[arg-type]
        self.operator.log[:] = list(fleet.operator_log)
        for row in snapshot.targets:
            status = TargetStatus(row.status)
            board.targets[row.target_id] = TargetRecord(
                row.target_id,
                row.x_m,
                row.y_m,
                row.seen_ns,
                units=row.units,
                stagger_s=row.stagger_s,
                for_vehicles=row.for_vehicles,
                status=TargetStatus.PENDING if status is TargetStatus.BIDDING else status,
                vehicle_ids=list(row.vehicle_ids),
                arrive_at_ns=dict(row.arrive_at_ns),
                arrived_ns=dict(row.arrived_ns),
                slots_xy=dict(row.slots_xy),
                reached_ns=row.reached_ns,
                z_m=row.z_m,
            )
        for unit in snapshot.vehicles:
            board.vehicles[unit.vehicle_id] = VehicleRecord(
                unit.vehicle_id,
                plan=list(unit.plan),
                command=unit.command,
                acknowledged=unit.acknowledged,
                revoked=unit.revoked,
            )
        self.settling = {unit.vehicle_id for unit in snapshot.vehicles}
        self.settle_s, self.settle_until_s = settle_s, None
        board.dirty = True
        _LOG.info(
            "restored %d targets, %d vehicles; commands from id %d",
            len(snapshot.targets),
            len(snapshot.vehicles),
            fleet.next_command_id,
        )

    def _settling(self, now_s: float) -> bool:
        """True while a restarted central still waits for its journaled vehicles."""
        if not self.settling:
            return False
        if self.settle_until_s is None or now_s < self.settle_until_s - self.settle_s:
            # the first call, or central's clock went back: in lockstep it ticks on host time
            # until the first TickBarrier, then on the sim's clock (process.py)
            self.settle_until_s = now_s + self.settle_s
        vehicles = self.board.vehicles
        missing = {v for v in self.settling if not (vehicles[v].alive and vehicles[v].state)}
        if missing and now_s < self.settle_until_s:
            return True
        self.settling = set()
        for vehicle_id in sorted(missing):
            self.health_policy.lose(vehicles[vehicle_id], "not back after central's restart")
        self.board.dirty = True
        _LOG.info("settled after the restart; missing vehicles: %s", sorted(missing) or "none")
        return False

    # -- status ----------------------------------------------------------------------------
    def status(self) -> CentralStatus:
        key = self.keys.central_status
        board = self.board
        status = build_status(
            self.stamper.header(key, board.sim_ns),
            board.vehicles,
            board.targets,
            board.mode,
            board.objective,
            board.warnings,
            self.operator.withheld,
            self.operator.log,
        )
        reaction = self.follow.reaction if self.follow is not None else ""
        zones = zone_entries(board.vehicles.values())
        return msgspec.structs.replace(
            status, reaction=reaction, zones=zones, fence_version=self.fence.version
        )
