"""Tests of the odometry + camera pose EKF against the simulated vehicle."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest
from scipy.stats import chi2

from agent.estimation.kalman import EstimatorParams, PoseEstimator, _arc_motion
from sim.vehicles.diffdrive import DiffDriveParams, DiffDriveState, body_to_wheels, step

VEHICLE = DiffDriveParams()
ESTIMATOR = EstimatorParams()
DT_S = 0.02
CAMERA_PERIOD_STEPS = 5  # 10 Hz fixes at 50 Hz odometry
DURATION_S = 10.0
INITIAL_YAW_ERROR_RAD = 0.3
MAX_POSITION_RMS_AFTER_1S_M = 0.015
MAX_YAW_ERROR_AFTER_3S_RAD = 0.05


@dataclass
class Errors:
    position_m: np.ndarray  # per odometry step
    yaw_rad: np.ndarray  # per odometry step, absolute
    nis: np.ndarray  # per camera fix


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _drive_straight(seed: int) -> Errors:
    """0.3 m/s along +x with noisy wheel speeds; the estimator starts 0.3 rad off in yaw."""
    rng = np.random.default_rng(seed)
    duty = 2.0 / 3.0
    wheel = duty * VEHICLE.max_wheel_speed_radps
    truth = DiffDriveState(0.0, 0.0, 0.0, wheel, wheel)
    estimator = PoseEstimator(0.0, 0.0, INITIAL_YAW_ERROR_RAD, ESTIMATOR)
    position, yaw, nis = [], [], []
    for k in range(1, round(DURATION_S / DT_S) + 1):
        truth = step(truth, VEHICLE, duty, duty, DT_S)
        noise = rng.normal(0.0, ESTIMATOR.wheel_speed_std_radps, 2)
        estimator.predict(
            truth.wheel_left_radps + noise[0], truth.wheel_right_radps + noise[1], DT_S
        )
        if k % CAMERA_PERIOD_STEPS == 0:
            fix = np.array([truth.x_m, truth.y_m]) + rng.normal(0.0, ESTIMATOR.camera_std_m, 2)
            nis.append(estimator.update_position(float(fix[0]), float(fix[1])))
        x_m, y_m, yaw_rad = estimator.pose
        position.append(math.hypot(x_m - truth.x_m, y_m - truth.y_m))
        yaw.append(abs(_wrap(yaw_rad - truth.yaw_rad)))
    return Errors(np.array(position), np.array(yaw), np.array(nis))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_straight_line_converges(seed: int) -> None:
    errors = _drive_straight(seed)
    after_1s = round(1.0 / DT_S)
    assert math.sqrt(np.mean(errors.position_m[after_1s:] ** 2)) < MAX_POSITION_RMS_AFTER_1S_M
    assert errors.yaw_rad[round(3.0 / DT_S) :].max() < MAX_YAW_ERROR_AFTER_3S_RAD
    assert errors.yaw_rad[-1] < 0.1 * INITIAL_YAW_ERROR_RAD


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nis_is_chi_square_2_dof(seed: int) -> None:
    nis = _drive_straight(seed).nis
    # The sum of n consistent NIS values is chi-square with 2n dof: a 99.9 % two-sided band.
    low, high = chi2.ppf([0.0005, 0.9995], 2 * nis.size) / nis.size
    assert low < nis.mean() < high
    assert 1.4 < low and high < 2.8  # the band is tight enough to mean something


def _central_difference(argument: int, values: tuple[float, float, float, float]) -> np.ndarray:
    """d delta / d values[argument] of _arc_motion by central differences."""
    h = 1e-6
    plus, minus = list(values), list(values)
    plus[argument] += h
    minus[argument] -= h
    return np.asarray((_arc_motion(*plus)[0] - _arc_motion(*minus)[0]) / (2.0 * h), dtype=float)


@pytest.mark.parametrize("turn", [1.9, -0.7, 1e-7, 0.0])
def test_motion_model_and_jacobians(turn: float) -> None:
    yaw, speed, dt_s = 0.7, 0.3, 0.05
    delta, d_yaw, d_body = _arc_motion(yaw, speed, turn, dt_s)
    values = (yaw, speed, turn, dt_s)
    np.testing.assert_allclose(d_yaw, _central_difference(0, values), atol=1e-8)
    numeric_body = np.stack([_central_difference(1, values), _central_difference(2, values)], 1)
    np.testing.assert_allclose(d_body, numeric_body, atol=1e-8)
    # The same exact arc as the simulator, with instantaneous motors.
    left, right = body_to_wheels(speed, turn, VEHICLE.wheel_radius_m, VEHICLE.axle_length_m)
    instant = replace(VEHICLE, motor_time_constant_s=0.0)
    max_speed = VEHICLE.max_wheel_speed_radps
    moved = step(DiffDriveState(0.0, 0.0, yaw), instant, left / max_speed, right / max_speed, dt_s)
    np.testing.assert_allclose(delta, [moved.x_m, moved.y_m, moved.yaw_rad - yaw], atol=1e-12)


def test_predicted_covariance_matches_monte_carlo() -> None:
    """Odometry-only: F and Q must reproduce the spread of many noisy dead-reckoning runs."""
    rng = np.random.default_rng(11)
    runs, steps = 4000, 100
    wheels = np.array([7.5, 10.5])  # rad/s: a left-curving arc at ~0.27 m/s
    quiet = replace(ESTIMATOR, initial_position_std_m=1e-9, initial_yaw_std_rad=1e-9)
    estimator = PoseEstimator(0.0, 0.0, 0.2, quiet)
    pose = np.zeros((runs, 3))
    pose[:, 2] = 0.2
    r, d = ESTIMATOR.wheel_radius_m, ESTIMATOR.axle_length_m
    for _ in range(steps):
        estimator.predict(float(wheels[0]), float(wheels[1]), DT_S)
        noisy = wheels + rng.normal(0.0, ESTIMATOR.wheel_speed_std_radps, (runs, 2))
        speed = r * noisy.mean(axis=1)
        turn = r * (noisy[:, 1] - noisy[:, 0]) / d
        half = 0.5 * turn * DT_S
        chord = speed * DT_S * np.sinc(half / np.pi)  # np.sinc(x) = sin(pi x) / (pi x)
        pose[:, 0] += chord * np.cos(pose[:, 2] + half)
        pose[:, 1] += chord * np.sin(pose[:, 2] + half)
        pose[:, 2] += turn * DT_S
    np.testing.assert_allclose(estimator.pose, pose.mean(axis=0), atol=2e-3)
    predicted = estimator.covariance
    sampled = np.cov(pose.T)
    scale = np.sqrt(np.outer(np.diag(predicted), np.diag(predicted)))
    # 4000 samples estimate a variance to about 2 %; allow 10 % of the product of the stds.
    assert np.all(np.abs(sampled - predicted) / scale < 0.1)


def test_yaw_stays_wrapped_and_covariance_is_symmetric() -> None:
    estimator = PoseEstimator(0.0, 0.0, 3.0, ESTIMATOR)
    for _ in range(100):
        estimator.predict(-10.0, 10.0, DT_S)  # turning in place at 4 rad/s
        _, _, yaw_rad = estimator.pose
        assert -math.pi <= yaw_rad < math.pi
    covariance = estimator.covariance
    np.testing.assert_allclose(covariance, covariance.T, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(covariance) > 0.0)
    covariance[0, 0] = 99.0
    assert estimator.covariance[0, 0] != 99.0  # a copy
    assert estimator.pose[2] == pytest.approx(_wrap(3.0 + 4.0 * 100 * DT_S))
