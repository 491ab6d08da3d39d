"""The onboard agent: one vehicle's tick as a pipeline of stages (agent/pipeline/),

    estimate -> map and plan -> track (carrot) -> avoid -> control -> diagnose

around a mission (agent/mission.py) whose modes the commands and the tick's findings move.
`AgentNode.step(inbox) -> outbox` takes the messages that arrived since the last step and
returns (key, message) pairs to publish. Time is the sim/vehicle time carried by Sensors. No
Zenoh here: the process shell (agent/process.py), a batch simulator or a test drives it.
"""

from __future__ import annotations

from typing import Any

from agent.bidding import Bidder
from agent.config import AgentConfig
from agent.estimation.wheel_ekf import WheelEKFParams
from agent.mission import Command, Effect, Event, Mission
from agent.pipeline.avoid import AvoidInput, avoid
from agent.pipeline.control import Control, ControlInput
from agent.pipeline.diagnose import DiagnoseInput, SelfDiagnosis
from agent.pipeline.estimate import Estimate, EstimateInput, Estimation, Fix
from agent.pipeline.plan import MapAndPlan, MapInput
from agent.pipeline.track import Tracking, TrackInput
from agent.planning.astar import PlanStatus, WorldPath
from agent.reports import Before, Outbox
from messages.central import BidRequest
from messages.command import FollowRoute, GoTo, Hold, Land, Release
from messages.keys import Keys
from messages.scenario import Scenario, find_vehicle
from messages.sim import Actuation, CameraFrame, Sensors
from messages.vehicle import Bid, Mode

NS = 1_000_000_000


def _view(stage: str, name: str) -> Any:
    """A read-only attribute of the node that one of its stages keeps."""
    return property(lambda node: getattr(getattr(node, stage), name))


class AgentNode:
    """One vehicle's agent: the stages' state, the mission, and what is due to publish."""

    # what the shell, the batch run and the tests read, where it lives
    mode = _view("mission", "mode")
    task_id = _view("mission", "task_id")
    goal_xy = _view("mission", "goal_xy")
    visited = _view("mission", "visited")
    last_command_id = _view("mission", "last_command_id")
    estimator = _view("estimation", "ekf")
    relocalisations = _view("estimation", "relocalisations")
    distance_travelled_m = _view("estimation", "distance_travelled_m")
    last_stamp_ns = _view("estimation", "last_stamp_ns")
    health = _view("diagnosis", "health")
    grid = _view("planning", "grid")
    inflation_m = _view("planning", "inflation_m")
    replanner = _view("planning", "replanner")
    replans = _view("planning", "replans")
    path_xy = _view("tracking", "path_xy")
    guidance = _view("tracking", "last")

    def __init__(self, vehicle_id: int, scenario: Scenario, config: AgentConfig, keys: Keys):
        self.vehicle_id, self.scenario, self.config, self.keys = vehicle_id, scenario, config, keys
        start, vp = find_vehicle(scenario, vehicle_id), scenario.vehicle
        params = WheelEKFParams(
            wheel_radius_m=vp.wheel_radius_m,
            axle_length_m=vp.axle_length_m,
            wheel_speed_std_radps=config.wheel_speed_std_radps,
            camera_std_m=config.camera_std_m,
        )
        self.estimation = Estimation((start.x_m, start.y_m, start.yaw_rad), params)
        self.planning = MapAndPlan(scenario, vp.body_radius_m + config.inflation_margin_m)
        self.tracking = Tracking(config.pursuit)
        self.control = Control(config.wheel_pi, vp.max_wheel_speed_radps, vp.axle_length_m)
        self.diagnosis = SelfDiagnosis(config.diagnosis)
        self.mission = Mission()
        self.bidder = Bidder(config.pursuit)
        self.outbox = Outbox(vehicle_id, keys, config.state_rate_hz)
        self.central_lost_ns: int | None = None  # when central's token went (sim time)

    # -- the step --------------------------------------------------------------------------
    def step(self, inbox: list[Any]) -> list[tuple[str, Any]]:
        """Handle everything that arrived; on Sensors, run the tick's stages and actuate."""
        out: list[tuple[str, Any]] = []
        health = self.diagnosis.health
        before = Before(self.mission.mode, len(self.mission.visited), (health.level, health.codes))
        sensors: list[Sensors] = []
        for message in inbox:
            match message:
                case Sensors() if message.vehicle_id == self.vehicle_id:
                    sensors.append(message)
                case CameraFrame():
                    self.estimation.add_fixes(self._own_fixes(message))
                case GoTo() | Hold() | Land() | FollowRoute() | Release() if (
                    message.vehicle_id == self.vehicle_id
                ):
                    self._command(message)
                case BidRequest():
                    out.append(self._bid(message))
        estimates = [self._estimate_and_map(reading) for reading in sensors]
        if sensors:
            out.append(self._tick(sensors[-1], estimates[-1]))
        return out + self.outbox.reports(
            self.estimation.last_stamp_ns,
            before,
            health=self.diagnosis.health,
            mission=self.mission,
            estimator=self.estimation.ekf,
            distance_travelled_m=self.estimation.distance_travelled_m,
            guidance=self.tracking.last,
            path_xy=self.tracking.path_xy,
        )

    def _estimate_and_map(self, reading: Sensors) -> Estimate:
        """Stages 1-2, for every reading: estimate, then map its range hits (and replan)."""
        wheels_radps = (reading.wheel_left_radps, reading.wheel_right_radps)
        estimate = self.estimation.step(
            EstimateInput(reading.header.stamp_ns, wheels_radps, reading.encoders_valid)
        )
        following = self.mission.mode == Mode.GOING and self.tracking.tracker is not None
        mapped = self.planning.update(
            MapInput(
                position_xy=(estimate.x_m, estimate.y_m),
                range_hits_xy=reading.range_hits_xy,
                path_xy=self.tracking.path_xy,
                replan_goal_xy=self.mission.goal_xy if following else None,
            )
        )
        if mapped.replanned is not None:
            self._follow(mapped.replanned)
        return estimate

    def _tick(self, reading: Sensors, estimate: Estimate) -> tuple[str, Actuation]:
        """Stages 3-6 on the newest reading: track, avoid, control, diagnose; the actuation."""
        now_s, going = reading.header.stamp_ns / NS, self.mission.mode == Mode.GOING
        cautious = None in estimate.radius_ratios  # radii not learned yet: go gently
        track = self.tracking.step(TrackInput(estimate.pose, now_s, going, cautious))
        if track.arrived:
            self._carry_out(self.mission.arrived(self.central_lost()))
        avoided = avoid(
            AvoidInput(
                pose=estimate.pose,
                velocity_xy_mps=estimate.velocity_xy_mps,
                command=track.command,
                neighbours=self._neighbours(now_s),
                now_s=now_s,
            )
        )
        measured_radps = (reading.wheel_left_radps, reading.wheel_right_radps)
        landed = self.mission.mode == Mode.LANDED
        control = self.control.step(
            ControlInput(avoided.command, landed, estimate.radii_m, measured_radps, estimate.dt_s)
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
            )
        )
        if health.level == "critical":  # paper V: a critical fault stops the task and lands
            self._carry_out(self.mission.on(Event.CRITICAL_FAULT))
        stamp_ns, duties = reading.header.stamp_ns, (control.duty_left, control.duty_right)
        return self.outbox.actuation(stamp_ns, reading.tick, *duties)

    def _neighbours(self, now_s: float) -> tuple[Any, ...]:
        """What is known of the other vehicles at now_s, for the avoid stage: none yet."""
        return ()

    # -- the mission -----------------------------------------------------------------------
    def _command(self, command: Command) -> None:
        effect = self.mission.command(command)
        if effect is Effect.START_LEG and isinstance(command, GoTo):
            self._start_leg(self.bidder.path_for(command, self.estimation.position_xy))
        elif effect is not None:
            self._carry_out(effect)

    def _carry_out(self, effect: Effect, path: WorldPath | None = None) -> None:
        """Do what a mission transition asks of the stages."""
        match effect:
            case Effect.START_LEG:
                self._start_leg(None)
            case Effect.FOLLOW if path is not None:
                now_s = (self.estimation.last_stamp_ns or 0) / NS
                self.tracking.follow(
                    path.points_xy, self.planning.is_clear, now_s, self.mission.arrive_at_s
                )
                self.outbox.new_path = True
            case Effect.STOP | Effect.DROP_TASK:
                self.tracking.stop()
                self.planning.replanner = None

    def _start_leg(self, path: WorldPath | None) -> None:
        """Head for the route's first stop (with `path` when one is already planned)."""
        goal = self.mission.goal_xy
        assert goal is not None  # the mission set it when the leg started
        here = self.estimation.position_xy
        self._follow(path if path is not None else self.planning.plan(here, goal))
        self.planning.start_replanner(goal if self.mission.mode == Mode.GOING else None)

    def _follow(self, path: WorldPath) -> None:
        event = Event.PATH_OK if path.status is PlanStatus.OK else Event.PATH_BLOCKED
        self._carry_out(self.mission.on(event), path)

    def set_central_alive(self, alive: bool) -> None:
        """Central's presence (its liveliness token): the failsafe counts from its loss."""
        if alive:
            self.central_lost_ns = None
        elif self.central_lost_ns is None:
            self.central_lost_ns = self.estimation.last_stamp_ns or 0

    def central_lost(self) -> bool:
        """Central has been gone for longer than central_timeout_s (sim time)."""
        stamp = self.estimation.last_stamp_ns
        if self.central_lost_ns is None or stamp is None:
            return False
        return (stamp - self.central_lost_ns) / NS > self.config.central_timeout_s

    # -- the rest of what goes out -------------------------------------------------------
    def _bid(self, request: BidRequest) -> tuple[str, Bid]:
        here = self.estimation.position_xy
        available, costs = self.bidder.costs(
            request, self.mission.mode, self.estimator.pose, lambda g: self.planning.plan(here, g)
        )
        stamp_ns = self.estimation.last_stamp_ns or 0
        return self.outbox.bid(stamp_ns, request.round_id, available, costs)

    def stop_actuation(self) -> Actuation:
        """Motors off, for the failsafe when the vehicle link goes silent (tick -1: no
        lockstep answer)."""
        self.control.reset()
        return self.outbox.actuation(self.estimation.last_stamp_ns or 0, -1, 0.0, 0.0)[1]

    def warm_up(self) -> None:
        """Run every compiled planner once (numba compiles on first use, or loads its cache),
        so that the first bid or replan does not stall a lockstep tick."""
        self.planning.warm_up(self.estimation.position_xy)

    def _own_fixes(self, frame: CameraFrame) -> list[Fix]:
        me = str(self.vehicle_id)
        return [
            Fix(frame.capture_ns, fix.x_m, fix.y_m)
            for fix in frame.fixes
            if fix.object_kind == "vehicle" and fix.object_id == me
        ]
