"""The onboard agent as a step function: estimation -> planning -> guidance -> control.

`AgentNode.step(inbox) -> outbox` takes the messages that arrived since the last step and
returns (key, message) pairs to publish. Time is the sim/vehicle time carried by Sensors. No
Zenoh here: the process shell (agent/process.py), a batch simulator or a test drives it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from agent.config import AgentConfig
from agent.control.pi import WheelSpeedController
from agent.estimation.wheel_ekf import WheelEKF, WheelEKFParams
from agent.guidance.pure_pursuit import GuidanceOutput, PathTracker, min_travel_time_s
from agent.health.diagnosis import Diagnoser, Diagnosis
from agent.planning.astar import PlanStatus, WorldPath, plan_path
from agent.planning.grid import OccupancyGrid, scenario_grid
from agent.planning.incremental import IncrementalPlanner
from messages.central import BidRequest
from messages.command import FollowRoute, GoTo, Hold, Land, Release, RouteStop
from messages.header import Stamper
from messages.keys import Keys
from messages.scenario import Scenario, find_vehicle
from messages.sim import Actuation, CameraFrame, Sensors
from messages.vehicle import (
    Bid,
    BidCost,
    Health,
    HealthLevel,
    Mode,
    PathPlan,
    VehicleState,
)

NS = 1_000_000_000
FREE_MODES = (Mode.IDLE, Mode.ARRIVED)
HEALTH_PERIOD_NS = NS  # Health at 1 Hz, and at once on every change
RELOCALISE_NIS = 400.0  # a camera fix this inconsistent restarts the filter at the fix
RADIUS_CONFIDENT = 0.02  # a learned radius is judged once its std is below 2 % of nominal
CAUTIOUS_SPEED = 0.25  # speed factor until then: less distance driven on a wrong radius
BIDDING_MODES = (Mode.IDLE, Mode.ARRIVED, Mode.GOING, Mode.BLOCKED)
REUSE_BID_PATH_M = 0.05  # a bid's path is reused by the GoTo if the vehicle moved less than this


def wheel_setpoints(
    speed_mps: float, turn_rate_radps: float, radii_m: tuple[float, float], axle_length_m: float
) -> tuple[float, float]:
    """Wheel speeds (rad/s) for a body speed and turn rate, with the wheels' learned radii:
    inverse of eq. 1-2, so that a wheel found 1.5x larger is driven 1.5x slower."""
    half = 0.5 * turn_rate_radps * axle_length_m
    return (speed_mps - half) / radii_m[0], (speed_mps + half) / radii_m[1]


def build_grid(scenario: Scenario, inflation_radius_m: float) -> OccupancyGrid:
    """The agent's prior map: the scenario's known obstacles, inflated."""
    return scenario_grid(scenario.map, inflation_radius_m)


@dataclass
class AgentNode:
    vehicle_id: int
    scenario: Scenario
    config: AgentConfig
    keys: Keys
    mode: Mode = Mode.IDLE
    task_id: str = ""
    goal_xy: tuple[float, float] | None = None
    last_command_id: int = -1
    distance_travelled_m: float = 0.0
    replans: int = 0
    arrive_at_s: float | None = None  # the rendezvous time of the current task (sim s)
    central_lost_ns: int | None = None  # when central's token went (sim time), None if up
    route: list[RouteStop] = field(default_factory=list)  # the current stop first
    visited: list[str] = field(default_factory=list)
    _bid_paths: dict[str, tuple[tuple[float, float], WorldPath]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        start = find_vehicle(self.scenario, self.vehicle_id)
        vp = self.scenario.vehicle
        self.inflation_m = vp.body_radius_m + self.config.inflation_margin_m
        self.grid = build_grid(self.scenario, self.inflation_m)
        self._estimator_params = WheelEKFParams(
            wheel_radius_m=vp.wheel_radius_m,
            axle_length_m=vp.axle_length_m,
            wheel_speed_std_radps=self.config.wheel_speed_std_radps,
            camera_std_m=self.config.camera_std_m,
        )
        self.estimator = WheelEKF(start.x_m, start.y_m, start.yaw_rad, self._estimator_params)
        self.relocalisations = 0
        self.wheels = WheelSpeedController(self.config.wheel_pi, vp.max_wheel_speed_radps)
        self.stamper = Stamper(f"agent/{self.vehicle_id}")
        self.diagnoser = Diagnoser(self.config.diagnosis)
        self.health = Diagnosis(level="ok", faults=())
        self.last_health_ns = -(10**18)
        self.tracker: PathTracker | None = None
        self.replanner: IncrementalPlanner | None = None
        self.guidance: GuidanceOutput | None = None
        self.last_stamp_ns: int | None = None
        self.last_state_ns = -(10**18)
        self._fixes: list[tuple[int, float, float]] = []
        self.last_nis: float | None = None  # of the newest camera fix fused (diagnosis)
        self._state_period_ns = int(NS / self.config.state_rate_hz)
        self._dt_s = 0.05  # until two Sensors have given the real tick length
        self.path_xy: np.ndarray = np.zeros((0, 2))
        self._new_path = False  # publish it with the next outputs

    def stop_actuation(self) -> Actuation:
        """Motors off, for the failsafe when the vehicle link goes silent (tick -1: no
        lockstep answer)."""
        self.wheels.reset()
        key = self.keys.actuation(self.vehicle_id)
        return Actuation(
            header=self.stamper.header(key, self.last_stamp_ns or 0),
            tick=-1,
            vehicle_id=self.vehicle_id,
            duty_left=0.0,
            duty_right=0.0,
        )

    def warm_up(self) -> None:
        """Run every compiled planner once (numba compiles on first use, or loads its cache),
        so that the first bid or replan does not stall a lockstep tick."""
        x, y = self._position()
        plan_path(self.grid, (x, y), (x, y))
        IncrementalPlanner(np.zeros((3, 3), dtype=bool), (2, 2)).plan((0, 0))

    # -- the step --------------------------------------------------------------------------
    def step(self, inbox: list[Any]) -> list[tuple[str, Any]]:
        """Handle everything that arrived; on Sensors, estimate, guide and actuate."""
        out: list[tuple[str, Any]] = []
        mode_before, visited_before = self.mode, len(self.visited)
        health_before = (self.health.level, self.health.codes)
        sensors: list[Sensors] = []
        for message in inbox:
            match message:
                case Sensors() if message.vehicle_id == self.vehicle_id:
                    sensors.append(message)
                case CameraFrame():
                    self._store_fix(message)
                case GoTo() | Hold() | Land() | FollowRoute() | Release() if (
                    message.vehicle_id == self.vehicle_id
                ):
                    self._apply_command(message)
                case BidRequest():
                    out.append(self._bid(message))
        for reading in sensors:
            self._estimate(reading)
        if sensors:
            out.append(self._act(sensors[-1]))
        stamp = self.last_stamp_ns
        if stamp is not None and (
            (self.health.level, self.health.codes) != health_before
            or stamp - self.last_health_ns >= HEALTH_PERIOD_NS
        ):
            out.append(self._health(stamp))
        if self._new_path:
            self._new_path = False
            key = self.keys.path(self.vehicle_id)
            out.append(
                (
                    key,
                    PathPlan(
                        header=self.stamper.header(key, stamp or 0),
                        vehicle_id=self.vehicle_id,
                        task_id=self.task_id,
                        points_xy=tuple((float(x), float(y)) for x, y in self.path_xy),
                    ),
                )
            )
        if stamp is not None and (
            self.mode != mode_before
            or len(self.visited) != visited_before
            or stamp - self.last_state_ns >= self._state_period_ns
        ):
            out.append(self._state(stamp))
        return out

    # -- estimation ------------------------------------------------------------------------
    def _store_fix(self, frame: CameraFrame) -> None:
        me = str(self.vehicle_id)
        for fix in frame.fixes:
            if fix.object_kind == "vehicle" and fix.object_id == me:
                self._fixes.append((frame.capture_ns, fix.x_m, fix.y_m))

    def _estimate(self, reading: Sensors) -> None:
        """Odometry predicts to the reading's time; camera fixes (maybe late) update at theirs."""
        stamp = reading.header.stamp_ns
        if self.last_stamp_ns is not None and stamp > self.last_stamp_ns:
            dt = (stamp - self.last_stamp_ns) / NS
            self._dt_s = dt
            before = self.estimator.pose
            if reading.encoders_valid:
                self.estimator.predict(
                    reading.wheel_left_radps, reading.wheel_right_radps, dt, now_s=stamp / NS
                )
            else:  # no odometry: hold the pose (the filter's uncertainty still grows)
                self.estimator.predict(0.0, 0.0, dt, now_s=stamp / NS)
            after = self.estimator.pose
            self.distance_travelled_m += math.hypot(after[0] - before[0], after[1] - before[1])
        if self.last_stamp_ns is None or stamp > self.last_stamp_ns:
            self.last_stamp_ns = stamp
        due = sorted(f for f in self._fixes if f[0] <= stamp)
        self._fixes = [f for f in self._fixes if f[0] > stamp]
        self.last_nis = None
        for capture_ns, x, y in due:
            if self._innovation_nis(x, y) > RELOCALISE_NIS:
                # far outside what the filter believes (kidnapped, or a bad prior): start again
                # from the camera rather than bend the wheel radii to explain the jump
                self.last_nis = self._innovation_nis(x, y)
                self._relocalise(x, y, capture_ns)
                continue
            self.last_nis = self.estimator.update_position(x, y, capture_s=capture_ns / NS)
        if reading.range_hits_xy:
            changed = self.grid.add_obstacle_points(reading.range_hits_xy, self.inflation_m)
            if changed.size:
                if self.replanner is not None:
                    self.replanner.add_obstacles([(int(r), int(c)) for r, c in changed])
                self._replan_if_blocked()

    # -- planning --------------------------------------------------------------------------
    def _position(self) -> tuple[float, float]:
        x, y, _ = self.estimator.pose
        return (x, y)

    def _plan(self, goal: tuple[float, float]) -> WorldPath:
        return plan_path(self.grid, self._position(), goal)

    def _replan_if_blocked(self) -> None:
        if self.tracker is None or self.goal_xy is None or self.mode != Mode.GOING:
            return
        if not self._path_blocked(self.path_xy):
            return
        self.replans += 1
        search = None
        if self.replanner is not None:
            replanner = self.replanner
            search = lambda start, _goal: replanner.plan(start)  # noqa: E731 - goal is fixed
        self._follow(plan_path(self.grid, self._position(), self.goal_xy, search=search))

    def _path_blocked(self, points_xy: np.ndarray) -> bool:
        spec = self.grid.spec
        for (x0, y0), (x1, y1) in zip(points_xy[:-1], points_xy[1:], strict=True):
            samples = max(2, int(math.hypot(x1 - x0, y1 - y0) / (spec.cell_m / 2)) + 1)
            for t in np.linspace(0.0, 1.0, samples):
                row, col = spec.world_to_cell(x0 + t * (x1 - x0), y0 + t * (y1 - y0))
                if spec.in_bounds(row, col) and self.grid.inflated[row, col]:
                    # the start may sit in the margin: only cells ahead of the vehicle count
                    if (
                        math.hypot(
                            x0 + t * (x1 - x0) - self._position()[0],
                            y0 + t * (y1 - y0) - self._position()[1],
                        )
                        > self.inflation_m
                    ):
                        return True
        return False

    def _path_clear(self, points_xy: np.ndarray) -> bool:
        """True when no inflated cell lies on the polyline, beyond the vehicle's own cell."""
        spec = self.grid.spec
        steps = np.hypot(*np.diff(points_xy, axis=0).T)
        per_segment = np.maximum(2, np.ceil(steps / (spec.cell_m / 2)).astype(int) + 1)
        t = np.concatenate([np.linspace(0.0, 1.0, n) for n in per_segment])
        start = np.repeat(points_xy[:-1], per_segment, axis=0)
        end = np.repeat(points_xy[1:], per_segment, axis=0)
        sampled = start + t[:, None] * (end - start)
        cols = np.floor((sampled[:, 0] - spec.origin_x_m) / spec.cell_m).astype(int)
        rows = np.floor((sampled[:, 1] - spec.origin_y_m) / spec.cell_m).astype(int)
        away = (rows != rows[0]) | (cols != cols[0])
        inside = (rows >= 0) & (rows < spec.rows) & (cols >= 0) & (cols < spec.cols)
        return not bool(np.any(self.grid.inflated[rows[away & inside], cols[away & inside]]))

    def _follow(self, path: WorldPath) -> None:
        if path.status is PlanStatus.OK:
            self.tracker = PathTracker(path.points_xy, self.config.pursuit, self._path_clear)
            now_s = (self.last_stamp_ns or 0) / NS
            if self.arrive_at_s is not None and self.arrive_at_s > now_s:
                self.tracker.schedule(now_s, self.arrive_at_s)  # a rendezvous: a timed carrot
            self.path_xy = path.points_xy
            self._new_path = True
            self.mode = Mode.GOING
        else:
            self.tracker = None
            self.mode = Mode.BLOCKED

    def _bid(self, request: BidRequest) -> tuple[str, Bid]:
        key = self.keys.bid(self.vehicle_id)
        stamp = self.last_stamp_ns or 0
        available = self.mode in FREE_MODES
        costs: list[BidCost] = []
        if self.mode in BIDDING_MODES:  # a unit on its way bids too: central may reallocate
            here = self._position()
            for target in request.targets:
                path = self._plan((target.x_m, target.y_m))
                self._bid_paths[target.target_id] = (here, path)
                ok = path.status is PlanStatus.OK
                costs.append(
                    BidCost(
                        target_id=target.target_id,
                        reachable=ok,
                        path_length_m=path.length_m if ok else -1.0,
                        min_travel_s=self._min_travel_s(path) if ok else -1.0,
                    )
                )
        return key, Bid(
            header=self.stamper.header(key, stamp),
            vehicle_id=self.vehicle_id,
            round_id=request.round_id,
            available=available,
            costs=tuple(costs),
        )

    def _min_travel_s(self, path: WorldPath) -> float:
        """The shortest time this vehicle can cover `path` in with a timed carrot (s)."""
        _, _, yaw = self.estimator.pose
        turn = 0.0
        if len(path.points_xy) >= 2:
            dx, dy = path.points_xy[1] - path.points_xy[0]
            turn = math.remainder(math.atan2(dy, dx) - yaw, math.tau)
        return min_travel_time_s(path.length_m, turn, self.config.pursuit)

    # -- commands --------------------------------------------------------------------------
    def _apply_command(self, command: GoTo | Hold | Land | FollowRoute | Release) -> None:
        if command.command_id <= self.last_command_id:
            return  # a resend of what we already do
        self.last_command_id = command.command_id
        match command:
            case GoTo():
                stop = RouteStop(target_id=command.target_id, x_m=command.x_m, y_m=command.y_m)
                self.arrive_at_s = command.arrive_at_ns / NS if command.arrive_at_ns else None
                self.route = [stop]
                self._start_leg(self._path_for(command))
            case FollowRoute():
                self.arrive_at_s = None
                self.route = [s for s in command.stops if s.target_id not in self.visited]
                if self.route:
                    self._start_leg(None)
                else:
                    self._drop_task(Mode.IDLE)
            case Hold():
                self.mode = Mode.HOLDING
                self.tracker = None
                self.replanner = None
            case Land():
                self._drop_task(Mode.LANDED)
            case Release():
                self._drop_task(Mode.IDLE)

    def _start_leg(self, path: WorldPath | None) -> None:
        """Head for the first stop of the route (with `path` when one is already planned)."""
        stop = self.route[0]
        self.task_id = stop.target_id
        self.goal_xy = (stop.x_m, stop.y_m)
        self._follow(path if path is not None else self._plan(self.goal_xy))
        self.replanner = self._replanner_for(self.goal_xy)

    def _drop_task(self, mode: Mode) -> None:
        self.mode = mode
        self.tracker = None
        self.replanner = None
        self.route = []
        self.task_id = ""
        self.goal_xy = None

    def set_central_alive(self, alive: bool) -> None:
        """Central's presence (its liveliness token): the failsafe counts from its loss."""
        if alive:
            self.central_lost_ns = None
        elif self.central_lost_ns is None:
            self.central_lost_ns = self.last_stamp_ns or 0

    def central_lost(self) -> bool:
        """Central has been gone for longer than central_timeout_s (sim time)."""
        if self.central_lost_ns is None or self.last_stamp_ns is None:
            return False
        return (self.last_stamp_ns - self.central_lost_ns) / NS > self.config.central_timeout_s

    def _arrived(self) -> None:
        """The current stop is reached: note it, then go on to the next one, or stay there;
        with central lost, hold there (failsafe) instead of going on alone."""
        self.visited.append(self.task_id)
        self.route = self.route[1:]
        if self.route and self.central_lost():
            self._drop_task(Mode.HOLDING)
        elif self.route:
            self._start_leg(None)
        else:
            self.mode = Mode.ARRIVED

    def _replanner_for(self, goal_xy: tuple[float, float]) -> IncrementalPlanner | None:
        """A replanner toward the task's goal: when the range sensor finds an obstacle on
        the path, it repairs its search tree instead of searching afresh (paper II.B's
        brute-force replanning, made incremental)."""
        if self.mode != Mode.GOING:
            return None
        return IncrementalPlanner(self.grid.inflated, self.grid.spec.world_to_cell(*goal_xy))

    def _path_for(self, command: GoTo) -> WorldPath:
        cached = self._bid_paths.pop(command.target_id, None)
        if cached is not None:
            (bx, by), path = cached
            x, y = self._position()
            end = path.points_xy[-1] if len(path.points_xy) else None
            if (
                path.status is PlanStatus.OK
                and math.hypot(x - bx, y - by) < REUSE_BID_PATH_M
                and end is not None
                and math.hypot(end[0] - command.x_m, end[1] - command.y_m) < 1e-6
            ):
                return path
        return self._plan((command.x_m, command.y_m))

    # -- guidance and control --------------------------------------------------------------
    def _act(self, reading: Sensors) -> tuple[str, Actuation]:
        vp = self.scenario.vehicle
        speed, turn = 0.0, 0.0
        if self.mode == Mode.GOING and self.tracker is not None:
            x, y, yaw = self.estimator.pose
            self.guidance = self.tracker.update(x, y, yaw, reading.header.stamp_ns / NS)
            speed, turn = self.guidance.speed_mps, self.guidance.turn_rate_radps
            if None in self._radius_ratios():  # wheel radii not learned yet: go gently
                speed, turn = CAUTIOUS_SPEED * speed, CAUTIOUS_SPEED * turn
            if self.guidance.arrived:
                self._arrived()
                speed, turn = 0.0, 0.0
        key = self.keys.actuation(self.vehicle_id)
        header = self.stamper.header(key, reading.header.stamp_ns)
        set_left = set_right = 0.0
        if self.mode == Mode.LANDED:
            self.wheels.reset()
            duty_left = duty_right = 0.0
        else:
            set_left, set_right = wheel_setpoints(
                speed, turn, self.estimator.radii_m, vp.axle_length_m
            )
            dt = self._dt_s
            duty_left, duty_right = self.wheels.update(
                set_left, set_right, reading.wheel_left_radps, reading.wheel_right_radps, dt
            )
        self._diagnose(reading, set_left, set_right, duty_left, duty_right)
        return key, Actuation(
            header=header,
            tick=reading.tick,
            vehicle_id=self.vehicle_id,
            duty_left=duty_left,
            duty_right=duty_right,
        )

    def _innovation_nis(self, x_m: float, y_m: float) -> float:
        """NIS a fix at (x_m, y_m) would have, before it is fused."""
        x, y, _ = self.estimator.pose
        innovation = np.array([x_m - x, y_m - y])
        s = self.estimator.covariance[:2, :2] + np.eye(2) * self.config.camera_std_m**2
        return float(innovation @ np.linalg.solve(s, innovation))

    def _relocalise(self, x_m: float, y_m: float, capture_ns: int) -> None:
        """Restart the position at the camera's fix, keeping heading and learned radii."""
        self.relocalisations += 1
        self.estimator.relocalise(x_m, y_m, 3.0 * self.config.camera_std_m)

    def _radius_ratios(self) -> tuple[float | None, float | None]:
        """Learned radius / nominal per wheel, once the estimate is confident enough to judge."""
        nominal = self.scenario.vehicle.wheel_radius_m
        variance = np.diag(self.estimator.full_covariance)[3:]
        radii = self.estimator.radii_m
        return tuple(  # type: ignore[return-value]
            r / nominal if math.sqrt(v) < RADIUS_CONFIDENT * nominal else None
            for r, v in zip(radii, variance, strict=True)
        )

    def _diagnose(
        self,
        reading: Sensors,
        set_left: float,
        set_right: float,
        duty_left: float,
        duty_right: float,
    ) -> None:
        """Self-diagnosis (paper V); a critical fault stops the task and lands the vehicle."""
        ratio_left, ratio_right = self._radius_ratios()
        self.health = self.diagnoser.observe(
            reading.header.stamp_ns / NS,
            commanded_left_radps=set_left,
            commanded_right_radps=set_right,
            measured_left_radps=reading.wheel_left_radps,
            measured_right_radps=reading.wheel_right_radps,
            duty_left=duty_left,
            duty_right=duty_right,
            nis=self.last_nis,
            fix_received=self.last_nis is not None,
            encoder_received=reading.encoders_valid,
            battery_fraction=reading.battery_fraction,
            radius_ratio_left=ratio_left,
            radius_ratio_right=ratio_right,
        )
        if self.health.level == "critical" and self.mode not in (Mode.LANDED,):
            self._drop_task(Mode.LANDED)

    def _health(self, stamp_ns: int) -> tuple[str, Health]:
        self.last_health_ns = stamp_ns
        key = self.keys.health(self.vehicle_id)
        return key, Health(
            header=self.stamper.header(key, stamp_ns),
            vehicle_id=self.vehicle_id,
            level=HealthLevel(self.health.level),
            fault_codes=self.health.codes,
            detail=self.health.detail,
        )

    def _state(self, stamp_ns: int) -> tuple[str, VehicleState]:
        self.last_state_ns = stamp_ns
        x, y, yaw = self.estimator.pose
        covariance = self.estimator.covariance
        position_std = float(math.sqrt(max(np.linalg.eigvalsh(covariance[:2, :2]))))
        guidance = self.guidance if self.mode == Mode.GOING else None
        carrot = guidance.carrot_xy if guidance is not None else (x, y)
        key = self.keys.state(self.vehicle_id)
        return key, VehicleState(
            header=self.stamper.header(key, stamp_ns),
            vehicle_id=self.vehicle_id,
            x_m=x,
            y_m=y,
            yaw_rad=yaw,
            speed_mps=guidance.speed_mps if guidance else 0.0,
            turn_rate_radps=guidance.turn_rate_radps if guidance else 0.0,
            position_std_m=position_std,
            carrot_x_m=carrot[0],
            carrot_y_m=carrot[1],
            mode=self.mode,
            task_id=self.task_id,
            path_remaining_m=guidance.remaining_m if guidance else 0.0,
            distance_travelled_m=self.distance_travelled_m,
            visited_ids=tuple(self.visited),
            last_command_id=self.last_command_id,
        )
