"""The 3D scene of a run as Foxglove scene entities (`foxglove.SceneUpdate`), for `swarm record`
(MCAP) and `swarm up --foxglove` (live): the map's floor and obstacles, each vehicle's body and
heading at its true pose (the sim's Truth; on real vehicles, with no sim, its own estimate)
coloured by its health, the targets coloured by
their status in central's registry, and the planned paths.

Frame "world": x east, y north, z up, metres (the scenario's frame). Entity ids are stable
("vehicle/3", "obstacle/0", "target/T1", "path/3") so that each update replaces the last.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    CylinderPrimitive,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from messages.central import CentralStatus
from messages.scenario import Scenario
from messages.sim import Truth
from messages.vehicle import Health, HealthLevel, PathPlan, VehicleState

FRAME = "world"
WALL_HEIGHT_M = 0.5  # a box with no height (a wall for every vehicle) is drawn this tall
FLOOR_THICKNESS_M = 0.01
GREY = Color(r=0.55, g=0.55, b=0.6, a=1.0)
FLOOR = Color(r=0.92, g=0.92, b=0.92, a=1.0)
UNKNOWN = Color(r=0.8, g=0.7, b=0.5, a=0.5)  # an obstacle missing from the vehicles' maps
HEALTH_COLOURS = {
    HealthLevel.OK: Color(r=0.1, g=0.7, b=0.2, a=1.0),
    HealthLevel.DEGRADED: Color(r=0.95, g=0.7, b=0.1, a=1.0),
    HealthLevel.CRITICAL: Color(r=0.9, g=0.1, b=0.1, a=1.0),
}
TARGET_COLOURS = {
    "pending": Color(r=0.2, g=0.4, b=0.95, a=1.0),
    "bidding": Color(r=0.2, g=0.4, b=0.95, a=1.0),
    "assigned": Color(r=0.6, g=0.3, b=0.9, a=1.0),
    "reached": Color(r=0.1, g=0.7, b=0.2, a=1.0),
    "removed": Color(r=0.5, g=0.5, b=0.5, a=0.5),
}
PATH_COLOUR = Color(r=0.2, g=0.2, b=0.2, a=0.8)


@dataclass
class SceneState:
    """The newest of what the scene shows, fed message by message."""

    scenario: Scenario
    truth: Truth | None = None
    health: dict[int, HealthLevel] = field(default_factory=dict)
    paths: dict[int, PathPlan] = field(default_factory=dict)
    status: CentralStatus | None = None
    states: dict[int, VehicleState] = field(default_factory=dict)

    def feed(self, message: object) -> bool:
        """Keep `message` if the scene shows it; True when it changed what is drawn."""
        if isinstance(message, Truth):
            self.truth = message
        elif isinstance(message, VehicleState):
            self.states[message.vehicle_id] = message
            return self.truth is None  # drawn from the states only when there is no truth
        elif isinstance(message, Health):
            self.health[message.vehicle_id] = message.level
        elif isinstance(message, PathPlan):
            self.paths[message.vehicle_id] = message
        elif isinstance(message, CentralStatus):
            self.status = message
        else:
            return False
        return True

    def update(self) -> SceneUpdate:
        """Every entity of the scene now."""
        stamp = _timestamp(self.truth.sim_time_ns if self.truth else 0)
        entities = static_entities(self.scenario, stamp)
        entities += self._vehicles(stamp) + self._targets(stamp) + self._paths(stamp)
        return SceneUpdate(entities=entities)

    def _vehicles(self, stamp: Timestamp) -> list[SceneEntity]:
        if self.truth is not None:
            poses = [(p.vehicle_id, p.x_m, p.y_m, p.z_m, p.yaw_rad) for p in self.truth.vehicles]
        else:
            poses = [(s.vehicle_id, s.x_m, s.y_m, s.z_m, s.yaw_rad) for s in self.states.values()]
        radius = {
            v.id: self.scenario.quadrotor.body_radius_m
            if v.kind == "quadrotor"
            else self.scenario.vehicle.body_radius_m
            for v in self.scenario.vehicles
        }
        out = []
        for vid, x_m, y_m, z_m, yaw_rad in poses:
            r = radius.get(vid, 0.1)
            colour = HEALTH_COLOURS[self.health.get(vid, HealthLevel.OK)]
            orientation = _yaw(yaw_rad)
            body = CylinderPrimitive(
                pose=Pose(position=Vector3(x=x_m, y=y_m, z=z_m + 0.05),
                          orientation=Quaternion(w=1.0)),
                size=Vector3(x=2 * r, y=2 * r, z=0.1),
                bottom_scale=1.0,
                top_scale=1.0,
                color=colour,
            )
            heading = ArrowPrimitive(
                pose=Pose(position=Vector3(x=x_m, y=y_m, z=z_m + 0.12),
                          orientation=orientation),
                shaft_length=1.5 * r,
                shaft_diameter=0.2 * r,
                head_length=0.6 * r,
                head_diameter=0.5 * r,
                color=colour,
            )
            label = TextPrimitive(
                pose=Pose(position=Vector3(x=x_m, y=y_m, z=z_m + 0.3),
                          orientation=Quaternion(w=1.0)),
                billboard=True, font_size=14.0, scale_invariant=True,
                color=colour, text=str(vid),
            )
            out.append(SceneEntity(timestamp=stamp, frame_id=FRAME, id=f"vehicle/{vid}",
                                   cylinders=[body], arrows=[heading], texts=[label]))
        return out

    def _targets(self, stamp: Timestamp) -> list[SceneEntity]:
        if self.status is not None:
            rows = [(t.target_id, t.x_m, t.y_m, t.status) for t in self.status.targets]
        elif self.truth is not None:
            rows = [(t.target_id, t.x_m, t.y_m, "pending") for t in self.truth.targets
                    if t.appeared]
        else:
            rows = []
        out = []
        for target_id, x_m, y_m, status in rows:
            colour = TARGET_COLOURS.get(status, TARGET_COLOURS["pending"])
            marker = CubePrimitive(
                pose=Pose(position=Vector3(x=x_m, y=y_m, z=0.02), orientation=_yaw(math.pi / 4)),
                size=Vector3(x=0.15, y=0.15, z=0.04),
                color=colour,
            )
            label = TextPrimitive(
                pose=Pose(position=Vector3(x=x_m, y=y_m, z=0.2), orientation=Quaternion(w=1.0)),
                billboard=True, font_size=12.0, scale_invariant=True, color=colour,
                text=f"{target_id} ({status})",
            )
            out.append(SceneEntity(timestamp=stamp, frame_id=FRAME, id=f"target/{target_id}",
                                   cubes=[marker], texts=[label]))
        return out

    def _paths(self, stamp: Timestamp) -> list[SceneEntity]:
        out = []
        for vid, plan in sorted(self.paths.items()):
            if len(plan.points_xy) < 2:
                continue
            line = LinePrimitive(
                type=LinePrimitiveLineType.LineStrip,
                pose=Pose(position=Vector3(), orientation=Quaternion(w=1.0)),
                thickness=2.0,
                scale_invariant=True,
                points=[Point3(x=x, y=y, z=0.01) for x, y in plan.points_xy],
                color=PATH_COLOUR,
            )
            out.append(SceneEntity(timestamp=stamp, frame_id=FRAME, id=f"path/{vid}",
                                   lines=[line]))
        return out


def static_entities(scenario: Scenario, stamp: Timestamp) -> list[SceneEntity]:
    """The map's floor and one cube per obstacle (centre, size; walls WALL_HEIGHT_M tall)."""
    world = scenario.map
    floor = CubePrimitive(
        pose=Pose(position=Vector3(x=world.width_m / 2, y=world.height_m / 2,
                                   z=-FLOOR_THICKNESS_M / 2), orientation=Quaternion(w=1.0)),
        size=Vector3(x=world.width_m, y=world.height_m, z=FLOOR_THICKNESS_M),
        color=FLOOR,
    )
    out = [SceneEntity(timestamp=stamp, frame_id=FRAME, id="map", cubes=[floor])]
    for i, box in enumerate(world.obstacles):
        top = box.height_m if box.height_m is not None else WALL_HEIGHT_M
        cube = CubePrimitive(
            pose=Pose(
                position=Vector3(x=(box.xmin_m + box.xmax_m) / 2,
                                 y=(box.ymin_m + box.ymax_m) / 2, z=top / 2),
                orientation=Quaternion(w=1.0),
            ),
            size=Vector3(x=box.xmax_m - box.xmin_m, y=box.ymax_m - box.ymin_m, z=top),
            color=GREY if box.known else UNKNOWN,
        )
        out.append(SceneEntity(timestamp=stamp, frame_id=FRAME, id=f"obstacle/{i}", cubes=[cube]))
    return out


def _yaw(yaw_rad: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(yaw_rad / 2), w=math.cos(yaw_rad / 2))


def _timestamp(stamp_ns: int) -> Timestamp:
    return Timestamp(sec=stamp_ns // 1_000_000_000, nsec=stamp_ns % 1_000_000_000)
