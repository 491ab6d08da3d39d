"""Tests of the differential-drive vehicle model (paper eq 1-2, first-order motors)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.vehicles.diffdrive import (
    DiffDriveParams,
    DiffDriveState,
    body_to_wheels,
    step,
    wheels_to_body,
)

PARAMS = DiffDriveParams()


def _steady(duty_left: float, duty_right: float, yaw_rad: float = 0.0) -> DiffDriveState:
    """A vehicle at the origin whose wheels already turn at the speed the duties command."""
    return DiffDriveState(
        0.0,
        0.0,
        yaw_rad,
        wheel_left_radps=duty_left * PARAMS.max_wheel_speed_radps,
        wheel_right_radps=duty_right * PARAMS.max_wheel_speed_radps,
    )


def _drive(
    state: DiffDriveState, duty_left: float, duty_right: float, duration_s: float, dt_s: float
) -> DiffDriveState:
    for _ in range(round(duration_s / dt_s)):
        state = step(state, PARAMS, duty_left, duty_right, dt_s)
    return state


def test_wheels_to_body_matches_eq_1_2_by_hand() -> None:
    # V_L = 0.03 * 10 = 0.3, V_R = 0.03 * 20 = 0.6; V = 0.45, omega = 0.3 / 0.15 = 2.
    speed, turn = wheels_to_body(10.0, 20.0, 0.03, 0.03, 0.15)
    assert speed == pytest.approx(0.45, abs=1e-12)
    assert turn == pytest.approx(2.0, abs=1e-12)
    # Unequal radii: V_L = 0.045 * 10 = 0.45, V_R = 0.03 * 10 = 0.3; omega = -0.15 / 0.15.
    speed, turn = wheels_to_body(10.0, 10.0, 0.045, 0.03, 0.15)
    assert speed == pytest.approx(0.375, abs=1e-12)
    assert turn == pytest.approx(-1.0, abs=1e-12)


@pytest.mark.parametrize(("speed", "turn"), [(0.45, 2.0), (-0.2, 0.7), (0.0, -3.0), (0.3, 0.0)])
def test_body_to_wheels_inverts_wheels_to_body(speed: float, turn: float) -> None:
    left, right = body_to_wheels(speed, turn, 0.03, 0.15)
    assert wheels_to_body(left, right, 0.03, 0.03, 0.15) == pytest.approx((speed, turn))


def test_straight_line() -> None:
    state = _drive(_steady(0.5, 0.5), 0.5, 0.5, duration_s=2.0, dt_s=0.02)
    # V = 0.5 * 15 rad/s * 0.03 m = 0.225 m/s.
    assert state.x_m == pytest.approx(0.45, abs=1e-9)
    assert state.y_m == pytest.approx(0.0, abs=1e-12)
    assert state.yaw_rad == pytest.approx(0.0, abs=1e-12)


def test_turn_in_place_and_yaw_wrap() -> None:
    state = _drive(_steady(-0.5, 0.5), -0.5, 0.5, duration_s=2.0, dt_s=0.01)
    # omega = (0.225 + 0.225) / 0.15 = 3 rad/s, so 6 rad, wrapped: 6 - 2 pi.
    assert math.hypot(state.x_m, state.y_m) < 1e-12
    assert state.yaw_rad == pytest.approx(6.0 - 2.0 * math.pi, abs=1e-9)
    assert -math.pi <= state.yaw_rad < math.pi


def test_circle_has_radius_v_over_omega() -> None:
    duty_left, duty_right = 0.4, 0.6
    speed, turn = wheels_to_body(6.0, 9.0, 0.03, 0.03, 0.15)
    radius_m = speed / turn  # 0.225 / 0.6 = 0.375 m, centre on the left, at (0, R)
    state = _steady(duty_left, duty_right)
    period_s = 2.0 * math.pi / turn
    steps = 400
    for _ in range(steps):
        state = step(state, PARAMS, duty_left, duty_right, period_s / steps)
        assert math.hypot(state.x_m, state.y_m - radius_m) == pytest.approx(radius_m, abs=1e-9)
    assert math.hypot(state.x_m, state.y_m) < 1e-9  # back at the start after one period


def test_pose_is_exact_for_any_step_size() -> None:
    coarse = _drive(_steady(0.2, 0.9, yaw_rad=0.4), 0.2, 0.9, duration_s=1.0, dt_s=0.25)
    fine = _drive(_steady(0.2, 0.9, yaw_rad=0.4), 0.2, 0.9, duration_s=1.0, dt_s=0.001)
    assert (coarse.x_m, coarse.y_m, coarse.yaw_rad) == pytest.approx(
        (fine.x_m, fine.y_m, fine.yaw_rad), abs=1e-9
    )


def test_larger_left_wheel_curves_right() -> None:
    state = DiffDriveState(0.0, 0.0, 0.0, 7.5, 7.5)
    for _ in range(100):
        state = step(state, PARAMS, 0.5, 0.5, 0.01, radius_left_m=1.5 * PARAMS.wheel_radius_m)
    # The left wheel covers more ground: clockwise turn, drifting to -y while driving +x.
    assert state.yaw_rad < -0.5
    assert state.y_m < -0.01
    assert state.x_m > 0.1


def test_motor_first_order_response() -> None:
    tau = PARAMS.motor_time_constant_s
    target = PARAMS.max_wheel_speed_radps
    state = DiffDriveState(0.0, 0.0, 0.0)
    times = np.arange(1, 41) * 0.005
    for t in times:
        state = step(state, PARAMS, 1.0, 1.0, 0.005)
        assert state.wheel_left_radps == pytest.approx(target * (1.0 - math.exp(-t / tau)))
    # Distance is the integral of the exponential rise: r * target * (T - tau (1 - e^-T/tau)).
    duration = times[-1]
    expected_x = PARAMS.wheel_radius_m * target * (duration - tau * (1 - math.exp(-duration / tau)))
    assert state.x_m == pytest.approx(expected_x, rel=1e-9)
    assert state.wheel_right_radps == pytest.approx(state.wheel_left_radps)


def test_duty_is_clipped() -> None:
    clipped = step(DiffDriveState(0.0, 0.0, 0.0), PARAMS, 3.0, -7.0, 0.1)
    limit = step(DiffDriveState(0.0, 0.0, 0.0), PARAMS, 1.0, -1.0, 0.1)
    assert clipped == limit


def test_zero_dt_is_identity_and_negative_dt_raises() -> None:
    state = _steady(0.3, 0.3)
    assert step(state, PARAMS, 1.0, 1.0, 0.0) == state
    with pytest.raises(ValueError, match="dt_s"):
        step(state, PARAMS, 1.0, 1.0, -0.01)
