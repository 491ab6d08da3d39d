"""The emulator's parameters: PX4's names, units, defaults and bounds, and the wire encoding.

PX4 sends INT32 parameters byte-wise (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE): the int's
four bytes are put in PARAM_VALUE.param_value's float as they are, not converted.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Literal

MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9


@dataclass(frozen=True, slots=True)
class ParamSpec:
    name: str
    kind: Literal["int32", "float"]
    default: float
    min_value: float
    max_value: float
    description: str

    @property
    def mav_type(self) -> int:
        return MAV_PARAM_TYPE_INT32 if self.kind == "int32" else MAV_PARAM_TYPE_REAL32


PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("COM_OF_LOSS_T", "float", 1.0, 0.0, 60.0, "offboard setpoint loss timeout, s"),
    ParamSpec(
        "COM_OBL_RC_ACT",
        "int32",
        0,
        0,
        7,
        "offboard loss action: 0 position, 1 altitude, 2 manual (no RC here: land),"
        " 3 return, 4 land, 5 hold, 6 terminate (not flown: land), 7 disarm",
    ),
    ParamSpec("COM_FAIL_ACT_T", "float", 5.0, 0.0, 25.0, "hold before a failsafe action, s"),
    ParamSpec("COM_DISARM_LAND", "float", 2.0, -1.0, 20.0, "auto-disarm after landing, s (<0 off)"),
    ParamSpec("COM_DISARM_PRFLT", "float", 10.0, -1.0, 20.0, "auto-disarm if no takeoff, s"),
    ParamSpec("MPC_XY_CRUISE", "float", 5.0, 1.0, 20.0, "horizontal cruise speed, m/s"),
    ParamSpec("MPC_Z_VEL_MAX_UP", "float", 3.0, 0.5, 8.0, "max climb rate, m/s"),
    ParamSpec("MPC_Z_VEL_MAX_DN", "float", 1.5, 0.5, 4.0, "max descent rate, m/s"),
    ParamSpec("MPC_TKO_SPEED", "float", 1.5, 1.0, 5.0, "takeoff climb rate, m/s"),
    ParamSpec("MPC_LAND_SPEED", "float", 0.7, 0.6, 3.0, "landing descent rate, m/s"),
    ParamSpec("MIS_TAKEOFF_ALT", "float", 2.5, 0.0, 1000.0, "takeoff altitude above home, m"),
    ParamSpec("RTL_RETURN_ALT", "float", 60.0, 0.0, 1000.0, "return altitude above home, m"),
    ParamSpec("BAT_LOW_THR", "float", 0.15, 0.12, 0.5, "low battery: arming denied, fraction"),
    ParamSpec(
        "EKF2_EV_CTRL", "int32", 0, 0, 15, "external vision: bit 0 = position from vision only"
    ),
    ParamSpec("MAV_SYS_ID", "int32", 1, 1, 250, "MAVLink system id (read at boot)"),
)
PARAM_BY_NAME = {p.name: p for p in PARAMS}


def encode_param(spec: ParamSpec, value: float) -> float:
    """The float put on the wire for `value` (INT32 byte-wise, see the module docstring)."""
    if spec.kind == "int32":
        return float(struct.unpack("<f", struct.pack("<i", int(value)))[0])
    return float(value)


def decode_param(spec: ParamSpec, wire_value: float) -> float:
    """The value meant by a PARAM_SET's float for `spec`."""
    if spec.kind == "int32":
        return float(struct.unpack("<i", struct.pack("<f", wire_value))[0])
    return float(wire_value)


def in_bounds(spec: ParamSpec, value: float) -> bool:
    return math.isfinite(value) and spec.min_value <= value <= spec.max_value
