"""PI control of wheel speeds (paper section II.A: eq 1-2 are linear, so a PI loop suffices).

The output is a motor duty in [-1, 1] (sign = direction). Anti-windup is conditional
integration: the integrator is frozen while the output is saturated in the direction the
error would push it further.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PIGains:
    """Gains and output limits of a PI loop on wheel speed.

    kp: duty per rad/s of speed error. ki: duty per rad of integrated speed error.
    output_min, output_max: saturation limits of the duty (output_min < output_max).
    """

    kp: float = 0.05
    ki: float = 0.5
    output_min: float = -1.0
    output_max: float = 1.0

    def __post_init__(self) -> None:
        if not self.output_min < self.output_max:
            raise ValueError(
                f"output_min ({self.output_min}) must be < output_max ({self.output_max})"
            )


class PIController:
    """One saturated PI loop with conditional-integration anti-windup."""

    def __init__(self, gains: PIGains) -> None:
        self._gains = gains
        self._integral = 0.0  # integrated error, error units * s

    def update(self, error: float, dt_s: float, feedforward: float = 0.0) -> float:
        """Output for this error (setpoint - measurement) after dt_s seconds, saturated.

        feedforward is added to the PI terms before saturation. dt_s <= 0 (or non-finite)
        integrates nothing. The integrator does not grow while the output is saturated in
        the error's direction.
        """
        g = self._gains
        candidate = self._integral
        if dt_s > 0.0 and math.isfinite(dt_s) and math.isfinite(error):
            candidate += error * dt_s
        unsaturated = feedforward + g.kp * error + g.ki * candidate
        pushing_up = unsaturated > g.output_max and error > 0.0
        pushing_down = unsaturated < g.output_min and error < 0.0
        if not (pushing_up or pushing_down):
            self._integral = candidate
        output = feedforward + g.kp * error + g.ki * self._integral
        return min(max(output, g.output_min), g.output_max)

    def reset(self) -> None:
        """Clear the integrator."""
        self._integral = 0.0


class WheelSpeedController:
    """Two PI loops (left, right): duty in [-1, 1] from wheel-speed setpoints and measured wheel
    speeds (rad/s), with feedforward setpoint / max_wheel_speed_radps."""

    def __init__(self, gains: PIGains, max_wheel_speed_radps: float) -> None:
        if not max_wheel_speed_radps > 0.0:
            raise ValueError(f"max_wheel_speed_radps must be > 0, got {max_wheel_speed_radps}")
        self._max_wheel_speed_radps = max_wheel_speed_radps
        self._left = PIController(gains)
        self._right = PIController(gains)

    def update(
        self,
        setpoint_left_radps: float,
        setpoint_right_radps: float,
        measured_left_radps: float,
        measured_right_radps: float,
        dt_s: float,
    ) -> tuple[float, float]:
        """(duty_left, duty_right) for wheel-speed setpoints and measurements in rad/s."""
        duty_left = self._left.update(
            setpoint_left_radps - measured_left_radps,
            dt_s,
            feedforward=setpoint_left_radps / self._max_wheel_speed_radps,
        )
        duty_right = self._right.update(
            setpoint_right_radps - measured_right_radps,
            dt_s,
            feedforward=setpoint_right_radps / self._max_wheel_speed_radps,
        )
        return duty_left, duty_right

    def reset(self) -> None:
        """Clear both integrators."""
        self._left.reset()
        self._right.reset()
