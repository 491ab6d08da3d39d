"""The scenario file: the world, the vehicles, the targets and what counts as success.

A scenario is TOML, decoded by msgspec into `Scenario`. Each process's own parameters live in
its section (`[sim]`, `[agent]`, `[central]`) and are decoded by that process's config module,
so that a typo is reported with the section and field it is in.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import msgspec

from messages.fence import GeofenceSpec
from messages.scenario_follow import FollowSpec
from messages.scenario_free import DetectionSpec, FreeAgentSpec

PositiveFloat = Annotated[float, msgspec.Meta(gt=0)]
NonNegativeFloat = Annotated[float, msgspec.Meta(ge=0)]
T = TypeVar("T")


class ScenarioError(ValueError):
    """A scenario that cannot be used: the message names the file, the field and the line."""


class Box(
    msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True, omit_defaults=True
):
    """An axis-aligned rectangular obstacle in the world frame (m).

    known: False for an obstacle absent from the vehicles' maps, seen only by their range sensors.
    height_m: the box stands on the ground up to this height (m, world z); None: infinitely
        tall (a wall, for ground robots and quadrotors alike). Boxes with heights make a 2.5D
        city of buildings that a quadrotor may fly over.
    """

    xmin_m: float
    ymin_m: float
    xmax_m: float
    ymax_m: float
    known: bool = True
    height_m: PositiveFloat | None = None

    def __post_init__(self) -> None:
        if self.xmax_m <= self.xmin_m or self.ymax_m <= self.ymin_m:
            raise ValueError("a box needs xmax_m > xmin_m and ymax_m > ymin_m")

    @property
    def top_m(self) -> float:
        """The box's top (m, world z): its height, or infinity for a wall."""
        return math.inf if self.height_m is None else self.height_m


class MapSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The world: a rectangle [0, width_m] x [0, height_m] with obstacles; cell_m for grids."""

    width_m: PositiveFloat
    height_m: PositiveFloat
    cell_m: PositiveFloat = 0.1
    obstacles: tuple[Box, ...] = ()


class VehicleParams(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Nominal differential-drive parameters (paper eq. 1-2), shared by the sim and the agents."""

    wheel_radius_m: PositiveFloat = 0.03
    axle_length_m: PositiveFloat = 0.15
    max_wheel_speed_radps: PositiveFloat = 15.0
    motor_time_constant_s: PositiveFloat = 0.05
    body_radius_m: PositiveFloat = 0.09


class QuadBatterySpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """`[quadrotor.battery]`: the LiPo pack of sim/vehicles/quad_sensors.py BatteryParams (a
    voltage source behind an internal resistance), and the reserve a route must leave in it.

    reserve_fraction: the part of the capacity no route may use (landing, margins)."""

    cells: Annotated[int, msgspec.Meta(ge=1, le=14)] = 3
    capacity_mah: PositiveFloat = 2200.0
    full_cell_voltage_v: PositiveFloat = 4.2
    empty_cell_voltage_v: PositiveFloat = 3.5
    internal_resistance_ohm: NonNegativeFloat = 0.03
    propulsion_efficiency: Annotated[float, msgspec.Meta(gt=0, le=1)] = 0.5
    avionics_power_w: NonNegativeFloat = 5.0
    reserve_fraction: Annotated[float, msgspec.Meta(ge=0, lt=1)] = 0.2

    def __post_init__(self) -> None:
        if self.full_cell_voltage_v <= self.empty_cell_voltage_v:
            raise ValueError("full_cell_voltage_v must exceed empty_cell_voltage_v")

    def usable_energy_j(self) -> float:
        """Energy (J) the routes may use: the mean open-circuit voltage (linear in the charge
        used, as in the sim's model) times the charge above the reserve."""
        mean_v = self.cells * 0.5 * (self.full_cell_voltage_v + self.empty_cell_voltage_v)
        return mean_v * self.capacity_mah * 3.6 * (1.0 - self.reserve_fraction)


class QuadrotorSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """`[quadrotor]`: the quadrotors' physical parameters (sim/vehicles/quadrotor.py
    QuadrotorParams, the same names, units and defaults: Bouabdallah's 0.53 kg OS4), shared by
    the sim and the agents. The model's own checks (e.g. body radius > arm) apply on top."""

    mass_kg: PositiveFloat = 0.53
    arm_length_m: PositiveFloat = 0.232
    ixx_kgm2: PositiveFloat = 6.228e-3
    iyy_kgm2: PositiveFloat = 6.228e-3
    izz_kgm2: PositiveFloat = 1.121e-2
    thrust_coefficient_ns2: PositiveFloat = 3.13e-5
    drag_coefficient_nms2: PositiveFloat = 7.5e-7
    rotor_inertia_kgm2: NonNegativeFloat = 6e-5
    min_rotor_speed_radps: NonNegativeFloat = 0.0
    max_rotor_speed_radps: PositiveFloat = 300.0
    motor_time_constant_s: Annotated[float, msgspec.Meta(gt=0, le=1)] = 0.03
    touchdown_speed_mps: PositiveFloat = 0.5
    body_radius_m: PositiveFloat = 0.35
    body_height_m: PositiveFloat = 0.15
    linear_drag_coefficient_nspm: NonNegativeFloat = 0.0
    gravity_mps2: PositiveFloat = 9.81
    battery: QuadBatterySpec = QuadBatterySpec()

    def hover_power_w(self) -> float:
        """Electrical power (W) in hover: each rotor at W_h = sqrt(m g / (4 b)) takes the
        shaft power d W_h^3 (its drag torque times its speed), over the propulsion efficiency,
        plus the avionics. With the model's aerodynamic drag off, flight at constant speed
        needs the same thrust, so this is the cruise power too."""
        weight_n = self.mass_kg * self.gravity_mps2
        hover_radps = math.sqrt(weight_n / (4 * self.thrust_coefficient_ns2))
        shaft_w = 4 * self.drag_coefficient_nms2 * hover_radps**3
        return shaft_w / self.battery.propulsion_efficiency + self.battery.avionics_power_w

    def battery_range_m(self, cruise_speed_mps: float) -> float:
        """How far (m) a full pack carries the vehicle at cruise_speed_mps, the reserve kept:
        usable energy / cruise power x speed (issue 14: a quadrotor's range from its battery)."""
        return self.battery.usable_energy_j() / self.hover_power_w() * cruise_speed_mps

    def __post_init__(self) -> None:
        if self.min_rotor_speed_radps >= self.max_rotor_speed_radps:
            raise ValueError("min_rotor_speed_radps must be below max_rotor_speed_radps")
        if self.body_radius_m <= self.arm_length_m:
            raise ValueError("body_radius_m must exceed arm_length_m (the rotor span)")
        if 4 * self.thrust_coefficient_ns2 * self.max_rotor_speed_radps**2 <= (
            self.mass_kg * self.gravity_mps2
        ):
            raise ValueError("the rotors at max_rotor_speed_radps cannot lift mass_kg")


VehicleKind = Literal["ground", "quadrotor"]


class VehicleSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """One vehicle: its id (>= 1), start pose in the world frame, and priority (higher arrives
    first at a staggered rendezvous; ties by id).

    max_route_m: the longest route its battery allows (m, the way home included for closed
        tours; central plans within it); inf: no limit.
    kind: "ground" (a differential-drive robot, `[vehicle]`) or "quadrotor" (`[quadrotor]`).
    z_m: start height of the body's bottom (m, world z); 0: on the ground. Ground robots: 0.
    """

    id: Annotated[int, msgspec.Meta(ge=1, le=9999)]
    x_m: float
    y_m: float
    yaw_rad: float = 0.0
    priority: int = 0
    max_route_m: PositiveFloat = math.inf  # range on its battery (m); inf: no limit
    kind: VehicleKind = "ground"
    z_m: NonNegativeFloat = 0.0

    def __post_init__(self) -> None:
        if self.kind == "ground" and self.z_m != 0.0:
            raise ValueError("a ground robot starts on the ground: z_m must be 0")


class TargetSpec(
    msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True, omit_defaults=True
):
    """A fixed target that appears at appear_at_s (sim time) at (x_m, y_m).

    units: how many units must meet there (a rendezvous, paper Fig. 3, when > 1): the closest
        free ones are sent with timed carrots so that they arrive together, at a time fixed by
        the slowest of them, each on its own slot around the target; stagger_s > 0 spaces
        their arrivals by priority instead.
    for_vehicles: the vehicles this target is for (empty: any). Central sends it to them,
        whatever the coordination mode, once they are free; several make a rendezvous of all
        of them (units is then their number).
    z_m: the height (m, world z) at which a quadrotor hovers there; None: its cruise
        altitude (`[agent.flight] cruise_altitude_m`). Ground robots ignore it.
    """

    id: Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_.-]{1,32}$")]
    x_m: float
    y_m: float
    appear_at_s: NonNegativeFloat = 0.0
    units: Annotated[int, msgspec.Meta(ge=1, le=64)] = 1
    stagger_s: NonNegativeFloat = 0.0
    for_vehicles: tuple[Annotated[int, msgspec.Meta(ge=1, le=9999)], ...] = ()
    z_m: PositiveFloat | None = None

    def __post_init__(self) -> None:
        named = len(self.for_vehicles)
        if len(set(self.for_vehicles)) != named:
            raise ValueError(f"for_vehicles names a vehicle twice: {list(self.for_vehicles)}")
        if named > 1 and self.units == 1:
            msgspec.structs.force_setattr(self, "units", named)
        elif named and self.units != named:
            raise ValueError(
                f"units = {self.units} but for_vehicles names {named} vehicles: they must agree"
            )


FaultKind = Literal[
    "wheel_radius",
    "wheel_blocked",
    "motor_dead",
    "kidnap",
    "camera_dropout",
    "camera_bias",
    "encoder_noise",
    "encoder_loss",
    "battery_drain",
    "link_drop",
    "agent_killed",
    "neighbour_link",
    "rotor_thrust",
    "rotor_dead",
    "imu_accel_bias",
    "imu_gyro_bias",
    "gyro_noise",
    "baro_drift",
    "battery_sag",
    "wind",
]
FAULT_KINDS: tuple[str, ...] = typing.get_args(FaultKind)
QUADROTOR_FAULT_KINDS = (
    "rotor_thrust",
    "rotor_dead",
    "imu_accel_bias",
    "imu_gyro_bias",
    "gyro_noise",
    "baro_drift",
    "battery_sag",
    "wind",
)  # the faults of the quadrotor model only (FaultSpec's docstring)


class FaultSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A fault injected into one vehicle at at_s (sim time) for duration_s (0: to the end).

    wheel_radius: `wheel` is `scale` times its nominal radius (paper Fig. 6: 1.5).
    wheel_blocked: `wheel` does not turn. motor_dead: `wheel`'s motor ignores its duty.
    kidnap: the vehicle is moved by (dx_m, dy_m) at at_s. camera_dropout: the camera does not
    see it. camera_bias: the camera sees it offset by (dx_m, dy_m). encoder_noise: encoder
    noise std_radps. encoder_loss: no encoder readings. battery_drain: the battery loses
    rate_per_s of its charge per second. link_drop: its sensors and actuation are not
    delivered. agent_killed: its agent process is killed (kill -9) by `swarm up`.
    neighbour_link: what this vehicle hears from its neighbours (their Intent, for collision
    avoidance) arrives delay_s late and a drop_fraction of it is lost (the vehicle's radio:
    the sim tells the agent in Sensors, and the agent applies it to what it receives).
    Quadrotors: rotor_thrust: `rotor` (1 front, 2 right, 3 rear, 4 left) gives `scale` (<= 1)
    of its thrust and drag torque (the model's rotor_thrust_scale). rotor_dead: it gives none.
    imu_accel_bias / imu_gyro_bias: a step of `vector` (m/s^2 / rad/s, body frame) on the
    IMU's accelerometer / gyro. gyro_noise: extra gyro white noise std_radps per sample.
    baro_drift: the barometer drifts by rate_per_s m/s from at_s. battery_sag: the pack's
    internal resistance is `scale` times its nominal. wind: a steady wind `vector` (m/s,
    world), acting through [quadrotor] linear_drag_coefficient_nspm (0 by default: no effect).
    """

    kind: FaultKind
    vehicle: Annotated[int, msgspec.Meta(ge=1)]
    at_s: NonNegativeFloat = 0.0
    duration_s: NonNegativeFloat = 0.0
    wheel: Literal["left", "right"] = "left"
    scale: PositiveFloat = 1.5
    dx_m: float = 0.0
    dy_m: float = 0.0
    std_radps: NonNegativeFloat = 0.5
    rate_per_s: NonNegativeFloat = 0.01
    delay_s: Annotated[float, msgspec.Meta(ge=0, le=10)] = 0.0
    drop_fraction: Annotated[float, msgspec.Meta(ge=0, le=1)] = 0.0
    rotor: Annotated[int, msgspec.Meta(ge=1, le=4)] = 1
    vector: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def active(self, now_s: float) -> bool:
        """True while the fault is in force (an instantaneous kidnap: only from at_s on)."""
        return now_s >= self.at_s and (self.duration_s == 0 or now_s < self.at_s + self.duration_s)


class SuccessSpec(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The run succeeds when every target is reached within reach_radius_m (true distance)
    by the unit assigned to it, before time_limit_s of sim time."""

    reach_radius_m: PositiveFloat = 0.2
    time_limit_s: PositiveFloat = 120.0


class Scenario(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    name: str
    map: MapSpec
    vehicles: tuple[VehicleSpec, ...]
    targets: tuple[TargetSpec, ...] = ()
    description: str = ""
    seed: Annotated[int, msgspec.Meta(ge=0, le=2**63 - 1)] = 0
    vehicle: VehicleParams = VehicleParams()
    success: SuccessSpec = SuccessSpec()
    faults: tuple[FaultSpec, ...] = ()
    sim: dict[str, Any] = {}
    agent: dict[str, Any] = {}
    central: dict[str, Any] = {}
    quadrotor: QuadrotorSpec = QuadrotorSpec()
    free_agents: tuple[FreeAgentSpec, ...] = ()  # moving targets (messages/scenario_free.py)
    detection: DetectionSpec = DetectionSpec()
    follow: FollowSpec = FollowSpec()  # trailing a free agent (messages/scenario_follow.py)
    geofence: GeofenceSpec = GeofenceSpec()  # keep-in and keep-out zones (messages/fence.py)

    def __post_init__(self) -> None:
        ids = [v.id for v in self.vehicles]
        if len(set(ids)) != len(ids):
            raise ValueError(f"vehicle ids must be unique, got {ids}")
        names = [t.id for t in self.targets]
        if len(set(names)) != len(names):
            raise ValueError(f"target ids must be unique, got {names}")
        if not self.vehicles:
            raise ValueError("a scenario needs at least one vehicle")
        unknown = sorted({f.vehicle for f in self.faults} - set(ids))
        if unknown:
            raise ValueError(f"faults name vehicles {unknown}, which the scenario does not have")
        for target in self.targets:
            unknown = sorted(set(target.for_vehicles) - set(ids))
            if unknown:
                raise ValueError(
                    f"target {target.id}: for_vehicles names vehicles {unknown}, which the "
                    "scenario does not have"
                )


def has_quadrotors(scenario: Scenario) -> bool:
    """True when any vehicle of the scenario is a quadrotor."""
    return any(v.kind == "quadrotor" for v in scenario.vehicles)


def largest_body_radius_m(scenario: Scenario) -> float:
    """The largest body radius (m) among the scenario's kinds of vehicle: what keeps the
    bodies of any two units apart (e.g. on rendezvous slots)."""
    radii = [
        scenario.quadrotor.body_radius_m
        if v.kind == "quadrotor"
        else scenario.vehicle.body_radius_m
        for v in scenario.vehicles
    ]
    return max(radii, default=scenario.vehicle.body_radius_m)


def find_vehicle(scenario: Scenario, vehicle_id: int) -> VehicleSpec:
    """The scenario's vehicle `vehicle_id`, or a ScenarioError naming the ids that exist."""
    for spec in scenario.vehicles:
        if spec.id == vehicle_id:
            return spec
    known = ", ".join(str(v.id) for v in scenario.vehicles)
    raise ScenarioError(f"scenario {scenario.name!r} has no vehicle {vehicle_id} (it has {known})")


def load_scenario_text(text: str, source: str = "<scenario>") -> Scenario:
    """Decode a scenario from TOML text; errors name the source, the field and the line."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: not valid TOML: {err}") from None
    return convert_section(raw, Scenario, text, source, "")


def load_scenario(path: str | Path) -> tuple[Scenario, str]:
    """Read and decode a scenario file; returns the scenario and its text (to hand to others)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ScenarioError(f"cannot read scenario {path}: {err.strerror}") from None
    return load_scenario_text(text, str(path)), text


def convert_section(raw: Any, kind: type[T], text: str, source: str, section: str) -> T:
    """msgspec-convert `raw` (a TOML table) into `kind`, with errors that name field and line."""
    try:
        unknown_path = _unknown_dataclass_field(raw, kind, "")
        if unknown_path:
            field_name = unknown_path.rsplit(".", 1)[-1]
            at = unknown_path.rsplit(".", 1)[0]
            raise msgspec.ValidationError(
                f"Object contains unknown field `{field_name}`" + (f" - at `${at}`" if at else "")
            )
        return msgspec.convert(raw, kind)
    except msgspec.ValidationError as err:
        message = str(err)
        match = re.search(r" - at `\$(.*)`$", message)
        path = (section + (match.group(1) if match else "")).lstrip(".")
        unknown = re.search(r"unknown field `([^`]+)`", message)
        if unknown:
            path = f"{path}.{unknown.group(1)}".lstrip(".")
        raise field_error(text, source, path, message.split(" - at `")[0]) from None


def field_error(text: str, source: str, path: str, reason: str) -> ScenarioError:
    """The error for field `path` (dotted, like `vehicles[1].x_m`) of the scenario `text`:
    `SOURCE: field `PATH` (line N): REASON`, the line found in the text when it can be."""
    line = _line_of(text, path) if path else None
    where = f"field `{path}`" if path else "top level"
    at_line = f" (line {line})" if line else ""
    return ScenarioError(f"{source}: {where}{at_line}: {reason}")


def _unknown_dataclass_field(raw: Any, kind: Any, path: str) -> str | None:
    """The path of a key that a dataclass inside `kind` does not have (msgspec ignores those)."""
    if not isinstance(raw, dict):
        return None
    if dataclasses.is_dataclass(kind):
        hints = typing.get_type_hints(kind)
        names = [f.name for f in dataclasses.fields(kind)]
    elif isinstance(kind, type) and issubclass(kind, msgspec.Struct):
        hints = typing.get_type_hints(kind)
        names = [f.name for f in msgspec.structs.fields(kind)]
    else:
        return None
    for key, value in raw.items():
        if key not in names:
            return f"{path}.{key}" if dataclasses.is_dataclass(kind) else None
        found = _unknown_dataclass_field(value, hints.get(key), f"{path}.{key}")
        if found:
            return found
    return None


def _line_of(text: str, path: str) -> int | None:
    """Best-effort line number (1-based) of a dotted field path like `vehicles[1].x_m`."""
    lines = text.splitlines()
    position = 0
    found: int | None = None
    for token in re.findall(r"[^.\[\]]+|\[\d+\]", path):
        if token.startswith("["):
            continue
        index_match = re.search(re.escape(token) + r"\[(\d+)\]", path)
        header = re.compile(rf"^\s*\[\[\s*([\w.]*\.)?{re.escape(token)}\s*\]\]")  # [[a.token]]
        if index_match and any(header.match(line) for line in lines):
            wanted = int(index_match.group(1))
            seen = -1
            for number in range(position, len(lines)):
                if header.match(lines[number]):
                    seen += 1
                    if seen == wanted:
                        position, found = number, number + 1
                        break
            continue
        pattern = re.compile(rf"^\s*(\[+\s*)?([\w.]*\.)?{re.escape(token)}\s*(=|\]|\.)")
        for number in range(position, len(lines)):
            if pattern.search(lines[number]):
                position, found = number, number + 1
                break
    return found
