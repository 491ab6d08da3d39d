"""The simulator as a step function: the world's truth, sensors, camera and targets per tick.

No Zenoh here: `outputs()` says what to publish for the current tick, `advance()` applies the
agents' actuations and steps the physics to the next tick. The process shell (sim/process.py)
and tests drive it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from messages.geometry import wrap_angle
from messages.header import Stamper
from messages.keys import Keys
from messages.scenario import QUADROTOR_FAULT_KINDS, FaultSpec, Scenario
from messages.sim import (
    MAX_CONTACTS_LISTED,
    MAX_REFUSALS_LISTED,
    Actuation,
    AgentTiming,
    CameraFrame,
    Clock,
    Crash,
    FaultList,
    FaultRefusal,
    Fix,
    InjectFault,
    Sensors,
    TruePose,
    TrueTarget,
    Truth,
    VehicleContact,
)
from sim.config import SimConfig
from sim.contacts import ContactEpisode, ContactTracker
from sim.faults import FaultSchedule
from sim.fence import FenceJudge
from sim.free_agents import FreeAgents
from sim.quad_vehicle import (
    QuadFaults,
    SimQuad,
    battery_params,
    faults_in_force,
    quadrotor_params,
    rotor_command,
    true_pose,
)
from sim.vehicles.diffdrive import DiffDriveParams, DiffDriveState, step
from sim.world import World, range_every_ticks

NS = 1_000_000_000
GROUND_BODY_HALF_HEIGHT_M = 0.05  # a ground robot's body: a 10 cm tall cylinder on the floor
CAMERA_YAW_STD_RAD = 0.02  # the overhead camera's yaw noise on a quadrotor (quad_sensors default)


@dataclass
class SimVehicle:
    """One simulated vehicle: its true state, last command and encoder averages."""

    vehicle_id: int
    state: DiffDriveState
    duty_left: float = 0.0
    duty_right: float = 0.0
    measured_left_radps: float = 0.0
    measured_right_radps: float = 0.0
    distance_m: float = 0.0
    collisions: int = 0
    in_collision: bool = False
    battery: float = 1.0
    last_actuation_s: float = 0.0
    applied_tick: int = -1  # the tick of the actuation in force (-1: none, watchdog)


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
    timing: tuple[AgentTiming, ...] = ()  # set by the shell: how agents meet deadlines
    vehicles: dict[int, SimVehicle] = field(default_factory=dict)
    faults: FaultSchedule = field(default_factory=FaultSchedule)
    contacts: ContactTracker = field(default_factory=ContactTracker)
    new_contacts: list[ContactEpisode] = field(default_factory=list)  # since the shell looked
    refusals: list[FaultRefusal] = field(default_factory=list)  # newest last
    new_refusals: list[FaultRefusal] = field(default_factory=list)  # since the shell looked
    _handled: set[tuple[str, int]] = field(default_factory=set)  # (sender, seq) injections
    _frames: list[CameraFrame] = field(default_factory=list)  # taken, not yet delivered
    quads: dict[int, SimQuad] = field(default_factory=dict)  # the quadrotors, by id
    crashes: list[Crash] = field(default_factory=list)
    _imu: dict[int, tuple[Any, ...]] = field(default_factory=dict)  # last tick's IMU samples
    _sightings: dict[int, Any] = field(default_factory=dict)  # this tick's, by vehicle
    free_seed: int | None = None  # the free agents' seed (sim/free_agents.py); None: scenario's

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
        self.fence = FenceJudge(self.scenario.geofence)  # keep-out violations (sim/fence.py)
        self.free = FreeAgents.of(self.scenario, self.free_seed)  # issue 12's moving targets
        self.stamper = Stamper("sim/0")
        self.dt_ns = int(round(self.config.dt_s * NS))
        self.camera_every = max(
            1, int(round(1.0 / (self.config.camera_rate_hz * self.config.dt_s)))
        )
        for fault in self.scenario.faults:
            self.faults.add(fault, 0.0, relative=False)
        quad_params = quadrotor_params(self.scenario.quadrotor)
        for spec in self.scenario.vehicles:
            if spec.kind == "quadrotor":
                quad = SimQuad.create(spec, quad_params, self.config.dt_s, self.rng)
                quad.battery_params = battery_params(self.scenario.quadrotor)
                self.quads[spec.id] = quad
                continue
            self.vehicles[spec.id] = SimVehicle(
                vehicle_id=spec.id,
                state=DiffDriveState(x_m=spec.x_m, y_m=spec.y_m, yaw_rad=spec.yaw_rad),
            )

    @property
    def vehicle_ids(self) -> set[int]:
        """Every vehicle's id, ground robots and quadrotors."""
        return set(self.vehicles) | set(self.quads)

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
        self._sightings = {}  # the detection sensors read with the camera, before its frame
        if self.tick % self.camera_every == 0:
            self._sightings = self.free.look_from(self, now)
            self._frames.append(self._camera_frame(now))
        latency_ns = int(self.config.camera_latency_s * NS)
        while self._frames and self._frames[0].capture_ns + latency_ns <= now:
            out.append((self.keys.camera, self._frames.pop(0)))  # late, stamped when taken
        for vehicle in self.vehicles.values():
            if self.link_dropped(vehicle.vehicle_id):
                continue
            key = self.keys.sensors(vehicle.vehicle_id)
            out.append((key, self._sensors(vehicle, key, now)))
        for quad in self.quads.values():
            if not self.link_dropped(quad.vehicle_id):
                key = self.keys.sensors(quad.vehicle_id)
                out.append((key, self._quad_sensors(quad, key, now)))
        out.append((self.keys.truth, self.truth()))
        return out

    def advance(self, actuations: dict[int, Actuation]) -> None:
        """Apply the newest actuation per vehicle (others keep their last) and step to tick+1."""
        now_s = self.time_s
        for vehicle_id, actuation in actuations.items():
            quad = self.quads.get(vehicle_id)
            if quad is not None and not self.link_dropped(vehicle_id):
                quad.command_radps = rotor_command(actuation.rotor_speeds_radps)
                quad.last_actuation_s = now_s
            vehicle = self.vehicles.get(vehicle_id)
            if vehicle is not None and not self.link_dropped(vehicle_id):
                if 0 <= actuation.tick < vehicle.applied_tick:
                    continue  # older than the duties in force: overtaken on the way
                vehicle.duty_left = _clip(actuation.duty_left)
                vehicle.duty_right = _clip(actuation.duty_right)
                vehicle.last_actuation_s = now_s
                # the tick of the duties now in force; -1 for the agent's failsafe stop (it
                # answers no reading): with max() a stop kept the agent's last tick, and the
                # agent judged its stopped wheels against duties that were not in force
                vehicle.applied_tick = actuation.tick
        for vehicle in self.vehicles.values():
            if now_s - vehicle.last_actuation_s > self.config.actuation_timeout_s:
                vehicle.duty_left = vehicle.duty_right = 0.0  # the vehicle's own watchdog
                vehicle.applied_tick = -1
        for quad in self.quads.values():
            if now_s - quad.last_actuation_s > self.config.actuation_timeout_s:
                quad.command_radps = np.zeros(4)  # its watchdog: motors off (it falls)
        for fault in self.faults.fire_once(now_s, "kidnap"):
            if fault.vehicle in self.quads:
                reason = "a kidnap moves ground robots only"
                self._refuse(FaultRefusal(sender="sim", seq=0, fault=fault, reason=reason))
                continue
            vehicle = self.vehicles[fault.vehicle]
            late = self._kidnap_problem(fault)  # the vehicle moved since it was injected
            if late:
                self._refuse(FaultRefusal(sender="sim", seq=0, fault=fault, reason=late))
                continue
            vehicle.state = replace(
                vehicle.state,
                x_m=vehicle.state.x_m + fault.dx_m,
                y_m=vehicle.state.y_m + fault.dy_m,
            )
        tracks = [self._step_vehicle(vehicle, now_s) for vehicle in self.vehicles.values()]
        ground = np.zeros((len(tracks), self.config.physics_substeps, 3))
        if tracks:
            ground[:, :, :2] = np.stack(tracks)
        flying = [self._step_quad(quad, now_s) for quad in self.quads.values()]
        self._check_contacts(now_s, ground, flying)
        self.free.advance(now_s, self.config.dt_s)
        self.tick += 1

    def _check_contacts(
        self, now_s: float, ground_xyz: np.ndarray, quads_xyz: list[np.ndarray]
    ) -> None:
        """Vehicle-vehicle contacts at every physics sub-step of the tick just stepped.

        ground_xyz: (ground robots, substeps, 3) true positions at the end of each sub-step
        (z = 0: the robot's cylinder is centred on the floor, GROUND_BODY_HALF_HEIGHT_M high
        each way). quads_xyz: per quadrotor, (IMU periods, 3) its cylinder's centre at the end
        of each period. Both are sampled on the finer of the two time grids (nearest end).
        """
        ids = list(self.vehicles) + list(self.quads)
        substeps = max([ground_xyz.shape[1], *(len(t) for t in quads_xyz)])
        radii = np.array(
            [self.params.body_radius_m] * len(self.vehicles)
            + [q.params.body_radius_m for q in self.quads.values()]
        )
        half_heights = np.array(
            [GROUND_BODY_HALF_HEIGHT_M] * len(self.vehicles)
            + [q.half_height_m for q in self.quads.values()]
        )
        positions = np.zeros((len(ids), 3))
        for index in range(substeps):
            fraction = (index + 1) / substeps
            positions[: len(self.vehicles)] = ground_xyz[:, _at(fraction, ground_xyz.shape[1])]
            for row, track in enumerate(quads_xyz, start=len(self.vehicles)):
                positions[row] = track[_at(fraction, len(track))]
            at_s = now_s + fraction * self.config.dt_s
            self.new_contacts += self.contacts.observe(at_s, ids, positions, radii, half_heights)
            self.fence.observe(at_s, ids, positions)

    def _step_quad(self, quad: SimQuad, now_s: float) -> np.ndarray:
        """One tick of a quadrotor: the model and its IMU, obstacle contacts and crashes;
        returns its cylinder centre (IMU periods, 3) at the end of every period."""
        result = quad.tick(self.time_ns, self.config.dt_s, self.rng, self.quad_faults(quad, now_s))
        self._imu[quad.vehicle_id] = result.imu
        if result.crash_speed_mps is not None:
            self.crashes.append(
                Crash(
                    vehicle_id=quad.vehicle_id,
                    at_s=now_s + self.config.dt_s,
                    touchdown_speed_mps=result.crash_speed_mps,
                )
            )
        radius = quad.params.body_radius_m
        for x_m, y_m, centre_m in result.centres_m:
            hit = self.world.in_collision_3d(x_m, y_m, centre_m - quad.half_height_m, radius)
            if hit and not quad.in_collision:
                quad.collisions += 1
            quad.in_collision = hit
        return result.centres_m

    def inject(self, message: InjectFault) -> FaultSpec | FaultRefusal | None:
        """A fault from the operator, from now (relative) or at its absolute sim time: the
        fault as scheduled, a FaultRefusal saying why not (also listed in fault_list()), or
        None for a repeat of an injection already handled (same sender and seq > 0)."""
        request = (message.header.sender, message.header.seq)
        if message.header.seq > 0:
            if request in self._handled:
                return None
            self._handled.add(request)
        reason = self.fault_problem(message.fault)
        if reason is None:
            return self.faults.add(message.fault, self.time_s, message.relative)
        refusal = FaultRefusal(
            sender=request[0], seq=request[1], fault=message.fault, reason=reason
        )
        self._refuse(refusal)
        return refusal

    def _refuse(self, refusal: FaultRefusal) -> None:
        self.refusals.append(refusal)
        self.new_refusals.append(refusal)
        del self.refusals[:-MAX_REFUSALS_LISTED]

    def fault_problem(self, fault: FaultSpec) -> str | None:
        """Why the sim cannot apply `fault` now (None: it can)."""
        if fault.vehicle in self.quads:
            return "a kidnap moves ground robots only" if fault.kind == "kidnap" else None
        if fault.vehicle not in self.vehicles:
            known = ", ".join(str(v) for v in self.vehicles)
            return f"vehicle {fault.vehicle} does not exist (the vehicles are {known})"
        if fault.kind in QUADROTOR_FAULT_KINDS:
            return f"{fault.kind} is a quadrotor fault; vehicle {fault.vehicle} is a ground robot"
        return self._kidnap_problem(fault) if fault.kind == "kidnap" else None

    def _kidnap_problem(self, fault: FaultSpec) -> str | None:
        """A kidnap that would put the vehicle's body off the map, into an obstacle or onto
        another ground robot (a robot picked up is put down where it fits: the contact would
        be the fault's, not the swarm's)."""
        state = self.vehicles[fault.vehicle].state
        x_m, y_m = state.x_m + fault.dx_m, state.y_m + fault.dy_m
        touching = sorted(
            v
            for v, other in self.vehicles.items()
            if v != fault.vehicle
            and math.hypot(other.state.x_m - x_m, other.state.y_m - y_m)
            < 2 * self.params.body_radius_m
        )
        if touching:
            return (
                f"kidnap by ({fault.dx_m:g}, {fault.dy_m:g}) m would put vehicle "
                f"{fault.vehicle} onto vehicle {touching[0]}"
            )
        if not self.world.in_collision(x_m, y_m, self.params.body_radius_m):
            return None
        spec = self.world.spec
        return (
            f"kidnap by ({fault.dx_m:g}, {fault.dy_m:g}) m would put vehicle {fault.vehicle} at "
            f"({x_m:.2f}, {y_m:.2f}) m, off the {spec.width_m:g} x {spec.height_m:g} m map or "
            "into an obstacle"
        )

    def fault_list(self) -> FaultList:
        key = self.keys.faults
        return FaultList(
            header=self.stamper.header(key, self.time_ns),
            faults=tuple(self.faults.faults),
            active=tuple(f.active(self.time_s) for f in self.faults.faults),
            refused=tuple(self.refusals),
        )

    def link_dropped(self, vehicle_id: int) -> bool:
        return self.faults.any_active(vehicle_id, self.time_s, "link_drop") is not None

    def _step_vehicle(self, vehicle: SimVehicle, now_s: float) -> np.ndarray:
        """Physics of one vehicle over one tick, with the faults in force; returns its true
        position (substeps, 2) at the end of every sub-step. Obstacle and map-edge contacts
        are checked at every sub-step."""
        vid, nominal = vehicle.vehicle_id, self.params.wheel_radius_m
        radii = {"left": nominal, "right": nominal}
        for fault in self.faults.active(vid, now_s, "wheel_radius"):
            radii[fault.wheel] = nominal * fault.scale
        duty = {"left": vehicle.duty_left, "right": vehicle.duty_right}
        stopped = {f.wheel for f in self.faults.active(vid, now_s, "wheel_blocked")}
        for fault in self.faults.active(vid, now_s, "motor_dead"):
            duty[fault.wheel] = 0.0
        for wheel in stopped:
            duty[wheel] = 0.0
        drain = sum(f.rate_per_s for f in self.faults.active(vid, now_s, "battery_drain"))
        vehicle.battery = max(0.0, vehicle.battery - drain * self.config.dt_s)
        substeps = self.config.physics_substeps
        dt = self.config.dt_s / substeps
        sum_left = sum_right = 0.0
        track = np.empty((substeps, 2))
        for index in range(substeps):
            before = vehicle.state
            if stopped:
                before = replace(before, **{f"wheel_{w}_radps": 0.0 for w in stopped})
            vehicle.state = step(
                before, self.params, duty["left"], duty["right"], dt, radii["left"], radii["right"]
            )
            sum_left += 0.5 * (before.wheel_left_radps + vehicle.state.wheel_left_radps)
            sum_right += 0.5 * (before.wheel_right_radps + vehicle.state.wheel_right_radps)
            vehicle.distance_m += math.hypot(
                vehicle.state.x_m - before.x_m, vehicle.state.y_m - before.y_m
            )
            track[index] = (vehicle.state.x_m, vehicle.state.y_m)
            hit = self.world.in_collision(
                vehicle.state.x_m, vehicle.state.y_m, self.params.body_radius_m
            )
            if hit and not vehicle.in_collision:
                vehicle.collisions += 1
            vehicle.in_collision = hit
        vehicle.measured_left_radps = sum_left / substeps
        vehicle.measured_right_radps = sum_right / substeps
        return track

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
            )
            + tuple(true_pose(q) for q in self.quads.values()),
            targets=tuple(
                TrueTarget(
                    target_id=t.id, x_m=t.x_m, y_m=t.y_m, appeared=self.time_s >= t.appear_at_s
                )
                for t in self.scenario.targets
            ),
            late_ticks=self.late_ticks,
            collisions=sum(v.collisions for v in self.vehicles.values())
            + sum(q.collisions for q in self.quads.values()),
            vehicle_contacts=tuple(
                VehicleContact(
                    vehicle_a=e.vehicle_a,
                    vehicle_b=e.vehicle_b,
                    start_s=e.start_s,
                    depth_m=e.depth_m,
                    ongoing=e.ongoing,
                )
                for e in self.contacts.episodes[:MAX_CONTACTS_LISTED]
            ),
            vehicle_contact_count=len(self.contacts.episodes),
            crashes=tuple(self.crashes),
            timing=self.timing,
            free_agents=self.free.truth(self.time_s),
            fence_violations=self.fence.violations,
        )

    def _sensors(self, vehicle: SimVehicle, key: str, now: int) -> Sensors:
        now_s, vid = now / NS, vehicle.vehicle_id
        noise = self.config.encoder_std_radps + sum(
            f.std_radps for f in self.faults.active(vid, now_s, "encoder_noise")
        )
        left = vehicle.measured_left_radps + float(self.rng.normal(0.0, noise))
        right = vehicle.measured_right_radps + float(self.rng.normal(0.0, noise))
        valid = self.faults.any_active(vid, now_s, "encoder_loss") is None
        radius = self.config.range_radius_m
        hits = self.world.range_hits(vehicle.state.x_m, vehicle.state.y_m, radius)
        radio = self.faults.active(vid, now_s, "neighbour_link")
        return Sensors(
            header=self.stamper.header(key, now),
            lockstep=self.lockstep,
            tick=self.tick,
            vehicle_id=vid,
            wheel_left_radps=left if valid else 0.0,
            wheel_right_radps=right if valid else 0.0,
            range_hits_xy=hits,
            range_radius_m=radius,
            encoders_valid=valid,
            battery_fraction=vehicle.battery,
            neighbour_delay_s=max((f.delay_s for f in radio), default=0.0),
            neighbour_drop_fraction=max((f.drop_fraction for f in radio), default=0.0),
            applied_tick=vehicle.applied_tick,
            sightings=self._sightings.get(vid, ()),
        )

    def _quad_sensors(self, quad: SimQuad, key: str, now: int) -> Sensors:
        """A quadrotor's IMU samples of the tick that just ended, barometer and battery."""
        dt_s, faults = self.config.dt_s, self.quad_faults(quad, now / NS)
        voltage_v, remaining = quad.battery(dt_s, self.rng, faults)
        return Sensors(
            header=self.stamper.header(key, now),
            lockstep=self.lockstep,
            tick=self.tick,
            vehicle_id=quad.vehicle_id,
            wheel_left_radps=0.0,
            wheel_right_radps=0.0,
            encoders_valid=False,
            battery_fraction=remaining,
            imu=self._imu.get(quad.vehicle_id, ()),
            barometer_altitude_m=quad.barometer_m(dt_s, self.rng, faults),
            battery_voltage_v=voltage_v,
            range_radius_m=self.config.range_radius_m,
            range_hits_xyz=self._quad_range_hits(quad),
            sightings=self._sightings.get(quad.vehicle_id, ()),
        )

    def _quad_range_hits(self, quad: SimQuad) -> tuple[tuple[float, float, float], ...]:
        """The 3D range sensor's returns, from the body's centre, on one tick in
        range_every_ticks (() on the others); its reach is the sim's range_radius_m."""
        if self.tick % range_every_ticks(self.config.dt_s):
            return ()
        x_m, y_m, z_m = (float(v) for v in quad.centre_m())
        return self.world.range_hits_3d(x_m, y_m, z_m, self.config.range_radius_m)

    def quad_faults(self, quad: SimQuad, now_s: float) -> QuadFaults:
        """The quadrotor faults in force on `quad` at now_s."""
        return faults_in_force(self.faults, quad.vehicle_id, now_s)

    def _quad_fixes(self, now_s: float) -> list[tuple[str, float, float, float, float]]:
        """(id, x, y, z, yaw) of every quadrotor the camera can see (camera faults applied)."""
        seen = []
        for quad in self.quads.values():
            if self.faults.any_active(quad.vehicle_id, now_s, "camera_dropout"):
                continue
            bias = self.faults.active(quad.vehicle_id, now_s, "camera_bias")
            x_m, y_m, z_m = quad.state.position_m
            x_m, y_m = x_m + sum(f.dx_m for f in bias), y_m + sum(f.dy_m for f in bias)
            seen.append((str(quad.vehicle_id), x_m, y_m, z_m, quad.state.attitude_rad[2]))
        return seen

    def _camera_frame(self, now: int) -> CameraFrame:
        std = self.config.camera_std_m
        fixes: list[Fix] = []
        now_s = now / NS
        seen: list[tuple[str, str, float, float]] = []
        for v in self.vehicles.values():
            if self.faults.any_active(v.vehicle_id, now_s, "camera_dropout"):
                continue
            bias = self.faults.active(v.vehicle_id, now_s, "camera_bias")
            seen.append(
                (
                    "vehicle",
                    str(v.vehicle_id),
                    v.state.x_m + sum(f.dx_m for f in bias),
                    v.state.y_m + sum(f.dy_m for f in bias),
                )
            )
        seen += [
            ("target", t.id, t.x_m, t.y_m)
            for t in self.scenario.targets
            if self.time_s >= t.appear_at_s
        ] + self.free.camera_objects()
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
        for object_id, x, y, z, yaw in self._quad_fixes(now_s):
            if self.rng.random() < self.config.camera_dropout:
                continue
            noise = self.rng.normal(0.0, std, 3)
            fixes.append(
                Fix(
                    object_kind="vehicle",
                    object_id=object_id,
                    x_m=x + float(noise[0]),
                    y_m=y + float(noise[1]),
                    z_m=z + float(noise[2]),
                    yaw_rad=wrap_angle(yaw + float(self.rng.normal(0.0, CAMERA_YAW_STD_RAD))),
                )
            )
        key = self.keys.camera
        return CameraFrame(
            header=self.stamper.header(key, now),
            capture_ns=now,
            fixes=tuple(fixes),
            position_std_m=std,
        )


def _at(fraction: float, count: int) -> int:
    """The index of the sub-step of `count` that ends at or after `fraction` of the tick."""
    return min(count - 1, max(0, math.ceil(fraction * count - 1e-9) - 1))


def _clip(duty: float) -> float:
    if not math.isfinite(duty):
        return 0.0
    return max(-1.0, min(1.0, duty))
