"""Gains, limits and setpoints of the quadrotor cascade (agent/control/cascade.py).

Every stage has its own frozen struct with units and bounds. The defaults fly the default
0.5 kg "+" frame of sim/vehicles/quadrotor.py with the loops about 3x apart in bandwidth
(rate ~20 rad/s, attitude ~7 rad/s, velocity ~3 rad/s, position ~1 rad/s), which keeps each
inner loop fast enough to look like a unit gain to the one around it and the rate loop well
below the motor's bandwidth (1 / motor_time_constant_s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from agent.control.mixer import MixerParams


def _positive(owner: object, *names: str) -> None:
    for name in names:
        value = np.asarray(getattr(owner, name), dtype=float)
        if not np.all(value > 0.0):
            raise ValueError(f"{name} must be > 0, got {value}")


def _non_negative(owner: object, *names: str) -> None:
    for name in names:
        value = np.asarray(getattr(owner, name), dtype=float)
        if not np.all(value >= 0.0):
            raise ValueError(f"{name} must be >= 0, got {value}")


@dataclass(frozen=True)
class PositionGains:
    """P loop: velocity setpoint (m/s) = kp_per_s * position error (m) + feed-forward.

    kp_per_s: (horizontal, vertical) gains, 1/s, > 0.
    max_horizontal_speed_mps, max_vertical_speed_mps: clamps of the velocity setpoint, > 0.
    """

    kp_per_s: tuple[float, float] = (1.2, 1.5)
    max_horizontal_speed_mps: float = 2.0
    max_vertical_speed_mps: float = 1.0

    def __post_init__(self) -> None:
        _positive(self, "kp_per_s", "max_horizontal_speed_mps", "max_vertical_speed_mps")


@dataclass(frozen=True)
class VelocityGains:
    """PID loop: acceleration setpoint (m/s^2, world) from the velocity error (m/s).

    kp_per_s: (horizontal, vertical), (m/s^2) per (m/s), > 0.
    ki_per_s2: (horizontal, vertical), (m/s^2) per m of integrated velocity error, >= 0.
    kd: (horizontal, vertical), (m/s^2) per (m/s^2), on the measured velocity's rate, >= 0.
    max_integral_mps2: bound on each axis's integral contribution ki * integral, m/s^2 (the
    integrator holds steady forces such as an accelerometer bias or a thrust error: a few m/s^2
    is plenty, and the bound is the overshoot budget after a long saturation).
    derivative_time_constant_s: low-pass on the derivative term, seconds, > 0.
    """

    kp_per_s: tuple[float, float] = (3.0, 4.0)
    ki_per_s2: tuple[float, float] = (1.0, 2.0)
    kd: tuple[float, float] = (0.0, 0.0)
    max_integral_mps2: tuple[float, float] = (2.0, 3.0)
    derivative_time_constant_s: float = 0.05

    def __post_init__(self) -> None:
        _positive(self, "kp_per_s", "derivative_time_constant_s")
        _non_negative(self, "ki_per_s2", "kd", "max_integral_mps2")


@dataclass(frozen=True)
class ThrustLimits:
    """Collective thrust and tilt limits applied to the acceleration setpoint.

    max_tilt_rad: largest angle of the thrust from vertical, in (0, pi/2).
    min_thrust_fraction, max_thrust_fraction: collective thrust bounds as fractions of the rotor
    range's maximum thrust (4 b W_max^2), 0 <= min < max <= 1. The gap to 1 (and to the rotor
    minimum) is the headroom kept for attitude torques: with the collective at c (in W^2 units)
    the mixer can still deliver a roll or pitch torque up to 2 l b min(W_max^2 - c, c - W_min^2).
    """

    max_tilt_rad: float = math.radians(35.0)
    min_thrust_fraction: float = 0.1
    max_thrust_fraction: float = 0.85

    def __post_init__(self) -> None:
        if not 0.0 < self.max_tilt_rad < 0.5 * math.pi:
            raise ValueError(f"max_tilt_rad must be in (0, pi/2), got {self.max_tilt_rad}")
        if not 0.0 <= self.min_thrust_fraction < self.max_thrust_fraction <= 1.0:
            raise ValueError(
                "need 0 <= min_thrust_fraction < max_thrust_fraction <= 1, got "
                f"{self.min_thrust_fraction}, {self.max_thrust_fraction}"
            )


@dataclass(frozen=True)
class AttitudeGains:
    """P loop on the rotation error: body rate setpoint (rad/s) = -kp * e_R.

    kp_per_s: (roll, pitch, yaw), 1/s, > 0 (yaw softer: it never threatens the hover).
    max_rate_radps: (roll, pitch, yaw) clamps of the rate setpoint, rad/s, > 0.
    """

    kp_per_s: tuple[float, float, float] = (7.0, 7.0, 3.0)
    max_rate_radps: tuple[float, float, float] = (4.0, 4.0, 2.0)

    def __post_init__(self) -> None:
        _positive(self, "kp_per_s", "max_rate_radps")


@dataclass(frozen=True)
class RateGains:
    """PID loop on body rates: angular acceleration setpoint (rad/s^2), times the inertia.

    kp_per_s: (roll, pitch, yaw), (rad/s^2) per (rad/s), > 0.
    ki_per_s2: (roll, pitch, yaw), (rad/s^2) per rad of integrated rate error, >= 0.
    kd: (roll, pitch, yaw), (rad/s^2) per (rad/s^2) of measured rate change, >= 0.
    max_integral_radps2: bound on each integral contribution, rad/s^2.
    derivative_time_constant_s: low-pass on the derivative term, seconds, > 0.
    """

    kp_per_s: tuple[float, float, float] = (20.0, 20.0, 8.0)
    # Yaw's integrator is slow on purpose: what it gathers while the yaw accelerates unwinds
    # through the zero at -ki/kp, and 2.0 left a 9 mrad tail for 5 s after a quarter turn.
    ki_per_s2: tuple[float, float, float] = (10.0, 10.0, 0.5)
    kd: tuple[float, float, float] = (0.0, 0.0, 0.0)
    max_integral_radps2: tuple[float, float, float] = (10.0, 10.0, 5.0)
    derivative_time_constant_s: float = 0.02

    def __post_init__(self) -> None:
        _positive(self, "kp_per_s", "derivative_time_constant_s")
        _non_negative(self, "ki_per_s2", "kd", "max_integral_radps2")


@dataclass(frozen=True)
class CascadeParams:
    """Vehicle constants the controller believes, and the gains of every stage.

    mass_kg: > 0. inertia_kg_m2: diagonal (Ixx, Iyy, Izz), kg m^2, > 0.
    gravity_mps2: > 0. mixer: rotor coefficients and limits.
    """

    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]
    mixer: MixerParams
    gravity_mps2: float = 9.81
    position: PositionGains = field(default_factory=PositionGains)
    velocity: VelocityGains = field(default_factory=VelocityGains)
    thrust: ThrustLimits = field(default_factory=ThrustLimits)
    attitude: AttitudeGains = field(default_factory=AttitudeGains)
    rate: RateGains = field(default_factory=RateGains)

    def __post_init__(self) -> None:
        _positive(self, "mass_kg", "inertia_kg_m2", "gravity_mps2")

    @property
    def hover_thrust_n(self) -> float:
        """Collective thrust that balances gravity, N."""
        return self.mass_kg * self.gravity_mps2


@dataclass(frozen=True)
class PositionSetpoint:
    """Hold or track a position (m, world ENU) with a velocity feed-forward (m/s) and a yaw."""

    position_m: tuple[float, float, float]
    velocity_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class VelocitySetpoint:
    """Track a velocity (m/s, world ENU) and a yaw (rad); no position loop."""

    velocity_mps: tuple[float, float, float]
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class AttitudeSetpoint:
    """Hold an attitude (Z-Y-X roll, pitch, yaw, rad) with a fixed collective thrust (N): the
    paper's first flights (section IV.A), with the position controller turned off."""

    attitude_rad: tuple[float, float, float]
    thrust_n: float


Setpoint = PositionSetpoint | VelocitySetpoint | AttitudeSetpoint
