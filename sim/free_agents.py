"""The scenario's free agents in the sim: their motion, what the vehicles' detection sensors
see of them, what the overhead camera shows and their truth (issue 12, item 1).

The pure cores are sim/targets/free_agent.py (the motion: never inside a box, never off the
map) and sim/targets/detection.py (the sensors); this holds their state between ticks and
turns their results into messages. SimNode (sim/node.py) calls it:

- `advance(now_s, dt_s)` in its advance(): every free agent that has appeared (now_s >=
  appear_at_s) moves by one tick (in random arcs, or along its scripted route);
- `look(ground, quads, now_ns)` in its outputs() at the camera's rate, before the camera
  frame: each vehicle's sightings (which go into its Sensors), and a free agent seen by any
  of them is spotted from then on;
- `camera_objects()` for the camera frame: the free agents spotted so far, where they are;
- `truth()` for Truth.

Randomness, reproducible in lockstep: each free agent's motion draws from its own generator
seeded (seed, MOTION_STREAM, its index), each vehicle's sensor from (seed, SENSOR_STREAM,
vehicle id); the seed is the run's (`swarm sim --seed`, else the scenario's). None draws
from the sim's own generator, so a scenario without free agents runs exactly as before, and
one agent's path does not depend on the others'.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from messages.scenario import Scenario
from messages.scenario_free import FreeAgentSpec
from messages.sightings import TargetSighting, TrueFreeAgent
from sim.targets import detection
from sim.targets.free_agent import BoxWorld, FreeAgentParams, FreeAgentState, route_step, step

NS = 1_000_000_000
MOTION_STREAM = 0xF3EE  # the seeds' second words: streams apart from the sim's own generator
SENSOR_STREAM = 0x5EE5

GroundPose = tuple[int, float, float, float]  # vehicle id, x_m, y_m, yaw_rad (world)
QuadPosition = tuple[int, float, float, float]  # vehicle id, x_m, y_m, z_m (world)


class Fleet(Protocol):
    """What `look_from` reads of the sim (SimNode): its vehicles and their links."""

    vehicles: dict[int, Any]  # SimVehicle: vehicle_id, state (x_m, y_m, yaw_rad)
    quads: dict[int, Any]  # SimQuad: vehicle_id, state.position_m

    def link_dropped(self, vehicle_id: int) -> bool: ...


def params_of(spec: FreeAgentSpec) -> FreeAgentParams:
    """The motion model's parameters of a scenario's free agent (the same names)."""
    return FreeAgentParams(
        min_speed_mps=spec.min_speed_mps,
        max_speed_mps=spec.max_speed_mps,
        max_turn_rate_radps=spec.max_turn_rate_radps,
        arc_turn_rate_radps=spec.arc_turn_rate_radps,
        max_accel_mps2=spec.max_accel_mps2,
        arc_mean_s=spec.arc_mean_s,
        clearance_m=spec.clearance_m,
        lookahead_s=spec.lookahead_s,
    )


@dataclass
class FreeAgents:
    """Every free agent of a scenario, stepped and looked at by the sim."""

    specs: tuple[FreeAgentSpec, ...]
    world: BoxWorld
    ground_sensor: detection.GroundSensor
    down_sensor: detection.DownwardSensor
    seed: int
    ground_ids: bool = True  # [detection.ground] report_ids
    quad_ids: bool = True  # [detection.quadrotor] report_ids

    @classmethod
    def of(cls, scenario: Scenario, seed: int | None = None) -> FreeAgents:
        """The scenario's free agents; seed: their generators' (None: the scenario's)."""
        ground, down = scenario.detection.ground, scenario.detection.quadrotor
        return cls(
            specs=scenario.free_agents,
            world=BoxWorld.from_map(scenario.map),
            # ids always on in the core: the sim must know whom it saw (spotted), the
            # message leaves the id out when the sensor cannot tell (report_ids off)
            ground_sensor=detection.GroundSensor(
                range_m=ground.range_m,
                fov_rad=math.radians(ground.fov_deg),
                noise_std_m=ground.noise_std_m,
                detection_prob=ground.detection_prob,
            ),
            down_sensor=detection.DownwardSensor(
                half_angle_rad=math.radians(down.half_angle_deg),
                noise_std_m=down.noise_std_m,
                detection_prob=down.detection_prob,
            ),
            seed=scenario.seed if seed is None else seed,
            ground_ids=ground.report_ids,
            quad_ids=down.report_ids,
        )

    def __post_init__(self) -> None:
        self.params = [params_of(spec) for spec in self.specs]
        self.states = [
            FreeAgentState(target_id=index, x_m=spec.x_m, y_m=spec.y_m, yaw_rad=spec.yaw_rad)
            for index, spec in enumerate(self.specs)
        ]
        self.appeared = [False] * len(self.specs)
        self.waypoint = [0] * len(self.specs)  # a scripted one's next waypoint (its route)
        self.spotted = [False] * len(self.specs)
        self._motion = [
            np.random.default_rng([self.seed, MOTION_STREAM, index])
            for index in range(len(self.specs))
        ]
        self._sensors: dict[int, np.random.Generator] = {}

    def advance(self, now_s: float, dt_s: float) -> None:
        """Move every free agent that has appeared by now_s over one tick of dt_s."""
        for index, spec in enumerate(self.specs):
            if now_s < spec.appear_at_s:
                continue
            self.appeared[index] = True
            if spec.route:
                self.states[index], self.waypoint[index] = route_step(
                    self.states[index], spec.route, self.waypoint[index], spec.max_speed_mps, dt_s
                )
                continue
            self.states[index] = step(
                self.states[index], self.params[index], dt_s, self._motion[index], self.world
            )

    def present(self, now_s: float) -> list[tuple[int, float, float]]:
        """(index, x_m, y_m) of the free agents in the world at now_s."""
        return [
            (index, state.x_m, state.y_m)
            for index, state in enumerate(self.states)
            if now_s >= self.specs[index].appear_at_s
        ]

    def look_from(self, fleet: Fleet, now_ns: int) -> dict[int, tuple[TargetSighting, ...]]:
        """`look` from every vehicle of the sim whose link is up (a reading that is not
        delivered spots nothing)."""
        ground = [
            (v.vehicle_id, v.state.x_m, v.state.y_m, v.state.yaw_rad)
            for v in fleet.vehicles.values()
            if not fleet.link_dropped(v.vehicle_id)
        ]
        quads = [
            (
                q.vehicle_id,
                float(q.state.position_m[0]),
                float(q.state.position_m[1]),
                float(q.state.position_m[2]),
            )
            for q in fleet.quads.values()
            if not fleet.link_dropped(q.vehicle_id)
        ]
        return self.look(ground, quads, now_ns)

    def look(
        self, ground: Sequence[GroundPose], quads: Sequence[QuadPosition], now_ns: int
    ) -> dict[int, tuple[TargetSighting, ...]]:
        """Each vehicle's sightings now (vehicles that saw nothing are left out); every free
        agent seen is spotted from now on. ground: the ground robots' poses; quads: the
        quadrotors' positions (their downward cones look from z_m)."""
        now_s = now_ns / NS
        targets = self.present(now_s)
        if not targets:
            return {}
        found: dict[int, list[detection.Sighting]] = {}
        for vid, x_m, y_m, yaw_rad in ground:
            found[vid] = detection.detect_ground(
                vid,
                (x_m, y_m, yaw_rad),
                targets,
                self.world.boxes,
                self.ground_sensor,
                now_s,
                self._sensor_rng(vid),
            )
        for vid, x_m, y_m, z_m in quads:
            found[vid] = detection.detect_downward(
                vid, (x_m, y_m, z_m), targets, self.down_sensor, now_s, self._sensor_rng(vid)
            )
        flying = {q[0] for q in quads}
        return {
            vid: tuple(
                self._report(s, now_ns, self.quad_ids if vid in flying else self.ground_ids)
                for s in seen
            )
            for vid, seen in found.items()
            if seen
        }

    def _report(self, seen: detection.Sighting, now_ns: int, named: bool) -> TargetSighting:
        assert seen.target_id is not None  # the core's sensors are built with report_ids on
        self.spotted[seen.target_id] = True
        return TargetSighting(
            target_id=self.specs[seen.target_id].id if named else "",
            x_m=seen.x_m,
            y_m=seen.y_m,
            stamp_ns=now_ns,
            noise_std_m=seen.noise_std_m,
        )

    def _sensor_rng(self, vehicle_id: int) -> np.random.Generator:
        rng = self._sensors.get(vehicle_id)
        if rng is None:
            rng = self._sensors[vehicle_id] = np.random.default_rng(
                [self.seed, SENSOR_STREAM, vehicle_id]
            )
        return rng

    def camera_objects(self) -> list[tuple[str, str, float, float]]:
        """("free_agent", id, x_m, y_m) of every free agent spotted so far, as the camera
        sees it before its noise."""
        return [
            ("free_agent", spec.id, state.x_m, state.y_m)
            for spec, state, spotted in zip(self.specs, self.states, self.spotted, strict=True)
            if spotted
        ]

    def truth(self, now_s: float) -> tuple[TrueFreeAgent, ...]:
        return tuple(
            TrueFreeAgent(
                agent_id=spec.id,
                x_m=state.x_m,
                y_m=state.y_m,
                yaw_rad=state.yaw_rad,
                speed_mps=state.speed_mps,
                appeared=now_s >= spec.appear_at_s,
                spotted=spotted,
            )
            for spec, state, spotted in zip(self.specs, self.states, self.spotted, strict=True)
        )
