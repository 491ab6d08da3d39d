"""Tests of the PI wheel-speed loops on the simulated first-order motor."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from agent.control.pi import PIController, PIGains, WheelSpeedController
from sim.vehicles.diffdrive import DiffDriveParams, DiffDriveState, step

VEHICLE = DiffDriveParams()
DT_S = 0.01
SETPOINT_RADPS = 10.0
STALL_S = 2.0
# After a 2 s stall the anti-windup loop overshoots no more than after a plain step.
MAX_OVERSHOOT_AFTER_STALL_RADPS = 1.0


class _NaivePI:
    """The same PI law with output clipping but an always-running integrator (windup)."""

    def __init__(self, gains: PIGains) -> None:
        self._gains = gains
        self._integral = 0.0

    def update(self, error: float, dt_s: float, feedforward: float = 0.0) -> float:
        self._integral += error * dt_s
        g = self._gains
        output = feedforward + g.kp * error + g.ki * self._integral
        return min(max(output, g.output_min), g.output_max)


def _left_wheel_response(
    controller: PIController | _NaivePI, duration_s: float, stall_s: float, feedforward: bool
) -> np.ndarray:
    """Left-wheel speed (rad/s) per step; the wheel is held at 0 for the first stall_s."""
    state = DiffDriveState(0.0, 0.0, 0.0)
    speeds = []
    for k in range(round(duration_s / DT_S)):
        ff = SETPOINT_RADPS / VEHICLE.max_wheel_speed_radps if feedforward else 0.0
        duty = controller.update(SETPOINT_RADPS - state.wheel_left_radps, DT_S, feedforward=ff)
        state = step(state, VEHICLE, duty, 0.0, DT_S)
        if k * DT_S < stall_s:
            state = replace(state, wheel_left_radps=0.0)
        speeds.append(state.wheel_left_radps)
    return np.array(speeds)


@pytest.mark.parametrize("feedforward", [True, False])
def test_step_response_converges(feedforward: bool) -> None:
    speeds = _left_wheel_response(PIController(PIGains()), 2.0, 0.0, feedforward)
    assert abs(speeds[-1] - SETPOINT_RADPS) < 0.01
    assert np.all(np.abs(speeds[-50:] - SETPOINT_RADPS) < 0.05)  # settled over the last 0.5 s
    assert speeds.max() < SETPOINT_RADPS + MAX_OVERSHOOT_AFTER_STALL_RADPS


def test_output_saturation_is_respected() -> None:
    rng = np.random.default_rng(3)
    gains = PIGains(kp=2.0, ki=5.0, output_min=-0.4, output_max=0.7)
    controller = PIController(gains)
    for error, dt_s, ff in zip(
        rng.normal(0, 20, 500), rng.uniform(0, 0.1, 500), rng.normal(0, 1, 500), strict=True
    ):
        assert -0.4 <= controller.update(float(error), float(dt_s), float(ff)) <= 0.7


def test_anti_windup_bounds_overshoot_after_a_stall() -> None:
    stall_steps = round(STALL_S / DT_S)
    with_aw = _left_wheel_response(PIController(PIGains()), 4.0, STALL_S, True)[stall_steps:]
    naive = _left_wheel_response(_NaivePI(PIGains()), 4.0, STALL_S, True)[stall_steps:]
    overshoot_aw = with_aw.max() - SETPOINT_RADPS
    overshoot_naive = naive.max() - SETPOINT_RADPS
    assert overshoot_aw < MAX_OVERSHOOT_AFTER_STALL_RADPS
    assert overshoot_naive > 3.0 * max(overshoot_aw, 0.1)
    assert abs(with_aw[100] - SETPOINT_RADPS) < 0.1  # settled 1 s after release


def test_integrator_unwinds_when_error_reverses() -> None:
    controller = PIController(PIGains(kp=0.0, ki=1.0))
    outputs = [controller.update(5.0, 0.1) for _ in range(100)]
    assert outputs[-1] == 1.0  # saturated high; the integrator stops at 1
    assert controller.update(-1.0, 0.1) == pytest.approx(0.9)  # a reversed error acts at once


def test_reset_clears_the_integrator() -> None:
    controller = PIController(PIGains(kp=0.0, ki=1.0))
    controller.update(0.5, 1.0)
    assert controller.update(0.0, 0.1) == pytest.approx(0.5)
    controller.reset()
    assert controller.update(0.0, 0.1) == 0.0


def test_wheel_speed_controller_feedforward_and_independence() -> None:
    controller = WheelSpeedController(PIGains(), VEHICLE.max_wheel_speed_radps)
    left, right = controller.update(7.5, -3.0, 7.5, -3.0, DT_S)
    assert (left, right) == pytest.approx((0.5, -0.2))  # zero error: pure feedforward
    left, right = controller.update(7.5, -3.0, 6.5, -3.0, DT_S)
    assert left > 0.5 and right == pytest.approx(-0.2)
    controller.reset()
    assert controller.update(0.0, 0.0, 0.0, 0.0, DT_S) == (0.0, 0.0)
