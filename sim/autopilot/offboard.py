"""The offboard setpoint stream as PX4 sees it: the newest target and when setpoints came.

Setpoints are SET_POSITION_TARGET_LOCAL_NED in MAV_FRAME_LOCAL_NED; type_mask bits set (or NaN
fields) mean "ignore". Kept in the sim's ENU via agent.links.frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mav

from agent.links.frames import ned_to_enu, yaw_ned_to_enu
from sim.autopilot.vehicle import Vec3

# PX4's docs ask for > 2 Hz before and during OFFBOARD; its commander only checks that the
# newest setpoint is younger than COM_OF_LOSS_T (offboard_control_signal_lost), which is what
# lets MAVSDK's set-a-setpoint-then-start() work. We do what the commander does.
STREAM_WINDOW_S = 1.0
MIN_SETPOINTS_IN_WINDOW = 1
TYPE_MASK_POS = 0b111
TYPE_MASK_VEL = 0b111000
TYPE_MASK_YAW = 1 << 10


@dataclass(frozen=True, slots=True)
class OffboardTarget:
    position_enu_m: Vec3 | None = None
    velocity_enu_mps: Vec3 | None = None
    yaw_enu_rad: float | None = None


def target_of(msg: mav.MAVLink_message) -> OffboardTarget:
    """The ENU target meant by a SET_POSITION_TARGET_LOCAL_NED (frame checked by the caller)."""
    mask = msg.type_mask
    pos, vel = (msg.x, msg.y, msg.z), (msg.vx, msg.vy, msg.vz)
    use_pos = not (mask & TYPE_MASK_POS) and all(math.isfinite(c) for c in pos)
    use_vel = not (mask & TYPE_MASK_VEL) and all(math.isfinite(c) for c in vel)
    use_yaw = not (mask & TYPE_MASK_YAW) and math.isfinite(msg.yaw)
    return OffboardTarget(
        ned_to_enu(pos) if use_pos else None,
        ned_to_enu(vel) if use_vel else None,
        yaw_ned_to_enu(msg.yaw) if use_yaw else None,
    )


class OffboardInput:
    def __init__(self) -> None:
        self.target = OffboardTarget()
        self._rx_s: list[float] = []

    def receive(self, now_s: float, msg: mav.MAVLink_message) -> bool:
        """Take a setpoint; False (and ignored) unless it is in MAV_FRAME_LOCAL_NED."""
        if msg.coordinate_frame != mav.MAV_FRAME_LOCAL_NED:
            return False
        self.target = target_of(msg)
        self._rx_s = [t for t in self._rx_s if now_s - t <= STREAM_WINDOW_S] + [now_s]
        return True

    def age_s(self, now_s: float) -> float:
        return now_s - self._rx_s[-1] if self._rx_s else math.inf

    def streaming(self, now_s: float, loss_timeout_s: float) -> bool:
        recent = [t for t in self._rx_s if now_s - t <= STREAM_WINDOW_S]
        return len(recent) >= MIN_SETPOINTS_IN_WINDOW and self.age_s(now_s) <= loss_timeout_s
