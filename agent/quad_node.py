"""The onboard agent of a quadrotor: the same mission and messages as the ground robot's
(agent/node.py), with quadrotor stages:

estimate (agent/pipeline/quad_estimate.py: aligned at rest, then IMU + camera + barometer)
-> map and plan (agent/planning/flight_plan.py: 3D voxel A* over the buildings, inflated)
-> track (agent/guidance/carrot3d.py: a 3D carrot with velocity feed-forward)
-> avoid (DRCA in 3D, vertical offsets allowed, every outer_every ticks)
-> control (QuadCascade: position setpoint at the carrot, yaw toward travel) -> rotor speeds.

Surveillance (agent/quad_tasks.py): a Patrol flies its zone's coverage loop at the cruise
altitude through the same carrot; a Follow trails the free agent with eq. 3 as a velocity
setpoint, through DRCA, inside its keep-in zone if it has one.

Flight phases follow the mission's modes: on the ground with no task the motors are off; a
task climbs to the cruise altitude and flies the leg; on arrival (and while holding or
blocked) it hovers where it is; Land (and a critical battery) descends at land_speed_mps and
cuts the motors once down. `QuadAgentNode.step(inbox) -> outbox` like AgentNode.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from agent.avoidance import Drca, NoAvoidance, OwnVehicle
from agent.bidding import BIDDING_MODES, FREE_MODES
from agent.config import AgentConfig
from agent.control.cascade import QuadCascade
from agent.control.cascade_gains import CascadeParams, PositionSetpoint, VelocityGains
from agent.control.mixer import MixerParams
from agent.control.two_rotor import TwoRotorDescent
from agent.estimation.quad_estimator import QuadEstimate
from agent.estimation.quad_rotation import rotation_from_euler
from agent.fence_ack import acknowledging
from agent.guidance.carrot3d import Carrot3D, Carrot3DParams, CarrotOutput, min_duration_s
from agent.health.deadlines import DeadlineMonitor
from agent.health.escalation import HEALTHY, Diagnosis
from agent.health.quad_diagnosis import QuadDiagnoser, QuadObservation, electrical_power_w
from agent.inbound import AgentInbound
from agent.mission import CentralWatch, Command, Effect, Event, Mission
from agent.neighbours import NeighbourTable
from agent.patrol import keep_in_test
from agent.pipeline import NS
from agent.pipeline.avoid import MIN_HORIZON_S, neighbour_from
from agent.pipeline.manual import ManualDrive, ManualLimits
from agent.pipeline.quad_estimate import QuadEstimation, own_quad_fixes
from agent.planning.astar import PlanStatus
from agent.planning.astar3d import VoxelPlanner, WorldPath3D
from agent.planning.fence import fenced_voxel_grid
from agent.planning.flight_plan import FlightMapParams, FlightPlanner
from agent.planning.flight_replan import remaining_path
from agent.quad_manual import QuadManual
from agent.quad_reports import Flying, QuadOutbox, vec3
from agent.quad_tasks import QuadSurveillance
from agent.sightings import forward_sightings
from messages.central import BidRequest
from messages.command import Drive, Follow, FollowRoute, GoTo, Hold, Land, Patrol, Release
from messages.fence import Geofence, GeofenceSpec
from messages.keys import Keys
from messages.operator import ManualControl
from messages.scenario import Scenario, find_vehicle
from messages.sim import Actuation, CameraFrame, Sensors
from messages.vehicle import (
    Bid,
    BidCost,
    Intent,
    Mode,
)

LANDED_BELOW_M = 0.05  # estimated height under which a descending vehicle is down
YAW_RATE_RADPS = 0.8  # how fast the yaw setpoint turns toward the direction of travel
TURN_YAW_ABOVE_MPS = 0.3  # horizontal feed-forward speed above which the yaw follows it
# The carrot feeds velocity forward, not acceleration: while it speeds up or slows down the
# velocity loop lags and its integrator winds up, then pulls the hover off by 10-20 cm for a
# couple of seconds after arrival (the cascade's default 1.0). Horizontal steady forces (an
# accelerometer bias) are the position filter's to estimate, so a small integral suffices.
HORIZONTAL_VELOCITY_KI_PER_S2 = 0.2
DEFAULT_DT_S = 0.01  # the first tick's length, before two stamps give it


def cascade_params(scenario: Scenario) -> CascadeParams:
    """The cascade's vehicle constants from the scenario's [quadrotor] section."""
    q = scenario.quadrotor
    mixer = MixerParams(
        thrust_coefficient_n_s2=q.thrust_coefficient_ns2,
        drag_coefficient_n_m_s2=q.drag_coefficient_nms2,
        arm_length_m=q.arm_length_m,
        min_rotor_speed_radps=q.min_rotor_speed_radps,
        max_rotor_speed_radps=q.max_rotor_speed_radps,
    )
    return CascadeParams(
        mass_kg=q.mass_kg,
        inertia_kg_m2=(q.ixx_kgm2, q.iyy_kgm2, q.izz_kgm2),
        mixer=mixer,
        gravity_mps2=q.gravity_mps2,
        velocity=VelocityGains(ki_per_s2=(HORIZONTAL_VELOCITY_KI_PER_S2, 2.0)),
    )


class QuadAgentNode:
    """One quadrotor's agent."""

    def __init__(self, vehicle_id: int, scenario: Scenario, config: AgentConfig, keys: Keys):
        self.vehicle_id, self.scenario, self.config, self.keys = vehicle_id, scenario, config, keys
        start, flight, quad = find_vehicle(scenario, vehicle_id), config.flight, scenario.quadrotor
        self.start_m = (start.x_m, start.y_m, start.z_m)
        self.deadlines = DeadlineMonitor()  # measured by the shell; not yet in its diagnosis
        self.estimation = QuadEstimation(self.start_m, config.camera_std_m, flight.align_s)
        self.map_params = FlightMapParams(
            voxel_m=flight.voxel_m,
            clearance_m=quad.body_radius_m + flight.inflation_margin_m,
            floor_m=flight.floor_margin_m,
            ceiling_m=flight.ceiling_m,
            cruise_m=flight.cruise_altitude_m,
        )
        self.planner = self._flight_planner(scenario.geofence)
        self.fence_version = 0  # central's run-time Geofence applied (0: the scenario's)
        self.replans = 0  # legs planned again because range returns blocked them
        self.carrot_params = Carrot3DParams(
            max_speed_mps=flight.max_speed_mps,
            max_climb_mps=flight.max_climb_mps,
            look_ahead_m=flight.look_ahead_m,
            arrival_tolerance_m=flight.arrival_tolerance_m,
            arrival_speed_mps=flight.arrival_speed_mps,
        )
        self.tracker: Carrot3D | None = None
        self.path_m = np.zeros((0, 3))
        self.cascade = QuadCascade(cascade_params(scenario))
        self.mission = Mission()
        self.inbound = AgentInbound(vehicle_id, keys, scenario.map)  # agent/inbound.py
        self.central = CentralWatch(config.central_timeout_s)
        self.outbox = QuadOutbox(
            vehicle_id, keys, config.state_rate_hz, config.avoidance.share_rate_hz
        )
        settings = config.avoidance
        drca = dataclasses.replace(
            settings.drca, max_speed_mps=flight.max_speed_mps, max_lateral_offset_m=0.8
        )
        self.avoider = Drca(drca) if settings.method == "drca" else NoAvoidance(drca)
        self.avoid_params = drca
        self.priority, self.body_radius_m = start.priority, quad.body_radius_m
        radio_rng = np.random.default_rng([abs(scenario.seed), vehicle_id])
        self.neighbours = NeighbourTable(vehicle_id, radio_rng)
        self.airborne = start.z_m > 0.0
        self.hold_m: tuple[float, float, float] | None = None
        self.yaw_sp = start.yaw_rad
        self.estimate: QuadEstimate | None = None
        self.last_carrot: CarrotOutput | None = None
        self.avoid_velocity: np.ndarray | None = None
        self.last_feed: np.ndarray | None = None  # the carrot's velocity at the last tick
        kp_h, kp_v = self.cascade.params.velocity.kp_per_s
        self.velocity_kp = np.array([kp_h, kp_h, kp_v])
        self.conflicts: tuple[int, ...] = ()
        self.stuck = False
        self.battery_fraction = 1.0
        self.diagnoser = QuadDiagnoser(quad)
        self.diagnosis: Diagnosis = HEALTHY
        self.commanded = np.zeros(4)  # rotor speeds sent last tick: applied over the next
        self.descent: TwoRotorDescent | None = None  # a rotor died: down on two
        self.distance_m = 0.0
        self.ticks = 0
        self.tasks = QuadSurveillance(scenario, flight, quad.body_radius_m)  # quad_tasks.py
        # by hand (mode "driven", agent/quad_manual.py): within the flight's limits
        limits = ManualLimits(flight.max_speed_mps, YAW_RATE_RADPS, flight.max_climb_mps)
        self.manual, self.quad_manual = ManualDrive(limits), QuadManual()

    # what the batch run and tests read
    @property
    def mode(self) -> Mode:
        return self.mission.mode

    @property
    def visited(self) -> list[str]:
        return self.mission.visited

    # -- the step --------------------------------------------------------------------------
    def step(self, inbox: list[Any]) -> list[tuple[str, Any]]:
        """Handle everything that arrived; on Sensors, run the tick's stages and actuate."""
        last_id = self.mission.last_command_id
        inbox = self.inbound.admit(inbox, self.estimation.last_stamp_ns, last_id)
        out: list[tuple[str, Any]] = []
        mode_before, visited_before = self.mission.mode, len(self.mission.visited)
        reading: Sensors | None = None
        for message in inbox:
            match message:
                case Sensors() if message.vehicle_id == self.vehicle_id:
                    reading = message
                    self.tasks.target.add_sightings(message.sightings)
                    self.neighbours.set_radio(
                        message.neighbour_delay_s, message.neighbour_drop_fraction
                    )
                case Intent():
                    self.neighbours.receive(message, self._now_s())
                case CameraFrame():
                    self.estimation.add_fixes(own_quad_fixes(message, self.vehicle_id))
                    self.tasks.target.add_frame(message)
                case (
                    GoTo() | Hold() | Land() | FollowRoute() | Release() | Follow() | Patrol()
                    | Drive()
                ) if message.vehicle_id == self.vehicle_id:
                    self._command(message)
                case ManualControl() if message.vehicle_id == self.vehicle_id:
                    self.manual.receive(message)
                case BidRequest():
                    out.append(self._bid(message))
                case Geofence() if message.version > self.fence_version:
                    self._set_fence(message)
        out += forward_sightings(self.outbox.stamper, self.keys, self.vehicle_id, [reading])
        actuation = None
        if reading is not None:
            actuation = self._tick(reading)
            changed = self.mission.mode != mode_before
            out += self.outbox.intent(reading.header.stamp_ns, changed, self._flying())
        changed = self.mission.mode != mode_before or len(self.mission.visited) != visited_before
        stamp = self.estimation.last_stamp_ns
        reports = self.outbox.reports(
            stamp, changed, self.mission, self._flying(), self.path_m, self.diagnosis
        )
        out += acknowledging(reports, self.fence_version)  # the Geofence version applied
        # the actuation last: in lockstep the sim's barrier follows it, so central has heard
        # every report of this tick when the barrier reaches it (one router keeps the order)
        return out + ([actuation] if actuation is not None else [])

    def _flight_planner(self, fence: GeofenceSpec) -> FlightPlanner:
        """The voxel map of the known boxes with the fence's voxels (agent/planning/fence.py:
        keep-out zones in their height bands, the keep-in's outside at every height)."""
        planner = FlightPlanner.for_map(self.scenario.map, self.map_params)
        if not fence.active:
            return planner
        fenced = fenced_voxel_grid(planner.grid, fence, self.map_params.clearance_m)
        return FlightPlanner(fenced, self.map_params, planner.known)

    def _set_fence(self, message: Geofence) -> None:
        """Central's new geofence: the map again (the buildings the range sensor found are
        lost with the old one), and a leg under way planned afresh on it."""
        self.fence_version = message.version
        self.planner = self._flight_planner(message.fence)
        goal = self.goal_m()
        if self.mission.mode is Mode.GOING and goal is not None and self.tracker is not None:
            self._follow(self.planner.leg(self._position(), goal))

    def _now_s(self) -> float:
        return (self.estimation.last_stamp_ns or 0) / NS

    def _position(self) -> tuple[float, float, float]:
        if self.estimate is None:
            return self.start_m
        p = self.estimate.position_m
        return (float(p[0]), float(p[1]), float(p[2]))

    def _tick(self, reading: Sensors) -> tuple[str, Actuation]:
        """Estimate, track, avoid, control, diagnose: the rotor speeds for this tick."""
        self.ticks += 1
        previous, last_ns = self._position(), self.estimation.last_stamp_ns
        dt_s = (reading.header.stamp_ns - last_ns) / NS if last_ns is not None else 0.0
        dt_s = dt_s if 0.0 < dt_s < 1.0 else DEFAULT_DT_S
        self.estimate = self.estimation.step(reading)
        if reading.range_hits_xyz:
            self._map_range_hits(reading.range_hits_xyz)
        self.distance_m += math.dist(previous, self._position())
        self.battery_fraction = reading.battery_fraction
        self._diagnose(reading)
        rotors = self._control(dt_s)
        self.commanded = np.array(rotors)
        return self.outbox.actuation(reading.header.stamp_ns, reading.tick, rotors)

    def _diagnose(self, reading: Sensors) -> None:
        """Self-diagnosis on this tick's readings (agent/health/quad_diagnosis.py); a critical
        fault lands the vehicle (central reassigns its task), a dead rotor on two rotors."""
        estimate = self.estimate
        if estimate is None:
            return
        rotation = rotation_from_euler(*estimate.attitude_rad)
        observation = QuadObservation(
            now_s=reading.header.stamp_ns / NS,
            airborne=self.airborne,
            imu=reading.imu,
            command_radps=self.commanded,
            gyro_bias_radps=np.asarray(estimate.gyro_bias_radps),
            accel_bias_body_mps2=rotation.T @ np.asarray(estimate.accel_bias_world_mps2),
            accel_bias_world_mps2=np.asarray(estimate.accel_bias_world_mps2),
            altitude_m=float(estimate.position_m[2]),
            barometer_m=reading.barometer_altitude_m,
            battery_fraction=reading.battery_fraction,
            battery_voltage_v=reading.battery_voltage_v,
            electrical_power_w=electrical_power_w(self.scenario.quadrotor, self.commanded),
            velocity_integral_mps2=self.cascade.velocity_integral_mps2,
            fix_received=self.estimation.fixes_applied > 0,
            velocity_mps=np.asarray(estimate.velocity_mps),
        )
        before = self.diagnosis.level
        self.diagnosis = self.diagnoser.observe(observation)
        # an inconsistent barometer is left out of the estimate (the camera holds the height)
        self.estimation.use_barometer = "baro_inconsistent" not in self.diagnosis.codes
        dead = self.diagnoser.dead_rotor
        if dead is not None and self.descent is None and self.airborne:
            self.descent = TwoRotorDescent(self.scenario.quadrotor, dead)
        if self.diagnosis.level == "critical" and before != "critical":
            self._carry_out(self.mission.on(Event.CRITICAL_FAULT))

    def _map_range_hits(self, hits_xyz: tuple[tuple[float, float, float], ...]) -> None:
        """Add the 3D range returns to the map; a leg being flown that they now block is
        planned again from the estimate to goal_m() (agent/planning/flight_replan.py)."""
        goal = self.goal_m()
        if not self.planner.observe(np.array(hits_xyz)) or goal is None:
            return
        if self.mission.mode is not Mode.GOING or self.tracker is None:
            return
        progress_m = self.last_carrot.progress_m if self.last_carrot is not None else 0.0
        if self.planner.blocked(remaining_path(self.tracker.points, progress_m)):
            self.replans += 1
            self._follow(self.planner.leg(self._position(), goal))

    def _control(self, dt_s: float) -> tuple[float, float, float, float]:
        """The cascade on the estimate toward this tick's setpoint; motors off on the ground."""
        estimate = self.estimate
        if estimate is not None and self.descent is None and self.mission.mode is Mode.DRIVEN:
            return self._drive(estimate, dt_s)
        if estimate is None or not self.airborne:
            self.cascade.reset()
            return (0.0, 0.0, 0.0, 0.0)
        if self.descent is not None:
            if estimate.position_m[2] < LANDED_BELOW_M and abs(estimate.velocity_mps[2]) < 0.15:
                self.airborne = False
                return (0.0, 0.0, 0.0, 0.0)
            return self.descent.update(
                estimate.attitude_rad,
                estimate.rates_radps,
                float(estimate.velocity_mps[2]),
                float(estimate.position_m[2]),
            )
        setpoint = self._setpoint(estimate, dt_s)
        if setpoint is None:
            self.cascade.reset()
            return (0.0, 0.0, 0.0, 0.0)
        output = self.cascade.update(estimate, setpoint, dt_s)
        w = output.rotor_speeds_radps
        return (float(w[0]), float(w[1]), float(w[2]), float(w[3]))

    def _drive(self, estimate: QuadEstimate, dt_s: float) -> tuple[float, float, float, float]:
        """By hand (agent/quad_manual.py): the operator's setpoint through the cascade."""
        setpoint = self.manual.step(self._now_s())
        self.mission.manual_hold, self.hold_m = setpoint.held, None  # a Hold hovers at here
        here = np.asarray(estimate.position_m, dtype=float)
        out = self.quad_manual.step(setpoint, here, self.yaw_sp, self.airborne, dt_s, self._is_free)
        self.airborne, self.yaw_sp = out.airborne, out.yaw_rad
        if not out.airborne:
            self.cascade.reset()
            return (0.0, 0.0, 0.0, 0.0)
        target = PositionSetpoint(out.position_m, out.velocity_mps, out.yaw_rad)
        w = self.cascade.update(estimate, target, dt_s).rotor_speeds_radps
        return (float(w[0]), float(w[1]), float(w[2]), float(w[3]))

    def _setpoint(self, estimate: QuadEstimate, dt_s: float) -> PositionSetpoint | None:
        """Track the carrot while going, hover at the hold point, or descend to land."""
        here = np.asarray(estimate.position_m, dtype=float)
        velocity = np.asarray(estimate.velocity_mps, dtype=float)
        if self.mission.mode is Mode.FOLLOWING:
            trailing = self._trail(here, velocity, dt_s)
            if trailing is not None:
                return trailing
        flying = self.mission.mode in (Mode.GOING, Mode.PATROLLING)
        if flying and self.tracker is not None:
            carrot = self.tracker.step(here, float(np.linalg.norm(velocity)), dt_s, self._now_s())
            self.last_carrot = carrot
            if self.ticks % self.config.flight.outer_every == 0:
                self._avoid(here, velocity, carrot)
            if carrot.arrived and self.mission.mode is Mode.PATROLLING:
                self._fly_patrol(self.tasks.piece + 1)  # the next piece, lap after lap
            elif carrot.arrived:
                self.hold_m = carrot.carrot_m
                self._carry_out(self.mission.arrived(self.central_lost()))
            target, feed = np.array(carrot.carrot_m), np.array(carrot.velocity_mps)
            feed = feed + self._acceleration_lead(feed, dt_s)
            if self.avoid_velocity is not None:
                feed = self.avoid_velocity
                target = here + feed * 0.2
            self._turn_yaw(feed, dt_s)
            return PositionSetpoint(vec3(target), vec3(feed), self.yaw_sp)
        if self.hold_m is None:
            self.hold_m = vec3(here)
        if self.mission.mode is Mode.LANDED:
            x, y, z = self.hold_m
            speed = self.config.flight.land_speed_mps
            self.hold_m = (x, y, max(z - speed * dt_s, -0.2))
            if here[2] < LANDED_BELOW_M and abs(velocity[2]) < 0.15:
                self.airborne = False
                return None
            return PositionSetpoint(
                self.hold_m, (0.0, 0.0, -speed if z > -0.2 else 0.0), self.yaw_sp
            )
        return PositionSetpoint(self.hold_m, (0.0, 0.0, 0.0), self.yaw_sp)

    def _trail(
        self, here: np.ndarray, velocity: np.ndarray, dt_s: float
    ) -> PositionSetpoint | None:
        """Following: eq. 3 as a velocity setpoint (agent/quad_tasks.py), kept off the
        buildings and inside the keep-in zone, through DRCA; None (hover where it is) with no
        fresh estimate of the target."""
        feed = self.tasks.feed(here, self._now_s(), self._is_free)
        if feed is None:
            return None
        if self.ticks % self.config.flight.outer_every == 0:
            speed = math.hypot(feed[0], feed[1])
            carrot = here + (feed / speed if speed > 1e-6 else np.zeros(3))
            self._avoid_toward(here, velocity, carrot, speed, speed * self.avoid_params.horizon_s)
        if self.avoid_velocity is not None:
            feed = self.avoid_velocity
        self.hold_m = None  # a lost target is held where the vehicle is then
        self._turn_yaw(feed, dt_s)
        return PositionSetpoint(vec3(here + feed * 0.2), vec3(feed), self.yaw_sp)

    def _acceleration_lead(self, velocity_mps: np.ndarray, dt_s: float) -> np.ndarray:
        """The carrot's acceleration fed forward through the velocity loop: the cascade takes
        no acceleration setpoint, but its velocity loop turns an error e into kp e of
        acceleration, so a velocity setpoint ahead by a / kp asks for the carrot's a at once
        (without it the vehicle overshoots the goal by ~15 cm on a 0.5 m/s^2 stop)."""
        previous = self.last_feed if self.last_feed is not None else velocity_mps
        self.last_feed = velocity_mps
        acceleration = (velocity_mps - previous) / dt_s if dt_s > 0 else np.zeros(3)
        return acceleration / self.velocity_kp

    def _turn_yaw(self, feed: np.ndarray, dt_s: float) -> None:
        if math.hypot(feed[0], feed[1]) < TURN_YAW_ABOVE_MPS:
            return
        wanted = math.atan2(feed[1], feed[0])
        error = (wanted - self.yaw_sp + math.pi) % (2 * math.pi) - math.pi
        step = YAW_RATE_RADPS * dt_s
        self.yaw_sp += max(-step, min(step, error))
        self.yaw_sp = (self.yaw_sp + math.pi) % (2 * math.pi) - math.pi

    def _avoid(self, here: np.ndarray, velocity: np.ndarray, carrot: CarrotOutput) -> None:
        """DRCA in 3D on a carrot 1 m ahead on the path: a velocity override while dodging."""
        assert self.tracker is not None
        ahead = self.tracker.point(min(self.tracker.length_m, carrot.progress_m + 1.0))
        # not the carrot's own speed: that is 0 while the leash holds it for a vehicle held
        # back, which would switch avoidance off and leave the position loop pulling the
        # vehicle to a carrot beyond the neighbour that held it (a contact in the MAVLink run)
        preferred = carrot.wanted_speed_mps
        remaining_m = self.tracker.length_m - carrot.progress_m
        self._avoid_toward(here, velocity, np.asarray(ahead), preferred, remaining_m)

    def _avoid_toward(
        self,
        here: np.ndarray,
        velocity: np.ndarray,
        ahead: np.ndarray,
        preferred: float,
        remaining_m: float,
    ) -> None:
        """DRCA toward the point ahead at the preferred speed, remaining_m from its stop."""
        now_s = self._now_s()
        near = self.neighbours.within(
            here[0], here[1], self.config.avoidance.neighbour_range_m, now_s
        )
        own = OwnVehicle(self.vehicle_id, here, velocity, self.priority, self.body_radius_m)
        horizon_s = self.avoid_params.horizon_s
        # look for conflicts until this vehicle stops at its goal, not beyond (as on the ground)
        until_stop_s = remaining_m / max(preferred, 1e-3)
        look_s = min(horizon_s, max(until_stop_s, MIN_HORIZON_S))
        self.avoider.params = dataclasses.replace(
            self.avoid_params,
            horizon_s=look_s,
            safety_horizon_s=min(look_s, self.avoid_params.safety_horizon_s),
        )
        neighbours = [neighbour_from(i, horizon_s, dims=3) for i in near]
        result = self.avoider.step(own, ahead, preferred, neighbours, now_s, self._is_free)
        self.conflicts, self.stuck = result.conflicts, result.stuck
        if not result.active:
            self.avoid_velocity = None
            return
        heading = result.carrot_m - here
        norm = float(np.linalg.norm(heading))
        self.avoid_velocity = heading / norm * result.speed_mps if norm > 1e-6 else np.zeros(3)

    def _is_free(self, point_m: np.ndarray) -> bool:
        grid = self.planner.grid
        cell = grid.spec.world_to_voxel(*(float(v) for v in point_m))
        return bool(grid.spec.in_bounds(*cell) and not grid.inflated[cell])

    # -- the mission -----------------------------------------------------------------------
    def goal_m(self) -> tuple[float, float, float] | None:
        """The current stop in 3D: the z_m of its command or of its scenario target, else the
        cruise altitude."""
        goal = self.mission.goal_xy
        if goal is None:
            return None
        z = self.config.flight.cruise_altitude_m
        for target in self.scenario.targets:
            if target.id == self.mission.task_id and target.z_m is not None:
                z = target.z_m
        route = self.mission.route
        if route and route[0].z_m is not None:  # an operator's `swarm target add --z`
            z = route[0].z_m
        return (goal[0], goal[1], z)

    def _command(self, command: Command) -> None:
        effect = self.mission.command(command)
        if effect is Effect.PATROL and isinstance(command, Patrol):
            self._start_patrol(command)
        elif effect is not None:
            self._carry_out(effect)
            if effect is Effect.START_FOLLOW and isinstance(command, Follow):
                self.tasks.target.inside = keep_in_test(command.keep_in, self.inbound.spec)

    def _start_patrol(self, command: Patrol) -> None:
        """Plan the zone's loop (agent/quad_tasks.py) and climb onto it; a zone with no loop
        leaves the vehicle idle (hovering, or on the ground)."""
        self._carry_out(Effect.STOP)
        if self.tasks.plan(command, self._position()):
            self._fly_patrol(-1)
        else:
            self.mission.on(Event.RELEASE)

    def _fly_patrol(self, piece: int) -> None:
        """Fly piece k of the patrol at the cruise altitude (-1: the climb onto the loop)."""
        points = self.tasks.points(piece, self._position(), self.planner)
        self.tracker = Carrot3D(self.carrot_params, points)
        self.path_m, self.outbox.new_path, self.airborne = points, True, True
        self.hold_m, self.avoid_velocity, self.last_feed = None, None, None

    def _carry_out(self, effect: Effect, path: WorldPath3D | None = None) -> None:
        match effect:
            case Effect.START_LEG:
                goal = self.goal_m()
                assert goal is not None  # the mission set it as the leg started
                self._follow(self.planner.leg(self._position(), goal))
            case Effect.FOLLOW if path is not None:
                self.tracker = Carrot3D(self.carrot_params, path.points_xyz)
                arrive_at_s, now_s = self.mission.arrive_at_s, self._now_s()
                if arrive_at_s is not None and arrive_at_s > now_s:  # a rendezvous: timed
                    self.tracker.schedule(now_s, arrive_at_s)
                self.path_m, self.outbox.new_path, self.airborne = path.points_xyz, True, True
                self.hold_m, self.avoid_velocity, self.last_feed = None, None, None
            case Effect.STOP | Effect.DROP_TASK | Effect.START_FOLLOW | Effect.DRIVE:
                if self.tracker is not None and self.last_carrot is not None:
                    self.hold_m = self.last_carrot.carrot_m
                self.tracker, self.avoid_velocity, self.tasks.loop = None, None, None
                if effect is Effect.START_FOLLOW and self.mission.task_id:
                    self.tasks.target.start(self.mission.task_id)
                    self.airborne = True  # a follower on the ground takes off (quad_tasks.py)
                elif effect in (Effect.DROP_TASK, Effect.DRIVE):
                    self.tasks.target.stop()
                if effect is Effect.DRIVE:
                    self.manual.start()

    def _follow(self, path: WorldPath3D) -> None:
        event = Event.PATH_OK if path.status is PlanStatus.OK else Event.PATH_BLOCKED
        self._carry_out(self.mission.on(event), path)

    def resync(self) -> None:
        """As AgentNode.resync: after a gap in its own running it holds until central confirms."""
        if self.mission.mode in (Mode.GOING, Mode.BLOCKED):
            self._carry_out(self.mission.on(Event.HOLD))

    def set_central_alive(self, alive: bool) -> None:
        self.central.set_alive(alive, self.estimation.last_stamp_ns or 0)

    def central_lost(self) -> bool:
        return self.central.lost(self.estimation.last_stamp_ns)

    def _bid(self, request: BidRequest) -> tuple[str, Bid]:
        """3D path lengths to each target, from here (on the ground: with the climb), and the
        shortest time the carrot can fly each (central fixes a rendezvous time from it)."""
        costs: list[BidCost] = []
        mode = self.mission.mode
        if mode in BIDDING_MODES:
            for target in request.targets:
                z = self.config.flight.cruise_altitude_m
                for spec in self.scenario.targets:
                    if spec.id == target.target_id and spec.z_m is not None:
                        z = spec.z_m
                path = self.planner.leg(self._position(), (target.x_m, target.y_m, z))
                ok = path.status is PlanStatus.OK
                costs.append(
                    BidCost(
                        target_id=target.target_id,
                        reachable=ok,
                        path_length_m=path.length_m if ok else -1.0,
                        min_travel_s=(
                            min_duration_s(self.carrot_params, path.points_xyz) if ok else -1.0
                        ),
                    )
                )
        stamp_ns = self.estimation.last_stamp_ns or 0
        return self.outbox.bid(stamp_ns, request.round_id, mode in FREE_MODES, tuple(costs))

    def stop_actuation(self) -> Actuation:
        """Motors off, for the failsafe when the vehicle link goes silent (tick -1)."""
        self.cascade.reset()
        stamp_ns = self.estimation.last_stamp_ns or 0
        return self.outbox.actuation(stamp_ns, -1, (0.0, 0.0, 0.0, 0.0))[1]

    def warm_up(self) -> None:
        """Compile the voxel search and its map edits now (the edit on a throwaway 3x3x3
        volume, so that this vehicle's map stays as it is): the first bid does not stall a tick."""
        self.planner.leg(self.start_m, (self.start_m[0], self.start_m[1], self.map_params.cruise_m))
        VoxelPlanner(np.zeros((3, 3, 3), dtype=bool)).block(np.array([[1, 1, 1]]))

    # -- reports ---------------------------------------------------------------------------
    def _flying(self) -> Flying:
        flying = self.mission.mode in (Mode.GOING, Mode.PATROLLING)
        going = flying and self.tracker is not None
        return Flying(
            position_m=self._position(),
            estimate=self.estimate,
            guidance=self.last_carrot if going else None,
            priority=self.priority,
            body_radius_m=self.body_radius_m,
            stuck=self.stuck,
            conflicts=self.conflicts,
            distance_m=self.distance_m,
        )
