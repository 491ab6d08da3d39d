"""The simulator as a step function: the world's truth, sensors, camera and targets per tick.

No Zenoh here: `outputs()` says what to publish for the current tick, `advance()` applies the
agents' actuations and steps the physics to the next tick. The process shell (sim/process.py)
and tests drive it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from messages.header import Stamper
from messages.keys import Keys
from messages.scenario import Scenario
from messages.sim import (
    Actuation,
    CameraFrame,
    Clock,
    Fix,
    Sensors,
    TruePose,
    TrueTarget,
    Truth,
)
from sim.config import SimConfig
from sim.vehicles.diffdrive import DiffDriveParams, DiffDriveState, step
from sim.world import World

NS = 1_000_000_000


@dataclass
class SimVehicle:
    """One simulated vehicle: its true state, last command and encoder averages."""

    vehicle_id: int
    state: DiffDriveState
    radius_left_m: float
    radius_right_m: float
    duty_left: float = 0.0
    duty_right: float = 0.0
    measured_left_radps: float = 0.0
    measured_right_radps: float = 0.0
    distance_m: float = 0.0
    collisions: int = 0
    in_collision: bool = False


@dataclass
class SimNode:
    """The world stepped tick by tick. tick 0 is time 0; actuations for tick k act until k+1."""

    scenario: Scenario
    config: SimConfig
    keys: Keys
    rng: np.random.Generator
    lockstep: bool = True
    tick: int = 0
    late_ticks: int = 0
    vehicles: dict[int, SimVehicle] = field(default_factory=dict)

    def __post_init__(self) -> None:
        vp = self.scenario.vehicle
        self.params = DiffDriveParams(
            wheel_radius_m=vp.wheel_radius_m,
            axle_length_m=vp.axle_length_m,
            max_wheel_speed_radps=vp.max_wheel_speed_radps,
            motor_time_constant_s=vp.motor_time_constant_s,
            body_radius_m=vp.body_radius_m,
        )
        self.world = World(self.scenario.map)
        self.stamper = Stamper("sim/0")
        self.dt_ns = int(round(self.config.dt_s * NS))
        self.camera_every = max(
            1, int(round(1.0 / (self.config.camera_rate_hz * self.config.dt_s)))
        )
        for spec in self.scenario.vehicles:
            self.vehicles[spec.id] = SimVehicle(
                vehicle_id=spec.id,
                state=DiffDriveState(x_m=spec.x_m, y_m=spec.y_m, yaw_rad=spec.yaw_rad),
                radius_left_m=vp.wheel_radius_m,
                radius_right_m=vp.wheel_radius_m,
            )

    @property
    def time_ns(self) -> int:
        return self.tick * self.dt_ns

    @property
    def time_s(self) -> float:
        return self.time_ns / NS

    def outputs(self) -> list[tuple[str, Any]]:
        """What the sim publishes at the current tick, in order: clock, camera, sensors, truth."""
        now = self.time_ns
        out: list[tuple[str, Any]] = []
        clock_key = self.keys.clock
        out.append(
            (
                clock_key,
                Clock(
                    header=self.stamper.header(clock_key, now),
                    tick=self.tick,
                    sim_time_ns=now,
                    dt_ns=self.dt_ns,
                    lockstep=self.lockstep,
                ),
            )
        )
        if self.tick % self.camera_every == 0:
            out.append((self.keys.camera, self._camera_frame(now)))
        for vehicle in self.vehicles.values():
            key = self.keys.sensors(vehicle.vehicle_id)
            out.append((key, self._sensors(vehicle, key, now)))
        out.append((self.keys.truth, self.truth()))
        return out

    def advance(self, actuations: dict[int, Actuation]) -> None:
        """Apply the newest actuation per vehicle (others keep their last) and step to tick+1."""
        for vehicle_id, actuation in actuations.items():
            vehicle = self.vehicles.get(vehicle_id)
            if vehicle is not None:
                vehicle.duty_left = _clip(actuation.duty_left)
                vehicle.duty_right = _clip(actuation.duty_right)
        substeps = self.config.physics_substeps
        dt = self.config.dt_s / substeps
        for vehicle in self.vehicles.values():
            sum_left = sum_right = 0.0
            for _ in range(substeps):
                before = vehicle.state
                vehicle.state = step(
                    before,
                    self.params,
                    vehicle.duty_left,
                    vehicle.duty_right,
                    dt,
                    vehicle.radius_left_m,
                    vehicle.radius_right_m,
                )
                sum_left += 0.5 * (before.wheel_left_radps + vehicle.state.wheel_left_radps)
                sum_right += 0.5 * (before.wheel_right_radps + vehicle.state.wheel_right_radps)
                vehicle.distance_m += math.hypot(
                    vehicle.state.x_m - before.x_m, vehicle.state.y_m - before.y_m
                )
            vehicle.measured_left_radps = sum_left / substeps
            vehicle.measured_right_radps = sum_right / substeps
            hit = self.world.in_collision(
                vehicle.state.x_m, vehicle.state.y_m, self.params.body_radius_m
            )
            if hit and not vehicle.in_collision:
                vehicle.collisions += 1
            vehicle.in_collision = hit
        self.tick += 1

    def truth(self) -> Truth:
        key = self.keys.truth
        now = self.time_ns
        return Truth(
            header=self.stamper.header(key, now),
            tick=self.tick,
            sim_time_ns=now,
            vehicles=tuple(
                TruePose(
                    vehicle_id=v.vehicle_id,
                    x_m=v.state.x_m,
                    y_m=v.state.y_m,
                    yaw_rad=v.state.yaw_rad,
                )
                for v in self.vehicles.values()
            ),
            targets=tuple(
                TrueTarget(
                    target_id=t.id, x_m=t.x_m, y_m=t.y_m, appeared=self.time_s >= t.appear_at_s
                )
                for t in self.scenario.targets
            ),
            late_ticks=self.late_ticks,
            collisions=sum(v.collisions for v in self.vehicles.values()),
        )

    def _sensors(self, vehicle: SimVehicle, key: str, now: int) -> Sensors:
        noise = self.config.encoder_std_radps
        left = vehicle.measured_left_radps + float(self.rng.normal(0.0, noise))
        right = vehicle.measured_right_radps + float(self.rng.normal(0.0, noise))
        radius = self.config.range_radius_m
        hits = self.world.range_hits(vehicle.state.x_m, vehicle.state.y_m, radius)
        return Sensors(
            header=self.stamper.header(key, now),
            tick=self.tick,
            vehicle_id=vehicle.vehicle_id,
            wheel_left_radps=left,
            wheel_right_radps=right,
            range_hits_xy=hits,
            range_radius_m=radius,
        )

    def _camera_frame(self, now: int) -> CameraFrame:
        std = self.config.camera_std_m
        fixes: list[Fix] = []
        seen: list[tuple[str, str, float, float]] = [
            ("vehicle", str(v.vehicle_id), v.state.x_m, v.state.y_m) for v in self.vehicles.values()
        ]
        seen += [
            ("target", t.id, t.x_m, t.y_m)
            for t in self.scenario.targets
            if self.time_s >= t.appear_at_s
        ]
        for kind, object_id, x, y in seen:
            if self.rng.random() < self.config.camera_dropout:
                continue
            fixes.append(
                Fix(
                    object_kind=kind,  # type: ignore[arg-type]
                    object_id=object_id,
                    x_m=x + float(self.rng.normal(0.0, std)),
                    y_m=y + float(self.rng.normal(0.0, std)),
                )
            )
        key = self.keys.camera
        return CameraFrame(
            header=self.stamper.header(key, now),
            capture_ns=now,
            fixes=tuple(fixes),
            position_std_m=std,
        )


def _clip(duty: float) -> float:
    if not math.isfinite(duty):
        return 0.0
    return max(-1.0, min(1.0, duty))
