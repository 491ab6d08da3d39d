"""The onboard agent: one vehicle's tick as a pipeline of stages (agent/pipeline/),
estimate -> map and plan -> track (carrot) -> avoid -> control -> diagnose, around a mission
(agent/mission.py) whose modes the commands and the tick's findings move.

`AgentNode.step(inbox) -> outbox` takes the messages that arrived since the last step and
returns (key, message) pairs to publish. Time is the sim/vehicle time carried by Sensors. No
Zenoh here: the process shell (agent/process.py), a batch simulator or a test drives it.
"""

from __future__ import annotations

import dataclasses
from operator import attrgetter
from typing import Any

import numpy as np

from agent.avoidance import Drca, Neighbour, NoAvoidance
from agent.bidding import Bidder
from agent.config import AgentConfig
from agent.fence_ack import acknowledging
from agent.guidance.pure_pursuit import GuidanceOutput
from agent.guidance.shield import WallShield
from agent.health.deadlines import OVERLOADED, DeadlineMonitor
from agent.inbound import AgentInbound
from agent.mission import MOVING, CentralWatch, Command, Effect, Event, Mission
from agent.neighbours import NeighbourTable
from agent.patrol import PatrolLoop, keep_in_test, patrol_radius_m, plan_patrol, zone_mask
from agent.pipeline import NS
from agent.pipeline.avoid import Avoidance, AvoidInput, neighbour_from
from agent.pipeline.control import Control, ControlInput
from agent.pipeline.diagnose import DiagnoseInput, SelfDiagnosis
from agent.pipeline.estimate import Estimate, EstimateInput, Estimation, ekf_params, own_fixes
from agent.pipeline.follow import Following, FollowInput
from agent.pipeline.geofence import FenceGuard
from agent.pipeline.manual import ManualDrive, ManualLimits, fenced_speed_mps
from agent.pipeline.plan import MapAndPlan, MapInput
from agent.pipeline.track import Tracking, TrackInput
from agent.planning.astar import PlanStatus, WorldPath
from agent.reports import Before, Outbox
from agent.sightings import forward_sightings
from messages.central import BidRequest
from messages.command import Drive, Follow, FollowRoute, GoTo, Hold, Land, Patrol, Release
from messages.fence import Geofence
from messages.keys import Keys
from messages.operator import ManualControl
from messages.scenario import Scenario, find_vehicle
from messages.sim import Actuation, CameraFrame, Sensors
from messages.vehicle import Bid, Intent, Mode

# A neighbour whose Intent puts it higher than this (m, world z) flies above a ground robot's
# 10 cm body with a quadrotor's rotor span of room to spare: not a conflict in the plane.
# Ground robots report z = 0, so a ground-only swarm is unaffected.
FLYING_ABOVE_M = 0.5


class AgentNode:
    """One vehicle's agent: the stages' state, the mission, and what is due to publish."""

    # what the shell, the batch run and the tests read, read-only, from where it lives
    mode = property(attrgetter("mission.mode"))
    task_id = property(attrgetter("mission.task_id"))
    goal_xy = property(attrgetter("mission.goal_xy"))
    visited = property(attrgetter("mission.visited"))
    estimator = property(attrgetter("estimation.ekf"))
    relocalisations = property(attrgetter("estimation.relocalisations"))
    health = property(attrgetter("diagnosis.health"))
    grid = property(attrgetter("planning.grid"))
    inflation_m = property(attrgetter("planning.inflation_m"))
    replanner = property(attrgetter("planning.replanner"))
    replans = property(attrgetter("planning.replans"))
    path_xy = property(attrgetter("tracking.path_xy"))

    def __init__(self, vehicle_id: int, scenario: Scenario, config: AgentConfig, keys: Keys):
        self.vehicle_id, self.scenario, self.config, self.keys = vehicle_id, scenario, config, keys
        start, vp = find_vehicle(scenario, vehicle_id), scenario.vehicle
        params = ekf_params(vp, config.wheel_speed_std_radps, config.camera_std_m)
        self.estimation = Estimation((start.x_m, start.y_m, start.yaw_rad), params)
        self.planning = MapAndPlan(scenario, vp.body_radius_m + config.inflation_margin_m)
        self.fence = FenceGuard.on(scenario.map, scenario.geofence, self.planning.inflation_m)
        self.fence_version = 0  # central's run-time Geofence applied (0: the scenario's)
        self.tracking = Tracking(config.pursuit)
        # The trailing law's wheel limit: the pure pursuit's cruise (0.35 of the motors' 0.45 m/s
        # by default), not the motors' top speed: a wheel asked for what its motor gives only at
        # full duty lags its setpoint, and self-diagnosis reads that lag as a wheel fault (a new
        # owner closing on its target in the zone handoff run: wheel_residual, degraded).
        top_mps = vp.max_wheel_speed_radps * vp.wheel_radius_m
        max_wheel_mps = min(top_mps, config.pursuit.max_speed_mps)
        self.following = Following(  # mode "following": the trailing law (issue 12)
            scenario.follow, scenario.map, vp.axle_length_m, max_wheel_mps
        )
        self.control = Control(config.wheel_pi, vp.max_wheel_speed_radps, vp.axle_length_m)
        pursuit = config.pursuit  # by hand (mode "driven"): no faster than it cruises
        self.manual = ManualDrive(ManualLimits(max_wheel_mps, pursuit.max_turn_rate_radps))
        self.shield = WallShield(scenario.map, vp.body_radius_m)
        self.diagnosis = SelfDiagnosis(config.diagnosis)
        self.deadlines = DeadlineMonitor()  # the shell tells it when readings come and go
        self.mission = Mission()
        self.inbound = AgentInbound(vehicle_id, keys, scenario.map)  # agent/inbound.py
        self.bidder = Bidder(config.pursuit)
        self.outbox = Outbox(vehicle_id, keys, config.state_rate_hz)
        self.central = CentralWatch(config.central_timeout_s)
        self.avoidance = self._avoidance(start.priority, vp.body_radius_m)
        radio_rng = np.random.default_rng([abs(scenario.seed), vehicle_id])  # the radio's losses
        self.neighbours = NeighbourTable(vehicle_id, radio_rng)
        self.intent_period_ns = int(NS / config.avoidance.share_rate_hz)
        self.detection = scenario.detection.ground  # its sector sets the patrol's lanes
        self.patrol: PatrolLoop | None = None
        self.patrol_piece = 0  # 0: the lead-in, then the loop's pieces in turn

    def _avoidance(self, priority: int, body_radius_m: float) -> Avoidance:
        settings = self.config.avoidance
        params = dataclasses.replace(settings.drca, max_speed_mps=self.config.pursuit.max_speed_mps)
        avoider = Drca(params) if settings.method == "drca" else NoAvoidance(params)
        return Avoidance(
            avoider,
            self.config.pursuit,
            self.vehicle_id,
            priority,
            body_radius_m,
            self.planning.is_free_xy,
        )

    # -- the step --------------------------------------------------------------------------
    def step(self, inbox: list[Any]) -> list[tuple[str, Any]]:
        """Handle everything that arrived; on Sensors, run the tick's stages and actuate."""
        last_id = self.mission.last_command_id
        inbox = self.inbound.admit(inbox, self.estimation.last_stamp_ns, last_id)
        out: list[tuple[str, Any]] = []
        before = Before.of(self.mission, self.diagnosis.health)
        sensors: list[Sensors] = []
        for message in inbox:
            match message:
                case Sensors() if message.vehicle_id == self.vehicle_id:
                    sensors.append(message)
                    self.following.add_sightings(message.sightings)
                    self.neighbours.set_radio(
                        message.neighbour_delay_s, message.neighbour_drop_fraction
                    )
                case Intent():
                    self.neighbours.receive(message, (self.estimation.last_stamp_ns or 0) / NS)
                case CameraFrame():
                    self.estimation.add_fixes(own_fixes(message, self.vehicle_id))
                    self.following.add_frame(message)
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
        estimates = [self._estimate_and_map(reading) for reading in sensors]
        out += forward_sightings(self.outbox.stamper, self.keys, self.vehicle_id, sensors)
        actuation = None
        if sensors:
            actuation = self._tick(sensors[-1], estimates[-1])
            out += self._intent(sensors[-1].header.stamp_ns, estimates[-1], before.mode)
        avoiding = (self.avoidance.last.stuck, self.avoidance.last.conflicts)
        health = self.diagnosis.health
        reports = self.outbox.reports(
            before, self.mission, self.estimation, self.tracking, health, avoiding, self.deadlines
        )
        out += acknowledging(reports, self.fence_version)  # the Geofence version applied
        # The actuation last, after the Intent and the reports: the neighbours hear them before
        # the next tick, and in lockstep the sim's barrier to central follows the actuation, so
        # central has every report of this tick when the barrier reaches it (one router keeps
        # each sender's order).
        return out + ([actuation] if actuation is not None else [])

    def _estimate_and_map(self, reading: Sensors) -> Estimate:
        """Stages 1-2, for every reading: estimate, then map its range hits (and replan)."""
        estimate = self.estimation.step(EstimateInput.of(reading))
        following = self.mission.mode == Mode.GOING and self.tracking.tracker is not None
        following = following and not self.fence.returning  # the way back is not replanned
        goal_xy, hits_xy = self.mission.goal_xy if following else None, reading.range_hits_xy
        here_xy = (estimate.x_m, estimate.y_m)
        mapped = self.planning.update(MapInput(here_xy, hits_xy, self.tracking.path_xy, goal_xy))
        if mapped.replanned is not None:
            self._follow(mapped.replanned)
        return estimate

    def _tick(self, reading: Sensors, estimate: Estimate) -> tuple[str, Actuation]:
        """Stages 3-6 on the newest reading: track, avoid, control, diagnose; the actuation."""
        now_s = reading.header.stamp_ns / NS
        fence = self.fence.step(estimate.x_m, estimate.y_m, now_s, self.planning.grid)
        if fence.way_back is not None:  # outside the keep-in: hold, then come back
            self._follow_way_back(fence.way_back)
        elif fence.outside and not self.fence.returning:
            self.tracking.stop()  # no way back found yet: hold
        going = self.mission.mode in MOVING or self.fence.returning
        # go gently while the radii are not learned yet, or while this agent cannot keep up
        # with its ticks (each late tick drives on older commands: paper V, degrade gracefully)
        overloaded = OVERLOADED in self.diagnosis.health.codes
        cautious = None in estimate.radius_ratios
        track = self.tracking.step(TrackInput(estimate.pose, now_s, going, cautious, overloaded))
        if track.arrived and self.fence.returning:
            self._back_inside()
        elif track.arrived and self.mission.mode is Mode.PATROLLING and self.patrol is not None:
            self._follow_patrol(self.patrol_piece + 1)  # the next piece (agent/patrol.py)
        elif track.arrived:
            self._carry_out(self.mission.arrived(self.central_lost()))
        neighbours, command = self._neighbours(now_s), track.command
        if self.mission.mode == Mode.FOLLOWING and not self.fence.returning:  # trailing law
            others = tuple((float(n.position_m[0]), float(n.position_m[1])) for n in neighbours)
            command = self.following.step(FollowInput(estimate.pose, now_s, others))
        driven = self.mission.mode is Mode.DRIVEN
        avoided = self.avoidance.step(
            AvoidInput(
                pose=estimate.pose,
                velocity_xy_mps=estimate.velocity_xy_mps,
                command=None if driven else command,
                neighbours=neighbours,
                now_s=now_s,
            )
        )
        # by hand, the operator's setpoint stands for DRCA's (the wall shield still holds)
        command = self._manual(now_s, estimate.pose) if driven else avoided.command
        if driven and command is not None:  # by hand too, never into the fence
            speed = fenced_speed_mps(self.planning.grid.is_free_xy, estimate.pose,
                                     command.speed_mps)
            command = dataclasses.replace(command, speed_mps=speed)
        if command is not None:  # never toward a wall it is close to (agent/guidance/shield.py)
            speed = self.shield.speed_mps(
                estimate.pose, command.speed_mps, reading.range_hits_xy, command.turn_rate_radps
            )
            if speed != command.speed_mps:
                command = dataclasses.replace(command, speed_mps=speed)
        measured_radps = (reading.wheel_left_radps, reading.wheel_right_radps)
        landed = self.mission.mode == Mode.LANDED
        radii_m = estimate.radii_m
        if driven and cautious:  # by hand, half-learned radii turn it: the nominal drive straight
            radii_m = (self.scenario.vehicle.wheel_radius_m,) * 2
        control = self.control.step(
            ControlInput(
                command,
                landed,
                radii_m,
                measured_radps,
                estimate.dt_s,
                overloaded=overloaded,
            )
        )
        health = self.diagnosis.step(
            DiagnoseInput(
                now_s=now_s,
                control=control,
                measured_radps=measured_radps,
                encoders_valid=reading.encoders_valid,
                nis=estimate.nis,
                battery_fraction=reading.battery_fraction,
                radius_ratios=estimate.radius_ratios,
                judge_wheels=self.deadlines.judge_wheels,
                extra=tuple(
                    c for c in (self.deadlines.condition(), fence.condition) if c is not None
                ),
            )
        )
        if health.level == "critical":  # paper V: a critical fault stops the task and lands
            self._carry_out(self.mission.on(Event.CRITICAL_FAULT))
        stamp_ns, duties = reading.header.stamp_ns, (control.duty_left, control.duty_right)
        return self.outbox.actuation(stamp_ns, reading.tick, *duties)

    def _manual(self, now_s: float, pose: tuple[float, float, float]) -> GuidanceOutput | None:
        """The operator's setpoint as a body command (None: the dead-man holds it)."""
        setpoint = self.manual.step(now_s)
        self.mission.manual_hold = setpoint.held
        if setpoint.held:
            return None
        here = (pose[0], pose[1])
        return GuidanceOutput(setpoint.forward_mps, setpoint.yaw_rate_radps, here, 0.0, 0.0, False)

    def _neighbours(self, now_s: float) -> tuple[Neighbour, ...]:
        """The other vehicles within range that this vehicle has heard of, for avoidance."""
        x, y = self.estimation.position_xy
        # Only the neighbours' Intents of earlier ticks: one of this very tick may or may not
        # have come yet (their steps run side by side), and lockstep must not depend on which.
        range_m, now_ns = self.config.avoidance.neighbour_range_m, round(now_s * NS)
        near = self.neighbours.within(x, y, range_m, now_s, before_ns=now_ns)
        horizon_s = self.config.avoidance.drca.horizon_s
        return tuple(
            neighbour_from(intent, horizon_s)
            for intent in near
            if intent.position_m[2] <= FLYING_ABOVE_M  # a quadrotor overhead is no conflict
        )

    def _intent(self, stamp_ns: int, estimate: Estimate, mode_before: Mode) -> list[Any]:
        """This vehicle's Intent for the others, at share_rate_hz and on a mode change."""
        changed = self.mission.mode != mode_before
        if not self.outbox.intent_due(stamp_ns, self.intent_period_ns, changed):
            return []
        avoided = self.avoidance.last
        here = (estimate.x_m, estimate.y_m)
        command = avoided.command
        moving = command is not None and self.mission.mode in (*MOVING, Mode.FOLLOWING)
        carrot = command.carrot_xy if command is not None else here
        velocity = estimate.velocity_xy_mps
        own = (self.avoidance.priority, self.avoidance.body_radius_m)
        remaining_m = command.remaining_m if moving and command is not None else 0.0
        return [
            self.outbox.intent(
                stamp_ns, here, velocity, carrot, own, (avoided.stuck, not moving), remaining_m
            )
        ]

    # -- the mission -----------------------------------------------------------------------
    def _set_fence(self, message: Geofence) -> None:
        """Central's new geofence: the map and the keep-in watch again, and a leg under way
        (or a way back) planned afresh on them."""
        self.fence_version = message.version
        returning = self.fence.returning
        self.planning.set_fence(message.fence)
        self.fence = FenceGuard.on(self.scenario.map, message.fence, self.planning.inflation_m)
        going = self.mission.mode in (Mode.GOING, Mode.BLOCKED)
        if returning:  # on its way back: to the nearest free point of the new map instead
            path = self.fence.way_back(self.estimation.position_xy, self.planning.grid)
            if path is not None:
                self.fence.returning = True
                self._follow_way_back(path)
            else:
                self._back_inside()
        elif going and self.mission.goal_xy is not None:
            self._back_inside()  # the leg planned afresh on the new map

    def _follow_way_back(self, path: WorldPath) -> None:
        now_s = (self.estimation.last_stamp_ns or 0) / NS
        self.tracking.follow(path.points_xy, self.fence.is_clear, now_s, None)
        self.outbox.new_path = True

    def _back_inside(self) -> None:
        """The way back inside the keep-in is done: go on with the task."""
        self.fence.back()
        self.tracking.stop()
        mode = self.mission.mode
        if mode in (Mode.GOING, Mode.BLOCKED) and self.mission.goal_xy is not None:
            self._start_leg(None)
        elif mode is Mode.PATROLLING and self.patrol is not None:
            self._follow_patrol(self.patrol_piece)

    def _command(self, command: Command) -> None:
        effect = self.mission.command(command)
        if effect is Effect.START_LEG and isinstance(command, GoTo):
            self._start_leg(self.bidder.path_for(command, self.estimation.position_xy))
        elif effect is Effect.PATROL and isinstance(command, Patrol):
            self._start_patrol(command)
        elif effect is not None:
            self._carry_out(effect)
            if effect is Effect.START_FOLLOW and isinstance(command, Follow):
                self.following.inside = keep_in_test(command.keep_in, self.grid.spec)

    def _carry_out(self, effect: Effect, path: WorldPath | None = None) -> None:
        """Do what a mission transition asks of the stages. On the way back inside the keep-in
        the mission moves, and the way back goes on (_back_inside then takes up the task);
        only a landing ends it."""
        if self.fence.returning and self.mission.mode is Mode.LANDED:
            self.fence.back()
        elif self.fence.returning:
            if effect is Effect.START_FOLLOW:
                self.following.start(self.mission.task_id)
            elif effect is Effect.DROP_TASK:
                self.following.stop()
            elif effect is Effect.START_LEG:
                self._start_leg(None)  # the mission learns PATH_OK or PATH_BLOCKED
            return
        match effect:
            case Effect.START_LEG:
                self._start_leg(None)
            case Effect.FOLLOW if path is not None:
                now_s = (self.estimation.last_stamp_ns or 0) / NS
                self.tracking.follow(
                    path.points_xy, self.planning.is_clear, now_s, self.mission.arrive_at_s
                )
                self.outbox.new_path = True
            case Effect.STOP | Effect.DROP_TASK | Effect.START_FOLLOW | Effect.DRIVE:
                self.tracking.stop()
                self.planning.replanner = None
                if effect is Effect.START_FOLLOW:
                    self.following.start(self.mission.task_id)
                elif effect in (Effect.DROP_TASK, Effect.DRIVE):
                    self.following.stop()
                if effect is Effect.DRIVE:
                    self.manual.start()

    def _start_patrol(self, command: Patrol) -> None:
        """Plan the zone's loop and join it; a zone with no loop leaves the unit idle."""
        self._carry_out(Effect.STOP)
        zone, radius_m = zone_mask(command, self.grid.spec), patrol_radius_m(self.detection)
        self.patrol = plan_patrol(self.grid, zone, radius_m, self.estimation.position_xy)
        if self.patrol is None:
            self.mission.on(Event.RELEASE)
        else:
            self._follow_patrol(0)

    def _follow_patrol(self, piece: int) -> None:
        assert self.patrol is not None
        if self.fence.returning:  # the way back first; _back_inside joins the loop after
            self.patrol_piece = piece
            return
        now_s, self.patrol_piece = (self.estimation.last_stamp_ns or 0) / NS, piece
        self.tracking.follow(self.patrol.piece(piece), self.planning.is_clear, now_s, None)
        self.outbox.new_path = True

    def _start_leg(self, path: WorldPath | None) -> None:
        """Head for the route's first stop (on `path` when one is already planned)."""
        here, goal = self.estimation.position_xy, self.mission.goal_xy
        assert goal is not None  # the mission set it as the leg started
        self._follow(self.planning.plan_leg(here, goal, path))

    def _follow(self, path: WorldPath) -> None:
        event = Event.PATH_OK if path.status is PlanStatus.OK else Event.PATH_BLOCKED
        self._carry_out(self.mission.on(event), path)

    def resync(self) -> None:
        """This process was not running for a while (frozen, starved): its task may have gone
        to others. It holds, keeping the task, until central confirms it (a new plan) or
        releases it (issue 11, item 4); a follower too (its target may have a new one)."""
        if self.mission.mode in (*MOVING, Mode.BLOCKED, Mode.FOLLOWING):
            self._carry_out(self.mission.on(Event.HOLD))

    def set_central_alive(self, alive: bool) -> None:
        """Central's presence (its liveliness token): the failsafe counts from its loss."""
        self.central.set_alive(alive, self.estimation.last_stamp_ns or 0)

    def central_lost(self) -> bool:
        """Central has been gone for longer than central_timeout_s (sim time)."""
        return self.central.lost(self.estimation.last_stamp_ns)

    def _bid(self, request: BidRequest) -> tuple[str, Bid]:
        pose, mode = self.estimator.pose, self.mission.mode
        available, costs = self.bidder.costs(request, mode, pose, self.planning.plan)
        stamp_ns = self.estimation.last_stamp_ns or 0
        return self.outbox.bid(stamp_ns, request.round_id, available, costs)

    def stop_actuation(self) -> Actuation:
        """Motors off, for the failsafe when the vehicle link goes silent (tick -1)."""
        self.control.reset()
        return self.outbox.actuation(self.estimation.last_stamp_ns or 0, -1, 0.0, 0.0)[1]

    def warm_up(self) -> None:
        """Compile the planners now, so the first bid or replan does not stall a tick."""
        self.planning.warm_up(self.estimation.position_xy)
