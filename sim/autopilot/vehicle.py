"""The vehicle an emulated autopilot flies: its contract and a kinematic stand-in.

Frame: the sim's map ENU (x east, y north, z up, m; yaw CCW from east, rad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Protocol

Vec3 = tuple[float, float, float]

ON_GROUND_Z_M = 0.02


@dataclass(frozen=True, slots=True)
class VehicleState:
    """What the autopilot's estimator would report. `position_valid` False models a lost
    estimate (no GNSS, no vision); `on_ground` is the land detector's output."""

    position_enu_m: Vec3
    velocity_enu_mps: Vec3
    roll_rad: float
    pitch_rad: float
    yaw_enu_rad: float
    yawspeed_enu_radps: float
    on_ground: bool
    position_valid: bool = True


@dataclass(frozen=True, slots=True)
class InnerSetpoint:
    """The autopilot's demand on the inner loop. With a position, velocity is a feed-forward;
    with neither, hold still (the vehicle brakes). Disarmed: motors off."""

    armed: bool
    position_enu_m: Vec3 | None = None
    velocity_enu_mps: Vec3 | None = None
    yaw_enu_rad: float | None = None
    max_speed_xy_mps: float = 5.0
    max_climb_mps: float = 3.0
    max_descent_mps: float = 1.5


IDLE = InnerSetpoint(armed=False)


class Vehicle(Protocol):
    """A vehicle flown by the emulator. state(): the newest estimate. step(dt_s, setpoint):
    advance by dt_s seconds under the setpoint (no clock inside; deterministic)."""

    def state(self) -> VehicleState: ...

    def step(self, dt_s: float, setpoint: InnerSetpoint) -> None: ...


def _limit(v: Vec3, sp: InnerSetpoint) -> Vec3:
    speed_xy = math.hypot(v[0], v[1])
    scale = min(1.0, sp.max_speed_xy_mps / speed_xy) if speed_xy > 0 else 1.0
    vz = min(max(v[2], -sp.max_descent_mps), sp.max_climb_mps)
    return (v[0] * scale, v[1] * scale, vz)


class KinematicVehicle:
    """A point that follows its commanded velocity with a first-order lag:
    v_cmd = v_ff + k_p (p_sp - p) (limited), dv/dt = (v_cmd - v) / tau, dp/dt = v; the ground
    z = 0 stops descent; yaw turns toward its setpoint at a rate (yaw_sp - yaw) / tau_yaw.
    Disarmed in the air it sinks at 2 m/s (a stand-in for a fall)."""

    def __init__(
        self,
        position_enu_m: Vec3 = (0.0, 0.0, 0.0),
        yaw_enu_rad: float = 0.0,
        *,
        tau_s: float = 0.3,
        kp_per_s: float = 1.5,
        tau_yaw_s: float = 0.5,
    ) -> None:
        self._p = position_enu_m
        self._v: Vec3 = (0.0, 0.0, 0.0)
        self._yaw = yaw_enu_rad
        self._yaw_rate = 0.0
        self._tau_s, self._kp, self._tau_yaw_s = tau_s, kp_per_s, tau_yaw_s
        self.position_valid = True

    def state(self) -> VehicleState:
        on_ground = self._p[2] <= ON_GROUND_Z_M and self._v[2] <= 0.1
        return VehicleState(
            self._p, self._v, 0.0, 0.0, self._yaw, self._yaw_rate, on_ground, self.position_valid
        )

    def _command(self, sp: InnerSetpoint) -> Vec3:
        if not sp.armed:
            return (0.0, 0.0, -2.0 if self._p[2] > 0.0 else 0.0)
        v_ff = sp.velocity_enu_mps or (0.0, 0.0, 0.0)
        if sp.position_enu_m is None:
            return _limit(v_ff, sp)
        err = [a - b for a, b in zip(sp.position_enu_m, self._p, strict=True)]
        return _limit(
            (v_ff[0] + self._kp * err[0], v_ff[1] + self._kp * err[1], v_ff[2] + self._kp * err[2]),
            sp,
        )

    def step(self, dt_s: float, setpoint: InnerSetpoint) -> None:
        alpha = 1.0 - math.exp(-dt_s / self._tau_s)
        v_cmd = self._command(setpoint)
        v = tuple(v0 + alpha * (vc - v0) for v0, vc in zip(self._v, v_cmd, strict=True))
        p = tuple(p0 + vi * dt_s for p0, vi in zip(self._p, v, strict=True))
        if p[2] <= 0.0:
            p, v = (p[0], p[1], 0.0), (v[0], v[1], max(v[2], 0.0))
            if not setpoint.armed:
                v = (0.0, 0.0, 0.0)
        self._p, self._v = (p[0], p[1], p[2]), (v[0], v[1], v[2])
        if setpoint.armed and setpoint.yaw_enu_rad is not None:
            err = math.remainder(setpoint.yaw_enu_rad - self._yaw, math.tau)
            self._yaw_rate = err / self._tau_yaw_s
            self._yaw = math.remainder(self._yaw + self._yaw_rate * dt_s, math.tau)
        else:
            self._yaw_rate = 0.0


def with_position_valid(state: VehicleState, valid: bool) -> VehicleState:
    return replace(state, position_valid=valid)
