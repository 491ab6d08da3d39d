"""Wire translation for MavlinkLink: MAVLink messages <-> typed telemetry in the map's ENU.

Pure (no pymavlink import): functions read the fields of decoded messages and return frozen
dataclasses; the link module is the only one that talks to pymavlink. Frames go through
agent.links.frames. Flight modes are translated both ways for the two autopilots we know:

- PX4: HEARTBEAT.custom_mode = main_mode << 16 | sub_mode << 24 (px4_custom_mode.h);
  main 1 MANUAL, 2 ALTCTL, 3 POSCTL, 4 AUTO (sub 1 READY, 2 TAKEOFF, 3 LOITER, 4 MISSION,
  5 RTL, 6 LAND), 5 ACRO, 6 OFFBOARD, 7 STABILIZED.
- ArduPilot: custom_mode is the mode number of the vehicle's firmware: Copter 0 STABILIZE,
  1 ACRO, 2 ALT_HOLD, 3 AUTO, 4 GUIDED, 5 LOITER, 6 RTL, 9 LAND, 16 POSHOLD, 17 BRAKE; Rover
  0 MANUAL, 1 ACRO, 3 STEERING, 4 HOLD, 5 LOITER, 10 AUTO, 11 RTL, 12 SMART_RTL, 15 GUIDED.
  (ArduPilot's GUIDED is the counterpart of PX4's OFFBOARD here.)
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum, IntEnum
from typing import Any

from agent.links.frames import (
    Attitude,
    GeodeticOrigin,
    Vec3,
    attitude_ned_to_enu,
    enu_to_ned,
    geodetic_to_enu,
    ned_to_enu,
    yaw_enu_to_ned,
)

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_PX4 = 12
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_TYPE_GCS = 6
MAV_TYPE_ONBOARD_CONTROLLER = 18
ROVER_TYPES = {10, 11}  # MAV_TYPE_GROUND_ROVER, MAV_TYPE_SURFACE_BOAT
# SET_POSITION_TARGET_LOCAL_NED.type_mask bits (1 = ignore), from the MAVLink spec.
IGNORE_POSITION = 0b111
IGNORE_VELOCITY = 0b111 << 3
IGNORE_ACCELERATION = 0b111 << 6
IGNORE_YAW = 1 << 10
IGNORE_YAW_RATE = 1 << 11


class AutopilotKind(Enum):
    PX4 = "px4"
    ARDUPILOT = "ardupilot"
    OTHER = "other"


class FlightMode(Enum):
    """Autopilot-independent flight modes (OFFBOARD: PX4 OFFBOARD or ArduPilot GUIDED)."""

    MANUAL = "manual"
    STABILIZED = "stabilized"
    ACRO = "acro"
    ALTCTL = "altctl"
    POSCTL = "posctl"
    HOLD = "hold"
    TAKEOFF = "takeoff"
    MISSION = "mission"
    RETURN = "return"
    LAND = "land"
    OFFBOARD = "offboard"
    UNKNOWN = "unknown"


class LandedState(IntEnum):
    """MAV_LANDED_STATE."""

    UNDEFINED = 0
    ON_GROUND = 1
    IN_AIR = 2
    TAKEOFF = 3
    LANDING = 4


PX4_MODES: dict[FlightMode, tuple[int, int]] = {
    FlightMode.MANUAL: (1, 0),
    FlightMode.ALTCTL: (2, 0),
    FlightMode.POSCTL: (3, 0),
    FlightMode.TAKEOFF: (4, 2),
    FlightMode.HOLD: (4, 3),
    FlightMode.MISSION: (4, 4),
    FlightMode.RETURN: (4, 5),
    FlightMode.LAND: (4, 6),
    FlightMode.ACRO: (5, 0),
    FlightMode.OFFBOARD: (6, 0),
    FlightMode.STABILIZED: (7, 0),
}
COPTER_MODES: dict[int, FlightMode] = {
    0: FlightMode.STABILIZED,
    1: FlightMode.ACRO,
    2: FlightMode.ALTCTL,
    3: FlightMode.MISSION,
    4: FlightMode.OFFBOARD,
    5: FlightMode.HOLD,
    6: FlightMode.RETURN,
    9: FlightMode.LAND,
    16: FlightMode.POSCTL,
    17: FlightMode.HOLD,
}
ROVER_MODES: dict[int, FlightMode] = {
    0: FlightMode.MANUAL,
    1: FlightMode.ACRO,
    3: FlightMode.STABILIZED,
    4: FlightMode.HOLD,
    5: FlightMode.HOLD,
    10: FlightMode.MISSION,
    11: FlightMode.RETURN,
    12: FlightMode.RETURN,
    15: FlightMode.OFFBOARD,
}
# The number to ask for when two numbers mean one mode.
COPTER_PREFERRED = {FlightMode.HOLD: 5}
ROVER_PREFERRED = {FlightMode.HOLD: 4, FlightMode.RETURN: 11}


class ModeNotAvailable(ValueError):
    """The autopilot has no such mode (or we do not know its number)."""


@dataclass(frozen=True, slots=True)
class AutopilotStatus:
    """From the autopilot's HEARTBEAT."""

    kind: AutopilotKind
    vehicle_type: int
    armed: bool
    flight_mode: FlightMode
    custom_mode: int
    system_status: int


@dataclass(frozen=True, slots=True)
class LocalPose:
    """LOCAL_POSITION_NED in the map's ENU: metres and m/s; time_boot_s is the autopilot's."""

    position_enu_m: Vec3
    velocity_enu_mps: Vec3
    time_boot_s: float


@dataclass(frozen=True, slots=True)
class AttitudeReading:
    """ATTITUDE in ENU/FLU (see frames.Attitude)."""

    attitude: Attitude
    time_boot_s: float


@dataclass(frozen=True, slots=True)
class Battery:
    """Voltage (V), remaining fraction in [0, 1] (None when the autopilot does not know)."""

    voltage_v: float
    remaining_fraction: float | None


@dataclass(frozen=True, slots=True)
class Home:
    """HOME_POSITION: geodetic (deg, deg, m AMSL) and local ENU (m)."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    position_enu_m: Vec3


@dataclass(frozen=True, slots=True)
class Telemetry:
    """The newest of each kind (None until first heard)."""

    status: AutopilotStatus | None = None
    pose: LocalPose | None = None
    attitude: AttitudeReading | None = None
    battery: Battery | None = None
    landed_state: LandedState = LandedState.UNDEFINED
    home: Home | None = None
    global_position_enu_m: Vec3 | None = None


def is_autopilot_heartbeat(msg: Any) -> bool:
    """A heartbeat from an autopilot, not from a ground station or another companion."""
    return msg.autopilot != MAV_AUTOPILOT_INVALID and msg.type not in (
        MAV_TYPE_GCS,
        MAV_TYPE_ONBOARD_CONTROLLER,
    )


def autopilot_kind(autopilot_field: int) -> AutopilotKind:
    if autopilot_field == MAV_AUTOPILOT_PX4:
        return AutopilotKind.PX4
    if autopilot_field == MAV_AUTOPILOT_ARDUPILOTMEGA:
        return AutopilotKind.ARDUPILOT
    return AutopilotKind.OTHER


def decode_mode(kind: AutopilotKind, vehicle_type: int, custom_mode: int) -> FlightMode:
    if kind is AutopilotKind.PX4:
        main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
        for mode, (m, s) in PX4_MODES.items():
            if m == main and (s == sub or m != 4):
                return mode
        return FlightMode.UNKNOWN
    if kind is AutopilotKind.ARDUPILOT:
        table = ROVER_MODES if vehicle_type in ROVER_TYPES else COPTER_MODES
        return table.get(custom_mode, FlightMode.UNKNOWN)
    return FlightMode.UNKNOWN


def mode_command_params(kind: AutopilotKind, vehicle_type: int, mode: FlightMode) -> Vec3:
    """MAV_CMD_DO_SET_MODE's (param1, param2, param3) for `mode`: param1 = custom mode
    enabled; PX4 takes main and sub mode, ArduPilot its mode number."""
    if kind is AutopilotKind.PX4 and mode in PX4_MODES:
        main, sub = PX4_MODES[mode]
        return (1.0, float(main), float(sub))
    if kind is AutopilotKind.ARDUPILOT:
        rover = vehicle_type in ROVER_TYPES
        table, preferred = (
            (ROVER_MODES, ROVER_PREFERRED) if rover else (COPTER_MODES, COPTER_PREFERRED)
        )
        if mode in preferred:
            return (1.0, float(preferred[mode]), 0.0)
        for number, m in table.items():
            if m is mode:
                return (1.0, float(number), 0.0)
    raise ModeNotAvailable(f"{mode.name} on {kind.value} (vehicle type {vehicle_type})")


def translate_from_heartbeat(msg: Any) -> AutopilotStatus:
    kind = autopilot_kind(msg.autopilot)
    return AutopilotStatus(
        kind=kind,
        vehicle_type=msg.type,
        armed=bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED),
        flight_mode=decode_mode(kind, msg.type, msg.custom_mode),
        custom_mode=msg.custom_mode,
        system_status=msg.system_status,
    )


def translate_from_local_position(msg: Any) -> LocalPose:
    return LocalPose(
        ned_to_enu((msg.x, msg.y, msg.z)),
        ned_to_enu((msg.vx, msg.vy, msg.vz)),
        msg.time_boot_ms * 1e-3,
    )


def translate_from_attitude(msg: Any) -> AttitudeReading:
    ned = Attitude(msg.roll, msg.pitch, msg.yaw, msg.rollspeed, msg.pitchspeed, msg.yawspeed)
    return AttitudeReading(attitude_ned_to_enu(ned), msg.time_boot_ms * 1e-3)


def translate_from_sys_status(msg: Any) -> Battery:
    remaining = None if msg.battery_remaining < 0 else msg.battery_remaining / 100.0
    return Battery(msg.voltage_battery * 1e-3, remaining)


def translate_from_battery_status(msg: Any) -> Battery:
    cells = [v for v in msg.voltages if v != 65535]
    remaining = None if msg.battery_remaining < 0 else msg.battery_remaining / 100.0
    return Battery(sum(cells) * 1e-3, remaining)


def translate_from_home(msg: Any) -> Home:
    return Home(
        msg.latitude * 1e-7,
        msg.longitude * 1e-7,
        msg.altitude * 1e-3,
        ned_to_enu((msg.x, msg.y, msg.z)),
    )


def translate_from_global_position(msg: Any, origin: GeodeticOrigin) -> Vec3:
    return geodetic_to_enu(origin, msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3)


@dataclass(frozen=True, slots=True)
class SetpointFields:
    """SET_POSITION_TARGET_LOCAL_NED's fields for MAV_FRAME_LOCAL_NED (0 where ignored)."""

    type_mask: int
    position_ned_m: Vec3
    velocity_ned_mps: Vec3
    yaw_ned_rad: float


def translate_to_setpoint(
    position_enu_m: Vec3 | None, velocity_enu_mps: Vec3 | None, yaw_enu_rad: float | None
) -> SetpointFields:
    """What to put on the wire for a position and/or velocity setpoint (acceleration and yaw
    rate always ignored; ignored fields sent as 0). Neither position nor velocity: ValueError."""
    if position_enu_m is None and velocity_enu_mps is None:
        raise ValueError("a setpoint needs a position, a velocity or both")
    zero3 = (0.0, 0.0, 0.0)
    mask = IGNORE_ACCELERATION | IGNORE_YAW_RATE
    mask |= IGNORE_POSITION if position_enu_m is None else 0
    mask |= IGNORE_VELOCITY if velocity_enu_mps is None else 0
    mask |= IGNORE_YAW if yaw_enu_rad is None else 0
    return SetpointFields(
        mask,
        zero3 if position_enu_m is None else enu_to_ned(position_enu_m),
        zero3 if velocity_enu_mps is None else enu_to_ned(velocity_enu_mps),
        0.0 if yaw_enu_rad is None else yaw_enu_to_ned(yaw_enu_rad),
    )
