"""Pose estimation from wheel odometry and camera position fixes.

State ``[x_m, y_m, yaw_rad]`` in the world frame (yaw counter-clockwise from +x, kept wrapped to
[-pi, pi)). Prediction maps wheel speeds to body velocities with paper eq 1-2 and integrates the
unicycle exactly over the step (a circular arc). The motion depends on the heading through
cos(yaw) and sin(yaw), so the model is non-linear: this is an extended Kalman filter
(filterpy.kalman.ExtendedKalmanFilter) linearized about the current estimate. The camera
measures position only, which is linear in the state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from messages.geometry import wrap_angle

# Below this |omega * dt / 2| the arc's sin(a)/a and its derivative use Taylor series.
_SMALL_HALF_ANGLE_RAD = 1e-4
# Process-noise floor added on each state's variance per second of prediction (m^2/s and
# rad^2/s): keeps the covariance positive definite while the wheels are still, and is far below
# the wheel-noise terms while driving.
_Q_FLOOR_PER_S = 1e-9
# Position-only measurement: z = H x.
_H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


@dataclass(frozen=True)
class EstimatorParams:
    """Model and noise parameters.

    wheel_radius_m, axle_length_m: eq 1-2 geometry, metres.
    wheel_speed_std_radps: standard deviation of each measured wheel speed, rad/s, independent
    between wheels and between predictions.
    camera_std_m: standard deviation of each camera coordinate, metres.
    initial_position_std_m, initial_yaw_std_rad: initial uncertainty, metres and radians.
    """

    wheel_radius_m: float = 0.03
    axle_length_m: float = 0.15
    wheel_speed_std_radps: float = 0.1
    camera_std_m: float = 0.01
    initial_position_std_m: float = 0.05
    initial_yaw_std_rad: float = 0.3


def _sinc_and_derivative(a: float) -> tuple[float, float]:
    """sin(a)/a and its derivative with respect to a."""
    if abs(a) < _SMALL_HALF_ANGLE_RAD:
        return 1.0 - a * a / 6.0, -a / 3.0
    return math.sin(a) / a, (a * math.cos(a) - math.sin(a)) / (a * a)


def _arc_motion(
    yaw_rad: float, speed_mps: float, turn_rate_radps: float, dt_s: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact-arc displacement [dx, dy, dyaw] and its Jacobians w.r.t. yaw (3,) and (V, omega).

    The chord has length V dt sinc(a), a = omega dt / 2, along the heading yaw + a.
    Returns (delta (3,), d delta / d yaw (3,), d delta / d (V, omega) (3, 2)).
    """
    a = 0.5 * turn_rate_radps * dt_s
    sinc, dsinc = _sinc_and_derivative(a)
    heading = yaw_rad + a
    cos_h, sin_h = math.cos(heading), math.sin(heading)
    chord = speed_mps * dt_s * sinc
    delta = np.array([chord * cos_h, chord * sin_h, turn_rate_radps * dt_s])
    d_yaw = np.array([-chord * sin_h, chord * cos_h, 0.0])
    d_chord_d_omega = speed_mps * dt_s * dsinc * 0.5 * dt_s
    d_heading_d_omega = 0.5 * dt_s
    d_body = np.array(
        [
            [dt_s * sinc * cos_h, d_chord_d_omega * cos_h - chord * sin_h * d_heading_d_omega],
            [dt_s * sinc * sin_h, d_chord_d_omega * sin_h + chord * cos_h * d_heading_d_omega],
            [0.0, dt_s],
        ]
    )
    return delta, d_yaw, d_body


class PoseEstimator:
    """EKF on [x_m, y_m, yaw_rad] fusing wheel speeds (predict) and camera positions (update)."""

    def __init__(self, x_m: float, y_m: float, yaw_rad: float, params: EstimatorParams) -> None:
        self._params = params
        self._ekf = ExtendedKalmanFilter(dim_x=3, dim_z=2)
        self._ekf.x = np.array([[x_m], [y_m], [wrap_angle(yaw_rad)]])
        self._ekf.P = np.diag(
            [
                params.initial_position_std_m**2,
                params.initial_position_std_m**2,
                params.initial_yaw_std_rad**2,
            ]
        )
        self._ekf.R = np.eye(2) * params.camera_std_m**2
        r, d = params.wheel_radius_m, params.axle_length_m
        # d (V, omega) / d (wheel_left, wheel_right), from eq 1-2.
        self._body_from_wheels = np.array([[0.5 * r, 0.5 * r], [-r / d, r / d]])

    def predict(self, wheel_left_radps: float, wheel_right_radps: float, dt_s: float) -> None:
        """Propagate the estimate over dt_s seconds with measured wheel speeds (rad/s).

        F is the Jacobian of the motion w.r.t. the state; Q maps the wheel-speed noise through
        the Jacobian of the motion w.r.t. the wheel speeds, plus a small floor.
        dt_s <= 0 does nothing.
        """
        if not dt_s > 0.0:
            return
        ekf = self._ekf
        wheels = np.array([wheel_left_radps, wheel_right_radps])
        speed_mps, turn_rate_radps = self._body_from_wheels @ wheels
        yaw = float(ekf.x[2, 0])
        delta, d_yaw, d_body = _arc_motion(yaw, float(speed_mps), float(turn_rate_radps), dt_s)
        jacobian_f = np.eye(3)
        jacobian_f[:, 2] += d_yaw
        jacobian_wheels = d_body @ self._body_from_wheels
        wheel_variance = self._params.wheel_speed_std_radps**2
        q = wheel_variance * (jacobian_wheels @ jacobian_wheels.T)
        q += np.eye(3) * (_Q_FLOOR_PER_S * dt_s)
        ekf.F = jacobian_f
        ekf.Q = q
        ekf.x = ekf.x + delta.reshape(3, 1)
        ekf.x[2, 0] = wrap_angle(float(ekf.x[2, 0]))
        ekf.P = jacobian_f @ ekf.P @ jacobian_f.T + q
        ekf.x_prior = ekf.x.copy()
        ekf.P_prior = ekf.P.copy()

    def update_position(self, x_m: float, y_m: float) -> float:
        """Fuse a camera position fix (metres, world frame); returns the innovation's NIS.

        NIS = y^T S^-1 y is chi-square with 2 degrees of freedom when the filter is consistent.
        """
        ekf = self._ekf
        z = np.array([[x_m], [y_m]])
        ekf.update(z, HJacobian=lambda _x: _H, Hx=lambda x: _H @ x)
        ekf.x[2, 0] = wrap_angle(float(ekf.x[2, 0]))
        innovation = np.asarray(ekf.y).reshape(2)
        return float(innovation @ np.asarray(ekf.SI) @ innovation)

    @property
    def pose(self) -> tuple[float, float, float]:
        """Estimated (x_m, y_m, yaw_rad), yaw wrapped to [-pi, pi)."""
        x = self._ekf.x
        return float(x[0, 0]), float(x[1, 0]), wrap_angle(float(x[2, 0]))

    @property
    def covariance(self) -> np.ndarray:
        """3x3 covariance of [x_m, y_m, yaw_rad] (a copy)."""
        return np.array(self._ekf.P, dtype=float, copy=True)
