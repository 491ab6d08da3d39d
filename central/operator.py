"""Central's operator desk: run-time targets (add, remove) and vehicle orders (hold, land,
resume, release, drive), each checked, applied once, logged with its sender and listed in
status.

The desk keeps what only the operator decides: which vehicles it withholds from allocation
("hold": stopped, keeping its task; "land": landed, its targets given back to the others;
"drive": driven by hand, `swarm drive`, its targets given back too),
and the log of requests. It acts on central's registry (the records it is given) and through
the node's own command functions (OperatorHooks), so that a command from the operator travels
and is acknowledged like any other. No transport, no clock: now_s and sim_ns are passed in.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from central.registry import TargetRecord, TargetStatus, VehicleRecord
from messages.central import AddTarget
from messages.command import Drive, Hold, Land, Release
from messages.header import Header
from messages.operator import OperatorRecord, RemoveTarget, VehicleAction, VehicleOrder

_LOG = logging.getLogger("zenswarm.central")
LOG_KEPT = 20  # requests listed in central's status
SEEN_KEPT = 1000  # (sender, seq) pairs remembered to apply a resent request once

Out = list[tuple[str, Any]]
Order = type[Hold] | type[Land] | type[Release] | type[Drive]


@dataclass(frozen=True)
class OperatorHooks:
    """The node's functions the desk acts through.

    order(now_s, record, kind): command the vehicle Hold, Land, Release or Drive (resent until
        acked).
    command_plan(now_s, record, plan, arrive_at_ns): command it to follow `plan` (target ids).
    lose(record, why): take the vehicle's targets back for the others (they wait again).
    cancel_round(target_id): drop the open bidding round if it names this target.
    is_free(x_m, y_m): False off the map or inside an inflated obstacle (None: no map).
    """

    order: Callable[[float, VehicleRecord, Order], Out]
    command_plan: Callable[[float, VehicleRecord, list[str], int], Out]
    lose: Callable[[VehicleRecord, str], None]
    cancel_round: Callable[[str], None]
    is_free: Callable[[float, float], bool] | None = None


class Refused(Exception):
    """A request central does not apply; the message says why, to the operator."""


class OperatorDesk:
    def __init__(
        self,
        vehicles: Mapping[int, VehicleRecord],
        targets: dict[str, TargetRecord],
        hooks: OperatorHooks,
        scenario_target_ids: frozenset[str] = frozenset(),
    ) -> None:
        """scenario_target_ids: the scenario's targets, seen by the camera or still to be:
        an operator's target may not take one of their ids."""
        self.vehicles = vehicles
        self.scenario_target_ids = scenario_target_ids
        self.targets = targets
        self.hooks = hooks
        self.withheld: dict[int, VehicleAction] = {}  # vehicle -> "hold" | "land" | "drive"
        self.log: list[OperatorRecord] = []
        self._seen: deque[tuple[str, int]] = deque(maxlen=SEEN_KEPT)

    # -- what the allocation asks ----------------------------------------------------------
    def withholds(self, vehicle_id: int) -> bool:
        """The operator keeps this vehicle out of allocation (held, landed or driven)."""
        return vehicle_id in self.withheld

    def reserves(self, target: TargetRecord) -> bool:
        """The target is kept by a held vehicle: no other allocation may take it."""
        return any(v in self.withheld for v in target.vehicle_ids)

    # -- requests --------------------------------------------------------------------------
    def add_target(self, message: AddTarget, sim_ns: int) -> bool:
        """Take an operator's target like one the camera found; True when it was added."""
        what = f"add target {message.target_id} at ({message.x_m:g}, {message.y_m:g})"
        return self._apply(message.header, what, sim_ns, lambda: self._add(message, sim_ns))

    def remove_target(self, now_s: float, message: RemoveTarget, sim_ns: int) -> Out:
        """Drop a target for good: revoke it from its units (a free one is released)."""
        out: Out = []

        def remove() -> None:
            out.extend(self._remove(now_s, message.target_id))

        self._apply(message.header, f"remove target {message.target_id}", sim_ns, remove)
        return out

    def order(self, now_s: float, message: VehicleOrder, sim_ns: int) -> Out:
        """Hold, land, resume, release or drive the named vehicles (none named: every live
        one; drive: exactly one)."""
        named = " ".join(map(str, message.vehicle_ids)) or "--all"
        out: Out = []

        def act() -> None:
            out.extend(self._order(now_s, message, sim_ns))

        self._apply(message.header, f"{message.action} {named}", sim_ns, act)
        return out

    def request(self, header: Header, what: str, sim_ns: int, action: Callable[[], Any]) -> bool:
        """Another desk's request (the geofence's): applied once, logged and listed like
        these; `action` raises Refused to refuse it. True when it was applied."""
        return self._apply(header, what, sim_ns, action)

    def _apply(self, header: Header, what: str, sim_ns: int, action: Callable[[], Any]) -> bool:
        """Run `action` once per request (seq > 0 names it), log and list the outcome."""
        request = (header.sender, header.seq)
        if header.seq > 0:
            if request in self._seen:
                return False
            self._seen.append(request)
        try:
            action()
        except Refused as refusal:
            _LOG.warning("operator (%s): %s refused: %s", header.sender, what, refusal)
            self._note(
                OperatorRecord(**self._who(header, sim_ns), request=what, refused=str(refusal))
            )
            return False
        _LOG.info("operator (%s): %s", header.sender, what)
        self._note(OperatorRecord(**self._who(header, sim_ns), request=what))
        return True

    @staticmethod
    def _who(header: Header, sim_ns: int) -> dict[str, Any]:
        return {"sender": header.sender, "seq": header.seq, "stamp_ns": sim_ns}

    def _note(self, record: OperatorRecord) -> None:
        self.log.append(record)
        del self.log[:-LOG_KEPT]

    # -- targets ---------------------------------------------------------------------------
    def _add(self, message: AddTarget, sim_ns: int) -> None:
        existing = self.targets.get(message.target_id)
        if existing is not None:
            raise Refused(f"a target {message.target_id} exists already ({existing.status})")
        if message.target_id in self.scenario_target_ids:
            raise Refused(f"{message.target_id} is the id of a target of the scenario")
        x_m, y_m = message.x_m, message.y_m
        if not (math.isfinite(x_m) and math.isfinite(y_m)):
            raise Refused("its position is not finite")
        if self.hooks.is_free is not None and not self.hooks.is_free(x_m, y_m):
            raise Refused(f"({x_m:g}, {y_m:g}) is off the map or inside an (inflated) obstacle")
        named = tuple(message.for_vehicles)
        unknown = sorted(set(named) - set(self.vehicles))
        if unknown:
            raise Refused(f"vehicles {unknown} are not in the fleet ({self._known()})")
        units = message.units or max(1, len(named))
        if named and units != len(named):
            raise Refused(f"units = {units} but it names {len(named)} vehicles: they must agree")
        live = [v for v, r in self.vehicles.items() if r.alive]
        if units > len(live):
            raise Refused(f"a rendezvous of {units} units, but {len(live)} vehicles are alive")
        self.targets[message.target_id] = TargetRecord(
            message.target_id, x_m, y_m, sim_ns, units=units, for_vehicles=named, z_m=message.z_m
        )

    def _remove(self, now_s: float, target_id: str) -> Out:
        target = self.targets.get(target_id)
        if target is None:
            known = ", ".join(sorted(self.targets)) or "none"
            raise Refused(f"central has no target {target_id} (its targets: {known})")
        if target.status is TargetStatus.REMOVED:
            raise Refused(f"target {target_id} is removed already")
        if target.status is TargetStatus.REACHED:
            raise Refused(f"target {target_id} was reached at t={target.reached_ns / 1e9:.1f} s")
        self.hooks.cancel_round(target_id)
        out: Out = []
        for vehicle_id in target.vehicle_ids:
            record = self.vehicles[vehicle_id]
            plan = [t for t in record.plan if t != target_id]
            if self.withholds(vehicle_id):
                record.plan = plan  # it stays held; resume finds the rest
            else:
                out += self.hooks.command_plan(now_s, record, plan, 0)
        target.status, target.vehicle_ids = TargetStatus.REMOVED, []
        target.arrive_at_ns, target.arrived_ns, target.slots_xy = {}, {}, {}
        return out

    # -- vehicles --------------------------------------------------------------------------
    def _order(self, now_s: float, message: VehicleOrder, sim_ns: int) -> Out:
        chosen = self._chosen(message.vehicle_ids)
        act = {
            "hold": self._hold,
            "land": self._land,
            "resume": self._resume,
            "release": self._release,
            "drive": self._drive,
        }[message.action]
        if message.action == "drive" and len(message.vehicle_ids) != 1:
            raise Refused("drive names exactly one vehicle")
        if message.action == "resume" and not message.vehicle_ids:
            chosen = [v for v in chosen if v in self.withheld]  # --all: the held ones
            if not chosen:
                raise Refused("no vehicle is held or landed by the operator")
        problems = [p for p in (self._cannot(message.action, v) for v in chosen) if p]
        if problems:
            raise Refused("; ".join(problems))
        out: Out = []
        for vehicle_id in chosen:
            out += act(now_s, self.vehicles[vehicle_id], sim_ns, message.header.sender)
        return out

    def _chosen(self, vehicle_ids: tuple[int, ...]) -> list[int]:
        if not vehicle_ids:
            live = sorted(v for v, r in self.vehicles.items() if r.alive)
            if not live:
                raise Refused("no vehicle is alive")
            return live
        unknown = sorted(set(vehicle_ids) - set(self.vehicles))
        if unknown:
            raise Refused(f"vehicles {unknown} are not in the fleet ({self._known()})")
        dead = sorted(v for v in vehicle_ids if not self.vehicles[v].alive)
        if dead:
            raise Refused(f"vehicles {dead} are not alive")
        return sorted(set(vehicle_ids))

    def _cannot(self, action: str, vehicle_id: int) -> str | None:
        held = self.withheld.get(vehicle_id)
        if action == "hold" and held == "land":
            return f"vehicle {vehicle_id} is landed: resume or release it first"
        if action == "drive" and held == "land":
            return f"vehicle {vehicle_id} is landed: release it first"
        if action == "resume" and held is None:
            return f"vehicle {vehicle_id} is not held: nothing to resume"
        return None

    def _hold(self, now_s: float, record: VehicleRecord, _sim_ns: int, _by: str) -> Out:
        self.withheld[record.vehicle_id] = "hold"
        return self.hooks.order(now_s, record, Hold)

    def _land(self, now_s: float, record: VehicleRecord, _sim_ns: int, by: str) -> Out:
        self.withheld[record.vehicle_id] = "land"
        self.hooks.lose(record, f"landed by the operator ({by})")
        return self.hooks.order(now_s, record, Land)

    def _resume(self, now_s: float, record: VehicleRecord, sim_ns: int, _by: str) -> Out:
        """A held vehicle with a task goes on with it; otherwise it is released."""
        held = self.withheld.pop(record.vehicle_id)
        plan = [t for t in record.plan if self.targets[t].status is TargetStatus.ASSIGNED]
        if held != "hold" or not plan:
            record.plan = []
            return self.hooks.order(now_s, record, Release)
        arrive_at_ns = self.targets[plan[0]].arrive_at_ns.get(record.vehicle_id, 0)
        record.plan = []  # so that the plan is commanded again, not taken as unchanged
        return self.hooks.command_plan(
            now_s, record, plan, arrive_at_ns if arrive_at_ns > sim_ns else 0
        )

    def _release(self, now_s: float, record: VehicleRecord, _sim_ns: int, by: str) -> Out:
        """Back to allocation: its task (if any) goes back to the pool, and it stands free."""
        self.withheld.pop(record.vehicle_id, None)
        if record.plan:
            self.hooks.lose(record, f"released by the operator ({by})")
        return self.hooks.order(now_s, record, Release)

    def _drive(self, now_s: float, record: VehicleRecord, _sim_ns: int, by: str) -> Out:
        """By hand (`swarm drive`): its task (if any) goes back to the pool, and central
        leaves it out of allocation until a release or resume."""
        self.withheld[record.vehicle_id] = "drive"
        if record.plan:
            self.hooks.lose(record, f"driven by the operator ({by})")
        return self.hooks.order(now_s, record, Drive)

    def _known(self) -> str:
        return "its vehicles: " + (", ".join(map(str, sorted(self.vehicles))) or "none")
