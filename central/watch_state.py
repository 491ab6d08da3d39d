"""What `swarm watch` knows of a running swarm, kept from its messages, and the Snapshot that
central/watch_view.py draws from it. Pure: no transport, no clock.

The vehicles' own streams are newest-wins per vehicle (their states, health, planned paths:
a path is published when planned, so a watch started later shows a vehicle's path from its
next plan on), and a free agent is where some vehicle's detection sensor saw it last.
Central's status gives the registry (alive, the operator's orders), the targets, the units'
surveillance zones and the warnings; a vehicle whose state has not come yet is drawn where
central last saw it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from central.watch_frame import FrameInfo
from central.watch_view import (
    BoxView,
    FreeAgentView,
    Snapshot,
    TargetView,
    VehicleView,
    ZoneView,
)
from messages.central import CentralStatus, VehicleEntry
from messages.scenario import Scenario
from messages.sightings import Sightings, TargetSighting
from messages.vehicle import Health, PathPlan, VehicleState
from messages.zone import zone_cells

NS = 1_000_000_000


@dataclass
class WatchState:
    """The newest of everything the watch reads; `take` files one decoded message."""

    scenario: Scenario
    states: dict[int, VehicleState] = field(default_factory=dict)
    health: dict[int, Health] = field(default_factory=dict)
    paths: dict[int, PathPlan] = field(default_factory=dict)
    sightings: dict[str, TargetSighting] = field(default_factory=dict)  # newest per free agent
    status: CentralStatus | None = None
    ignored: int = 0  # messages and zones the watch does not show

    def take(self, message: Any) -> None:
        match message:
            case VehicleState(vehicle_id=vid):
                self.states[vid] = _newer(self.states.get(vid), message)
            case Health(vehicle_id=vid):
                self.health[vid] = _newer(self.health.get(vid), message)
            case PathPlan(vehicle_id=vid):
                self.paths[vid] = _newer(self.paths.get(vid), message)
            case Sightings(vehicle_id=vid):
                for seen in message.sightings:
                    key = seen.target_id or f"?{vid}"  # a sensor that cannot tell them apart
                    old = self.sightings.get(key)
                    if old is None or seen.stamp_ns >= old.stamp_ns:
                        self.sightings[key] = seen
            case _:
                self.ignored += 1

    def zones(self) -> tuple[ZoneView, ...]:
        """The units' zones in central's status; one whose runs do not cover its grid is not
        drawn (counted in `ignored`)."""
        views = []
        for zone in self.status.zones if self.status else ():
            try:
                cells = tuple(zone_cells(zone.zone_runs, zone.rows * zone.cols))
            except ValueError:
                self.ignored += 1
                continue
            views.append(ZoneView(zone.vehicle_id, zone.rows, zone.cols, zone.cell_m, cells))
        return tuple(views)

    def snapshot(self) -> Snapshot:
        world = self.scenario.map
        boxes = tuple(
            BoxView(b.xmin_m, b.ymin_m, b.xmax_m, b.ymax_m, b.known) for b in world.obstacles
        )
        targets = tuple(
            TargetView(t.target_id, t.x_m, t.y_m, t.status, t.vehicle_id)
            for t in (self.status.targets if self.status else ())
        )
        return Snapshot(
            width_m=world.width_m,
            height_m=world.height_m,
            boxes=boxes,
            vehicles=tuple(self._vehicle(vid) for vid in self.vehicle_ids()),
            targets=targets,
            paths={vid: p.points_xy for vid, p in self.paths.items()},
            zones=self.zones(),
            free_agents=self.free_agents(),
        )

    def now_ns(self) -> int:
        """The newest sim time the watch knows: central's status or a vehicle's state."""
        stamps = [s.header.stamp_ns for s in self.states.values()]
        stamps += [self.status.header.stamp_ns] if self.status else []
        return max(stamps, default=0)

    def free_agents(self) -> tuple[FreeAgentView, ...]:
        now_ns = self.now_ns()
        return tuple(
            FreeAgentView(key, s.x_m, s.y_m, max(0.0, (now_ns - s.stamp_ns) / NS))
            for key, s in sorted(self.sightings.items())
        )

    def vehicle_ids(self) -> list[int]:
        listed = {v.vehicle_id for v in self.status.vehicles} if self.status else set()
        return sorted(listed | set(self.states))

    def _vehicle(self, vid: int) -> VehicleView:
        entry = _entry(self.status, vid)
        state, health = self.states.get(vid), self.health.get(vid)
        level = health.level if health else (entry.health if entry else None)
        common: dict[str, Any] = {
            "alive": entry.alive if entry else True,
            "operator": entry.operator if entry else "",
            "faults": health.fault_codes if health else (),
        }
        if level is not None:
            common["health"] = level
        if state is not None:
            return VehicleView(
                vid, state.x_m, state.y_m, state.yaw_rad, mode=state.mode.value,
                task_id=state.task_id, stamp_s=state.header.stamp_ns / NS,
                position_std_m=state.position_std_m, **common,
            )  # fmt: skip
        assert entry is not None  # vehicle_ids() lists only vehicles with one or the other
        return VehicleView(
            vid, entry.x_m, entry.y_m, entry.yaw_rad, mode=entry.mode.value,
            task_id=entry.task_id, **common,
        )  # fmt: skip

    def info(self, notes: tuple[str, ...] = ()) -> FrameInfo:
        """The frame's header and notes: central's sim time and coordination, its warnings,
        a silent sim, then the watch's own notes."""
        status = self.status
        if status is None:
            return FrameInfo(notes=notes)
        coordination = status.mode + (f" ({status.objective})" if status.objective else "")
        silent = (
            (f"the sim's clock is SILENT for {status.sim_silent_s:.1f} s",)
            if status.sim_silent_s
            else ()
        )
        return FrameInfo(
            sim_time_s=status.header.stamp_ns / NS,
            coordination=coordination,
            notes=(*status.warnings, *silent, *notes),
        )


def _newer(old: Any, new: Any) -> Any:
    """The newer of two samples of one stream, by stamp (a late one does not go back)."""
    return new if old is None or new.header.stamp_ns >= old.header.stamp_ns else old


def _entry(status: CentralStatus | None, vid: int) -> VehicleEntry | None:
    for entry in status.vehicles if status else ():
        if entry.vehicle_id == vid:
            return entry
    return None


def has_every_state(state: WatchState) -> bool:
    """Central has answered and every vehicle of the scenario that central has not lost has
    sent a state."""
    if state.status is None:
        return False
    lost = {v.vehicle_id for v in state.status.vehicles if not v.alive}
    return all(v.id in state.states for v in state.scenario.vehicles if v.id not in lost)
