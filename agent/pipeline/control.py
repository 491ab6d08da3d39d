"""Control stage: the body command to wheel-speed setpoints, and PI loops to motor duties.

Setpoints invert paper eq. 1-2 with the wheels' learned radii r_l, r_r and axle length d:
w_l = (v - omega d / 2) / r_l, w_r = (v + omega d / 2) / r_r, so a wheel found 1.5x larger
is driven 1.5x slower.

An overloaded agent (its actuations reach the vehicle ticks late) drives with its PI gains
scaled by OVERLOADED_GAIN_SCALE. The loop tuned for a fresh actuation every tick is unstable
once the vehicle runs on duties 3 ticks old (150 ms at 20 Hz): a limit cycle of +-13 rad/s
on the default drive even at a zero setpoint, which walked idle robots 0.5-0.8 m and drove
41 of the 64 robots of the real-time city into walls (79 contacts, most actuations late and
half the readings never answered). At a quarter of the gains the loop stays stable to past
12 ticks of delay (tests/agent/test_control_delay.py); the feedforward (setpoint / max wheel
speed) carries the speed, so little is lost but the correction's pace.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from agent.control.pi import PIGains, WheelSpeedController
from agent.guidance.pure_pursuit import GuidanceOutput

OVERLOADED_GAIN_SCALE = 0.25


def wheel_setpoints(
    speed_mps: float, turn_rate_radps: float, radii_m: tuple[float, float], axle_length_m: float
) -> tuple[float, float]:
    """Wheel speeds (rad/s) for a body speed (m/s) and turn rate (rad/s, CCW), with the
    wheels' learned radii (m): inverse of eq. 1-2."""
    half = 0.5 * turn_rate_radps * axle_length_m
    return (speed_mps - half) / radii_m[0], (speed_mps + half) / radii_m[1]


@dataclass(frozen=True)
class ControlInput:
    """command: the body speed and turn rate to drive (None: stand still). motors_off: the
    actuators are off (landed). radii_m: learned wheel radii (left, right), m. measured_radps:
    encoder wheel speeds (left, right), rad/s. dt_s: the tick length, s. overloaded: the agent
    says it misses its deadlines (its actuations arrive late): the detuned loops drive."""

    command: GuidanceOutput | None
    motors_off: bool
    radii_m: tuple[float, float]
    measured_radps: tuple[float, float]
    dt_s: float
    overloaded: bool = False


@dataclass(frozen=True)
class ControlOutput:
    """Wheel-speed setpoints (rad/s) and the duties sent to the motors, in [-1, 1]."""

    setpoint_left_radps: float
    setpoint_right_radps: float
    duty_left: float
    duty_right: float


class Control:
    """The two wheel-speed PI loops."""

    def __init__(self, gains: PIGains, max_wheel_speed_radps: float, axle_length_m: float) -> None:
        detuned = dataclasses.replace(
            gains, kp=gains.kp * OVERLOADED_GAIN_SCALE, ki=gains.ki * OVERLOADED_GAIN_SCALE
        )
        self.tuned = WheelSpeedController(gains, max_wheel_speed_radps)
        self.detuned = WheelSpeedController(detuned, max_wheel_speed_radps)
        self.wheels = self.tuned
        self.axle_length_m = axle_length_m

    def reset(self) -> None:
        """Forget the integrators (motors off)."""
        self.wheels.reset()

    def step(self, inp: ControlInput) -> ControlOutput:
        if inp.motors_off:
            self.wheels.reset()
            return ControlOutput(0.0, 0.0, 0.0, 0.0)
        wanted = self.detuned if inp.overloaded else self.tuned
        if wanted is not self.wheels:  # a fresh integrator: the feedforward carries the speed
            wanted.reset()
            self.wheels = wanted
        speed, turn = 0.0, 0.0
        if inp.command is not None:
            speed, turn = inp.command.speed_mps, inp.command.turn_rate_radps
        set_left, set_right = wheel_setpoints(speed, turn, inp.radii_m, self.axle_length_m)
        duty_left, duty_right = self.wheels.update(
            set_left, set_right, *inp.measured_radps, inp.dt_s
        )
        return ControlOutput(set_left, set_right, duty_left, duty_right)
