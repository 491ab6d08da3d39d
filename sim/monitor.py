"""What `swarm up` watches: progress, the success condition, and the run's summary.

Fed with Truth, VehicleState and Assignment messages; judges with ground truth: a target is
reached when the unit assigned to it says it has arrived and is truly within reach_radius_m.
A run succeeds when every target is reached and no body touched another body, an obstacle or
the map's edge (the sim's true contacts, checked at every physics sub-step), and no body
centre entered a keep-out zone of the geofence (the sim's `fence_violations`, sim/fence.py).
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import msgspec

from messages.central import Assignment
from messages.command import Drive, Follow, FollowRoute, GoTo, Hold, Land, Patrol, Release
from messages.scenario import Scenario
from messages.sim import Truth
from messages.vehicle import Health, Mode, PathPlan, VehicleState
from sim.event_order import ordered_events
from sim.spotting import SpottingJudge
from sim.surveillance_trace import SurveillanceTrace

NS = 1e9
HISTORY_TICKS = 400  # truth kept to judge a late message at its own stamp (20 s at 20 Hz)
# a message stamped at most this far after the newest truth waits for the truth of its stamp
# (two threads' race: a tick or two); one further ahead is on another clock: judged at once
AHEAD_MAX_NS = 2_000_000_000
FINAL_MARGIN_S = 1.0  # the final estimate error: of the newest state this much before the end


@dataclass
class TargetProgress:
    target_id: str
    x_m: float
    y_m: float
    appeared_s: float | None = None
    truth_at_appearance: dict[int, tuple[float, float]] = field(default_factory=dict)
    busy_at_appearance: list[int] = field(default_factory=list)
    vehicle_id: int = 0
    vehicle_ids: list[int] = field(default_factory=list)
    scheduled_s: dict[int, float] = field(default_factory=dict)  # rendezvous arrival times
    slots_xy: dict[int, tuple[float, float]] = field(default_factory=dict)  # rendezvous slots
    arrivals_s: dict[int, float] = field(default_factory=dict)
    arrival_errors_m: dict[int, float] = field(default_factory=dict)
    bids_m: dict[int, float | None] = field(default_factory=dict)
    free_vehicles: list[int] = field(default_factory=list)
    reached_s: float | None = None
    reach_error_m: float | None = None
    path_length_m: float | None = None
    distance_at_assignment_m: float = 0.0
    travelled_m: float | None = None


class RunMonitor:
    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.radius_m = scenario.success.reach_radius_m
        self.spotting = SpottingJudge(scenario)  # surveillance: every free agent spotted
        self.surveillance = SurveillanceTrace()  # zones, free agents, following: for plots
        self.targets = {t.id: TargetProgress(t.id, t.x_m, t.y_m) for t in scenario.targets}
        self.truth: Truth | None = None
        self.states: dict[int, VehicleState] = {}
        self.travelled_m: dict[int, float] = {v.id: 0.0 for v in scenario.vehicles}
        self.events: list[str] = []
        self.assignments: list[Assignment] = []
        self.health: dict[int, Health] = {}
        self.health_events: list[dict[str, Any]] = []
        # traces for plots: vehicle -> [(t_s, x_m, y_m)], and planned paths [(t_s, points)]
        self.true_xy: dict[int, list[tuple[float, float, float]]] = {}
        self.estimated_xy: dict[int, list[tuple[float, float, float]]] = {}
        self.paths: dict[int, list[tuple[float, list[tuple[float, float]]]]] = {}
        self.vehicle_contacts: list[dict[str, Any]] = []
        self.vehicle_contact_count = 0
        # quadrotors: vehicle -> [(t_s, z_m)] true altitude, and the crashes
        self.true_z: dict[int, list[tuple[float, float]]] = {}
        self.flying = {v.id for v in scenario.vehicles if v.kind == "quadrotor"}
        self.crashes: list[dict[str, Any]] = []
        # commands seen on the bus: (vehicle, command id) -> sim s first seen; and the newest
        # command id each vehicle's state says it took (a command is acknowledged, or
        # superseded by a newer one that was, when the vehicle's id reaches it)
        self.commands_seen: dict[tuple[int, int], float] = {}
        self.acked_command_id: dict[int, int] = {}
        # real-time health: the sim's view of every agent's deadlines (the newest report) and
        # each agent's own (its newest Health), and who ever said it was overloaded
        self.sim_timing: dict[int, dict[str, Any]] = {}
        self.agent_timing: dict[int, dict[str, Any]] = {}
        self.overloaded: set[int] = set()
        # messages are judged at their own stamps, not at the newest truth heard (in lockstep
        # the same seed then gives the same summary, whatever the threads' timing)
        self._history_ns: deque[int] = deque(maxlen=HISTORY_TICKS)
        self._history: dict[int, tuple[dict[int, tuple[float, float]], dict[int, float]]] = {}
        self._state_errors: dict[int, deque[tuple[int, float]]] = {}
        self._ahead: list[VehicleState | Assignment] = []  # stamped after the newest truth

    @property
    def sim_time_s(self) -> float:
        return self.truth.sim_time_ns / NS if self.truth else 0.0

    def feed(self, message: Any) -> None:
        if isinstance(message, Health):
            self.agent_timing[message.vehicle_id] = {
                "ticks": message.ticks,
                "late_ticks": message.late_ticks,
                "latency_p50_ms": message.latency_p50_ms,
                "latency_p99_ms": message.latency_p99_ms,
            }
            if "overloaded" in message.fault_codes:
                self.overloaded.add(message.vehicle_id)
            last = self.health.get(message.vehicle_id)
            if last is None or (last.level, last.fault_codes) != (
                message.level,
                message.fault_codes,
            ):
                self.health[message.vehicle_id] = message
                self.health_events.append(
                    {
                        "t_s": message.header.stamp_ns / NS,
                        "vehicle_id": message.vehicle_id,
                        "level": message.level.value,
                        "fault_codes": list(message.fault_codes),
                    }
                )
                if message.level.value != "ok" or last is not None:
                    self.events.append(
                        f"{message.header.stamp_ns / NS:6.2f} s  vehicle {message.vehicle_id} "
                        f"health {message.level.value} {list(message.fault_codes)}"
                    )
        elif isinstance(message, PathPlan):
            self.paths.setdefault(message.vehicle_id, []).append(
                (message.header.stamp_ns / NS, [(p[0], p[1]) for p in message.points_xy])
            )
        elif isinstance(message, Truth):
            self._on_truth(message)
            self._judge_ahead()
        elif isinstance(message, VehicleState | Assignment):
            ahead_ns = message.header.stamp_ns - (self.truth.sim_time_ns if self.truth else 0)
            if self.truth is not None and 0 < ahead_ns <= AHEAD_MAX_NS:
                self._ahead.append(message)  # judged when the truth of its stamp is here
            else:
                self._judge(message)
        elif isinstance(
            message, GoTo | FollowRoute | Release | Hold | Land | Patrol | Follow | Drive
        ):
            self.commands_seen.setdefault((message.vehicle_id, message.command_id), self.sim_time_s)
            if isinstance(message, Patrol | Follow):
                self.surveillance.on_command(message)

    def _judge(self, message: VehicleState | Assignment) -> None:
        if isinstance(message, VehicleState):
            self._on_state(message)
        else:
            self._on_assignment(message)

    def _judge_ahead(self, everything: bool = False) -> None:
        """The states and assignments that came before the truth of their stamp, in the
        order they came, once it is here (everything: at the end, whatever is left)."""
        now_ns = self.truth.sim_time_ns if self.truth else 0
        due: list[VehicleState | Assignment] = []
        waiting: list[VehicleState | Assignment] = []
        for message in self._ahead:
            (due if everything or message.header.stamp_ns <= now_ns else waiting).append(message)
        self._ahead = waiting
        for message in due:
            self._judge(message)

    def _on_truth(self, truth: Truth) -> None:
        if self.truth is not None and truth.tick <= self.truth.tick:
            return
        previous = {p.vehicle_id: p for p in self.truth.vehicles} if self.truth else {}
        for pose in truth.vehicles:
            before = previous.get(pose.vehicle_id)
            if before is not None:
                self.travelled_m[pose.vehicle_id] = self.travelled_m.get(pose.vehicle_id, 0.0) + (
                    math.hypot(pose.x_m - before.x_m, pose.y_m - before.y_m)
                )
        self.truth = truth
        self.spotting.observe(truth)
        self.surveillance.on_truth(truth)
        if len(self._history_ns) == HISTORY_TICKS:
            self._history.pop(self._history_ns[0], None)
        self._history_ns.append(truth.sim_time_ns)
        self._history[truth.sim_time_ns] = (
            {p.vehicle_id: (p.x_m, p.y_m) for p in truth.vehicles},
            dict(self.travelled_m),
        )
        for timing in truth.timing:
            self.sim_timing[timing.vehicle_id] = msgspec.to_builtins(timing)
        self._on_contacts(truth)
        for pose in truth.vehicles:
            self.true_xy.setdefault(pose.vehicle_id, []).append(
                (truth.sim_time_ns / NS, pose.x_m, pose.y_m)
            )
            if pose.vehicle_id in self.flying:
                self.true_z.setdefault(pose.vehicle_id, []).append(
                    (truth.sim_time_ns / NS, pose.z_m)
                )
        for crash in truth.crashes[len(self.crashes) :]:
            self.events.append(
                f"{crash.at_s:6.2f} s  CRASH vehicle {crash.vehicle_id} "
                f"(touchdown {crash.touchdown_speed_mps:.2f} m/s)"
            )
            self.crashes.append(msgspec.to_builtins(crash))
        for target in truth.targets:
            progress = self.targets.get(target.target_id)
            if progress is not None and target.appeared and progress.appeared_s is None:
                progress.appeared_s = truth.sim_time_ns / NS
                progress.truth_at_appearance = {
                    p.vehicle_id: (p.x_m, p.y_m) for p in truth.vehicles
                }
                # busy with another target (in lockstep this target's own assignment can be
                # heard before the truth that shows it appear)
                progress.busy_at_appearance = sorted(
                    v
                    for t in self.targets.values()
                    if t is not progress
                    for v in t.vehicle_ids
                    if v not in t.arrivals_s
                )
                self.events.append(
                    f"{progress.appeared_s:6.2f} s  target {target.target_id} appears"
                )

    def _on_contacts(self, truth: Truth) -> None:
        """Vehicle-vehicle contacts: an event when one starts, the list kept up to date."""
        for contact in truth.vehicle_contacts[len(self.vehicle_contacts) :]:
            self.events.append(
                f"{contact.start_s:6.2f} s  CONTACT vehicles {contact.vehicle_a} and "
                f"{contact.vehicle_b}"
            )
        self.vehicle_contacts = [
            {
                "pair": [c.vehicle_a, c.vehicle_b],
                "t_s": c.start_s,
                "depth_m": c.depth_m,
                "ongoing": c.ongoing,
            }
            for c in truth.vehicle_contacts
        ]
        self.vehicle_contact_count = truth.vehicle_contact_count

    def _on_state(self, state: VehicleState) -> None:
        """Arrivals: each target in the vehicle's visited_ids that it was sent to."""
        self.states[state.vehicle_id] = state
        self.surveillance.on_state(state)
        acked = self.acked_command_id.get(state.vehicle_id, -1)
        self.acked_command_id[state.vehicle_id] = max(acked, state.last_command_id)
        self.estimated_xy.setdefault(state.vehicle_id, []).append(
            (state.header.stamp_ns / NS, state.x_m, state.y_m)
        )
        if self.truth is None:
            return
        pose = self._at(state.header.stamp_ns)[0].get(state.vehicle_id)
        if pose is not None:
            errors = self._state_errors.setdefault(state.vehicle_id, deque(maxlen=HISTORY_TICKS))
            errors.append((state.header.stamp_ns, math.dist(pose, (state.x_m, state.y_m))))
        for target_id in state.visited_ids:
            progress = self.targets.get(target_id)
            if (
                pose is None
                or progress is None
                or state.vehicle_id not in progress.vehicle_ids
                or state.vehicle_id in progress.arrivals_s
            ):
                continue
            goal_xy = progress.slots_xy.get(state.vehicle_id, (progress.x_m, progress.y_m))
            self._arrive(progress, state, math.dist(pose, goal_xy))

    def _arrive(self, progress: TargetProgress, state: VehicleState, error_m: float) -> None:
        arrived_s = state.header.stamp_ns / NS
        progress.arrivals_s[state.vehicle_id] = arrived_s
        progress.arrival_errors_m[state.vehicle_id] = error_m
        self.events.append(
            f"{arrived_s:6.2f} s  vehicle {state.vehicle_id} at target {progress.target_id} "
            f"(true error {error_m:.3f} m)"
        )
        if len(progress.arrivals_s) == len(progress.vehicle_ids):
            progress.reached_s = max(progress.arrivals_s.values())
            progress.reach_error_m = max(progress.arrival_errors_m.values())
            travelled = self._at(state.header.stamp_ns)[1]
            progress.travelled_m = (
                travelled.get(progress.vehicle_id, 0.0) - progress.distance_at_assignment_m
            )
            self.events.append(f"{progress.reached_s:6.2f} s  target {progress.target_id} reached")

    def _on_assignment(self, assignment: Assignment) -> None:
        self.assignments.append(assignment)
        routes = assignment.routes or (
            {assignment.vehicle_id: (assignment.target_id,)} if assignment.vehicle_id else {}
        )
        for route in routes.values():
            for target_id in route:
                progress = self.targets.get(target_id)
                if progress is None or progress.reached_s is not None:
                    continue
                units = [v for v, r in routes.items() if target_id in r]
                if progress.vehicle_ids != units:
                    progress.vehicle_ids = units
                    progress.vehicle_id = units[0]
                    travelled = self._at(assignment.header.stamp_ns)[1]
                    progress.distance_at_assignment_m = travelled.get(units[0], 0.0)
                progress.scheduled_s = {v: t / NS for v, t in assignment.arrivals_ns.items()}
                progress.slots_xy = {
                    v: xy for v, xy in assignment.slots_xy.items() if v in progress.vehicle_ids
                }
        first = self.targets.get(assignment.target_id)
        if first is not None and assignment.bids:
            first.free_vehicles = list(assignment.free_vehicles)
            first.bids_m = {
                v: (c.path_length_m if c.reachable else None) for v, c in assignment.bids.items()
            }
            first.path_length_m = first.bids_m.get(first.vehicle_id)
        self.events.append(
            f"{assignment.header.stamp_ns / NS:6.2f} s  {assignment.method}: "
            + ", ".join(f"{v}->{'/'.join(r)}" for v, r in sorted(routes.items()))
        )

    def _at(self, stamp_ns: int) -> tuple[dict[int, tuple[float, float]], dict[int, float]]:
        """True positions and distances travelled at the newest truth at or before stamp_ns
        (the oldest kept, or the newest heard, when there is none so old or so new)."""
        stamps = self._history_ns
        if not stamps:
            return {}, dict(self.travelled_m)
        index = bisect.bisect_right(stamps, stamp_ns) - 1
        return self._history[stamps[max(index, 0)]]

    def _final_error(self, vehicle_id: int) -> float | None:
        """The estimate error of the newest state stamped FINAL_MARGIN_S before the end: one
        that every run has heard by then (the very last may or may not have arrived)."""
        errors = self._state_errors.get(vehicle_id)
        if not errors:
            return None
        until_ns = self.truth.sim_time_ns - int(FINAL_MARGIN_S * NS) if self.truth else 0
        earlier = [e for stamp, e in errors if stamp <= until_ns]
        return earlier[-1] if earlier else errors[-1][1]

    # -- verdict ---------------------------------------------------------------------------
    def reached(self) -> list[TargetProgress]:
        return [
            t
            for t in self.targets.values()
            if t.reach_error_m is not None and t.reach_error_m <= self.radius_m
        ]

    @property
    def complete(self) -> bool:
        """Every target reached (the run can end); with central's return_to_base, also every
        vehicle that visited a stop truly back within reach_radius_m of its start (the sim's
        true pose) and landed there."""
        if len(self.reached()) != len(self.targets) or not self.spotting.complete:
            return False
        if not self.scenario.central.get("return_to_base", False):
            return True
        return all(
            self._truly_home(v) and s.mode == Mode.LANDED
            for v, s in self.states.items()
            if s.visited_ids
        )

    def _truly_home(self, vehicle_id: int) -> bool:
        """The vehicle's true pose is within reach_radius_m of where it started."""
        if self.truth is None:
            return False
        pose = next((p for p in self.truth.vehicles if p.vehicle_id == vehicle_id), None)
        start = next((v for v in self.scenario.vehicles if v.id == vehicle_id), None)
        if pose is None or start is None:
            return False
        return math.hypot(pose.x_m - start.x_m, pose.y_m - start.y_m) <= self.radius_m

    @property
    def safe(self) -> bool:
        """No contact of any kind so far: vehicle-vehicle, vehicle-obstacle, map edge; no
        quadrotor crashed; no true position inside a keep-out zone (the sim's count)."""
        collisions = self.truth.collisions if self.truth else 0
        fenced = self.truth.fence_violations if self.truth else 0
        no_contact = self.vehicle_contact_count == 0 and collisions == 0
        return no_contact and not self.crashes and not fenced

    @property
    def success(self) -> bool:
        return self.complete and self.safe

    @property
    def timed_out(self) -> bool:
        return self.sim_time_s >= self.scenario.success.time_limit_s

    def trace(self) -> dict[str, Any]:
        """Everything `swarm plot` draws: true, estimated and planned paths per vehicle."""
        return {
            "scenario": self.scenario.name,
            "obstacles": [
                [b.xmin_m, b.ymin_m, b.xmax_m, b.ymax_m, b.known]
                for b in self.scenario.map.obstacles
            ],
            "map": [self.scenario.map.width_m, self.scenario.map.height_m],
            "obstacle_heights": [b.height_m for b in self.scenario.map.obstacles],
            "targets": {t.target_id: [t.x_m, t.y_m] for t in self.targets.values()},
            "vehicle_contacts": self.vehicle_contacts,
            "geofence": msgspec.to_builtins(self.scenario.geofence),
            "vehicles": {
                str(v.id): {
                    "true": self.true_xy.get(v.id, []),
                    "estimated": self.estimated_xy.get(v.id, []),
                    "paths": self.paths.get(v.id, []),
                }
                | ({"altitude": self.true_z.get(v.id, [])} if v.id in self.flying else {})
                for v in self.scenario.vehicles
            },
        } | self.surveillance.trace()

    def command_counts(self) -> dict[str, Any]:
        """Commands seen on the bus, how many the vehicles' states acknowledged (or superseded
        with a newer acknowledged one), and the unacknowledged ones as [vehicle, command id]."""
        unacked = sorted(
            (v, c) for v, c in self.commands_seen if self.acked_command_id.get(v, -1) < c
        )
        return {
            "seen": len(self.commands_seen),
            "acked": len(self.commands_seen) - len(unacked),
            "unacked": [list(pair) for pair in unacked],
        }

    def summary(self) -> dict[str, Any]:
        self._judge_ahead(everything=True)
        final_errors = {v.id: self._final_error(v.id) for v in self.scenario.vehicles}
        return {
            "scenario": self.scenario.name,
            "success": self.success,
            "sim_time_s": self.sim_time_s,
            "late_ticks": self.truth.late_ticks if self.truth else 0,
            "collisions": self.truth.collisions if self.truth else 0,
            "vehicle_contacts": self.vehicle_contacts,
            "vehicle_contact_count": self.vehicle_contact_count,
            "crashes": self.crashes,
            "fence_violations": self.truth.fence_violations if self.truth else 0,
            "targets": [
                vars(t)
                | {"truth_at_appearance": {str(k): v for k, v in t.truth_at_appearance.items()}}
                for t in self.targets.values()
            ],
            "vehicles": [
                {
                    "vehicle_id": v.id,
                    "travelled_m": self.travelled_m.get(v.id, 0.0),
                    "final_estimate_error_m": final_errors[v.id],
                    "mode": self.states[v.id].mode.value if v.id in self.states else None,
                }
                for v in self.scenario.vehicles
            ],
            "events": ordered_events(self.events),
            "assignments": [msgspec.to_builtins(a) for a in self.assignments],
            "health_events": sorted(self.health_events, key=lambda e: (e["t_s"], e["vehicle_id"])),
            "commands": self.command_counts(),
            "realtime": self.realtime(),
        }

    def realtime(self) -> dict[str, Any]:
        """How the agents met their ticks' deadlines: as the sim measured it (late, missed,
        sensors-to-actuation latency), as each agent measured it (its Health), who said it was
        overloaded, and the vehicles that declared a critical fault."""
        critical = sorted({e["vehicle_id"] for e in self.health_events if e["level"] == "critical"})
        return {
            "by_sim": [self.sim_timing[v] for v in sorted(self.sim_timing)],
            "by_agent": {str(v): t for v, t in sorted(self.agent_timing.items())},
            "overloaded_vehicles": sorted(self.overloaded),
            "critical_vehicles": critical,
        }
