"""Differential-drive ground vehicle: the simulator's model of a zenswarm unit.

Kinematics are paper section II.A, eq 1-2::

    V_L = R_L * omega_L,   V_R = R_R * omega_R                  (1)
    V = (V_R + V_L) / 2,   omega = (V_R - V_L) / d               (2)

Frames and signs: world frame x/y in metres, yaw in radians counter-clockwise from +x, wrapped
to [-pi, pi). Positive wheel speed drives the vehicle forward; a faster right wheel turns it
left (positive omega).

Each wheel is a first-order motor following ``duty * max_wheel_speed_radps``; both the motor and
the pose are discretized exactly for a step with constant duty.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from messages.geometry import wrap_angle

# Below this |omega * dt / 2| the arc's sin(a)/a is evaluated by its Taylor series.
_SMALL_HALF_ANGLE_RAD = 1e-6


@dataclass(frozen=True)
class DiffDriveParams:
    """Physical parameters of a differential-drive vehicle.

    wheel_radius_m: nominal radius of both wheels, metres.
    axle_length_m: distance between the wheel contact points (d in eq 2), metres.
    max_wheel_speed_radps: wheel speed reached at duty 1, rad/s.
    motor_time_constant_s: first-order time constant of each motor, seconds (0 = instantaneous).
    body_radius_m: radius of the circular footprint, metres (collisions, obstacle inflation).
    """

    wheel_radius_m: float = 0.03
    axle_length_m: float = 0.15
    max_wheel_speed_radps: float = 15.0
    motor_time_constant_s: float = 0.05
    body_radius_m: float = 0.09


@dataclass(frozen=True)
class DiffDriveState:
    """Pose (world frame, metres and radians, yaw CCW from +x) and wheel speeds (rad/s)."""

    x_m: float
    y_m: float
    yaw_rad: float
    wheel_left_radps: float = 0.0
    wheel_right_radps: float = 0.0


def wheels_to_body(
    wheel_left_radps: float,
    wheel_right_radps: float,
    radius_left_m: float,
    radius_right_m: float,
    axle_length_m: float,
) -> tuple[float, float]:
    """Body speed V (m/s, forward) and turn rate omega (rad/s, CCW) from wheel speeds, eq 1-2."""
    v_left_mps = radius_left_m * wheel_left_radps
    v_right_mps = radius_right_m * wheel_right_radps
    return 0.5 * (v_right_mps + v_left_mps), (v_right_mps - v_left_mps) / axle_length_m


def body_to_wheels(
    speed_mps: float, turn_rate_radps: float, wheel_radius_m: float, axle_length_m: float
) -> tuple[float, float]:
    """Wheel speeds (left, right) in rad/s producing body speed (m/s) and turn rate (rad/s).

    Inverse of eq 1-2 for equal wheel radii.
    """
    half_track_mps = 0.5 * turn_rate_radps * axle_length_m
    return (
        (speed_mps - half_track_mps) / wheel_radius_m,
        (speed_mps + half_track_mps) / wheel_radius_m,
    )


def _arc_displacement(
    yaw_rad: float, speed_mps: float, turn_rate_radps: float, dt_s: float
) -> tuple[float, float]:
    """World-frame displacement (dx_m, dy_m) after dt_s at constant speed and turn rate.

    Exact circular arc: the chord has length ``V dt sin(a)/a`` with ``a = omega dt / 2`` and
    points along the mid-step heading ``yaw + a``; it reduces to a straight line when omega = 0.
    """
    half_angle = 0.5 * turn_rate_radps * dt_s
    if abs(half_angle) < _SMALL_HALF_ANGLE_RAD:
        sinc = 1.0 - half_angle * half_angle / 6.0
    else:
        sinc = math.sin(half_angle) / half_angle
    chord_m = speed_mps * dt_s * sinc
    heading = yaw_rad + half_angle
    return chord_m * math.cos(heading), chord_m * math.sin(heading)


def _motor_response(
    speed_radps: float, target_radps: float, time_constant_s: float, dt_s: float
) -> tuple[float, float]:
    """(speed at the end of the step, mean speed over the step) of a first-order motor, rad/s."""
    if time_constant_s <= 0.0:
        return target_radps, target_radps
    decay = math.exp(-dt_s / time_constant_s)
    gap = speed_radps - target_radps
    end_radps = target_radps + gap * decay
    mean_radps = target_radps + gap * (time_constant_s / dt_s) * (1.0 - decay)
    return end_radps, mean_radps


def step(
    state: DiffDriveState,
    params: DiffDriveParams,
    duty_left: float,
    duty_right: float,
    dt_s: float,
    radius_left_m: float | None = None,
    radius_right_m: float | None = None,
) -> DiffDriveState:
    """Advance the vehicle by dt_s seconds with constant motor duties in [-1, 1] (clipped).

    Each wheel speed relaxes exponentially toward ``duty * max_wheel_speed_radps`` with the
    motor time constant; the pose follows the exact arc of the body velocities averaged over
    the step (eq 1-2 are linear, so averaging wheel speeds first is exact for V and omega).
    radius_left_m / radius_right_m override the nominal wheel radius (fault injection, e.g. a
    wheel 1.5x larger); the axle length is unchanged. dt_s = 0 returns the state unchanged.
    """
    if dt_s < 0.0:
        raise ValueError(f"dt_s must be >= 0, got {dt_s}")
    if dt_s == 0.0:
        return state
    radius_left = params.wheel_radius_m if radius_left_m is None else radius_left_m
    radius_right = params.wheel_radius_m if radius_right_m is None else radius_right_m
    target_left = min(max(duty_left, -1.0), 1.0) * params.max_wheel_speed_radps
    target_right = min(max(duty_right, -1.0), 1.0) * params.max_wheel_speed_radps
    tau = params.motor_time_constant_s
    left_end, left_mean = _motor_response(state.wheel_left_radps, target_left, tau, dt_s)
    right_end, right_mean = _motor_response(state.wheel_right_radps, target_right, tau, dt_s)
    speed, turn_rate = wheels_to_body(
        left_mean, right_mean, radius_left, radius_right, params.axle_length_m
    )
    dx_m, dy_m = _arc_displacement(state.yaw_rad, speed, turn_rate, dt_s)
    return replace(
        state,
        x_m=state.x_m + dx_m,
        y_m=state.y_m + dy_m,
        yaw_rad=wrap_angle(state.yaw_rad + turn_rate * dt_s),
        wheel_left_radps=left_end,
        wheel_right_radps=right_end,
    )
