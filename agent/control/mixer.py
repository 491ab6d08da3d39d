"""Rotor speeds from collective thrust and body torques: the inverse of paper eq 11, with limits.

Rotors 1 front, 2 right, 3 rear, 4 left ("+" frame), body front/left/up. With s_i = W_i^2
(rad^2/s^2), b the thrust coefficient (N s^2), d the drag coefficient (N m s^2), l the arm (m):

    U1 = b (s1 + s2 + s3 + s4)        collective thrust, N
    U2 = l b (s4 - s2)                roll torque, N m
    U3 = l b (s3 - s1)                pitch torque, N m (positive = nose down)
    U4 = d (-s1 + s2 - s3 + s4)       yaw torque, N m

so with T = U1 / b, A = U2 / (l b), B = U3 / (l b), C = U4 / d:

    s1 = (T - C)/4 - B/2,  s3 = (T - C)/4 + B/2,  s2 = (T + C)/4 - A/2,  s4 = (T + C)/4 + A/2.

Saturation (each s_i must lie in [W_min^2, W_max^2]) is resolved in priority order, in the
spirit of PX4's sequential desaturation, but without moving the collective: the collective
thrust comes first (clamped to the rotor range; the cascade already keeps headroom above and
below it), then roll and pitch together, then yaw.

1. The collective part c = T/4 is clamped into [s_min, s_max].
2. The roll/pitch part r = (-B/2, -A/2, B/2, A/2) is scaled by the largest k in [0, 1] that keeps
   c + k r inside the range. Scaling the two torques by one factor keeps the torque *direction*,
   so a large tilt error is still corrected along the right axis, only more slowly.
3. The yaw part y = C/4 (-1, 1, -1, 1) is scaled by the largest k_yaw in [0, 1] that keeps
   c + k r + k_yaw y inside the range: yaw is the first authority given up, as a yaw error never
   flips the vehicle.

The result reports which torques were cut and in which direction, so the rate loop can stop
its integrators (conditional-integration anti-windup).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Roll/pitch and yaw patterns of s (rad^2/s^2) per unit of A, B and C, rotors (1, 2, 3, 4).
_ROLL_PATTERN = np.array([0.0, -0.5, 0.0, 0.5])
_PITCH_PATTERN = np.array([-0.5, 0.0, 0.5, 0.0])
_YAW_PATTERN = np.array([-0.25, 0.25, -0.25, 0.25])


@dataclass(frozen=True)
class MixerParams:
    """Rotor geometry, coefficients and limits.

    thrust_coefficient_n_s2: b, thrust of one rotor per (rad/s)^2, N s^2.
    drag_coefficient_n_m_s2: d, reaction torque of one rotor per (rad/s)^2, N m s^2.
    arm_length_m: l, centre of mass to rotor axis, metres.
    min_rotor_speed_radps, max_rotor_speed_radps: rotor speed range, rad/s (0 <= min < max).
    """

    thrust_coefficient_n_s2: float
    drag_coefficient_n_m_s2: float
    arm_length_m: float
    min_rotor_speed_radps: float
    max_rotor_speed_radps: float

    def __post_init__(self) -> None:
        for name in ("thrust_coefficient_n_s2", "drag_coefficient_n_m_s2", "arm_length_m"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not 0.0 <= self.min_rotor_speed_radps < self.max_rotor_speed_radps:
            raise ValueError(
                "need 0 <= min_rotor_speed_radps < max_rotor_speed_radps, got "
                f"{self.min_rotor_speed_radps}, {self.max_rotor_speed_radps}"
            )

    @property
    def min_thrust_n(self) -> float:
        """Collective thrust with every rotor at its minimum speed, N."""
        return 4.0 * self.thrust_coefficient_n_s2 * self.min_rotor_speed_radps**2

    @property
    def max_thrust_n(self) -> float:
        """Collective thrust with every rotor at its maximum speed, N."""
        return 4.0 * self.thrust_coefficient_n_s2 * self.max_rotor_speed_radps**2


@dataclass(frozen=True)
class MixerOutput:
    """Rotor speed commands and how much of the demand they deliver.

    rotor_speeds_radps: (4,) rotors 1 front, 2 right, 3 rear, 4 left, rad/s.
    roll_pitch_scale, yaw_scale: the factors k, k_yaw in [0, 1] applied to the torques.
    thrust_clamped: the collective demand was outside the rotor range.
    torque_saturation: (3,) per body axis (roll, pitch, yaw): +1 if the delivered torque is below
    a positive demand, -1 if above a negative one, 0 if delivered in full.
    """

    rotor_speeds_radps: np.ndarray
    roll_pitch_scale: float
    yaw_scale: float
    thrust_clamped: bool
    torque_saturation: np.ndarray


def unconstrained_squared_speeds(
    params: MixerParams, u1_n: float, u2_nm: float, u3_nm: float, u4_nm: float
) -> np.ndarray:
    """The exact inverse of eq 11: s_i = W_i^2 (4,), rad^2/s^2, with no limits (may be < 0)."""
    b, d, arm = params.thrust_coefficient_n_s2, params.drag_coefficient_n_m_s2, params.arm_length_m
    collective = 0.25 * u1_n / b
    return (
        collective
        + _ROLL_PATTERN * (u2_nm / (arm * b))
        + _PITCH_PATTERN * (u3_nm / (arm * b))
        + _YAW_PATTERN * (u4_nm / d)
    )


def _largest_fitting_scale(base: np.ndarray, delta: np.ndarray, low: float, high: float) -> float:
    """Largest k in [0, 1] with low <= base + k delta <= high elementwise (base inside)."""
    scale = 1.0
    for start, step in zip(base, delta, strict=True):
        if step > 0.0 and start + step > high:
            scale = min(scale, max(high - start, 0.0) / step)
        elif step < 0.0 and start + step < low:
            scale = min(scale, max(start - low, 0.0) / -step)
    return scale


def mix(params: MixerParams, u1_n: float, u2_nm: float, u3_nm: float, u4_nm: float) -> MixerOutput:
    """Rotor speeds (rad/s) for thrust u1_n (N) and torques u2..u4 (N m), within the limits.

    Inside the limits this is the exact inverse of eq 11; outside, the priority order of the
    module docstring (collective, then roll/pitch scaled together, then yaw) applies.
    """
    b, d, arm = params.thrust_coefficient_n_s2, params.drag_coefficient_n_m_s2, params.arm_length_m
    low, high = params.min_rotor_speed_radps**2, params.max_rotor_speed_radps**2
    demanded = 0.25 * u1_n / b
    collective = min(max(demanded, low), high)
    base = np.full(4, collective)
    roll_pitch = _ROLL_PATTERN * (u2_nm / (arm * b)) + _PITCH_PATTERN * (u3_nm / (arm * b))
    k_rp = _largest_fitting_scale(base, roll_pitch, low, high)
    base = base + k_rp * roll_pitch
    yaw = _YAW_PATTERN * (u4_nm / d)
    k_yaw = _largest_fitting_scale(base, yaw, low, high)
    squared = np.clip(base + k_yaw * yaw, low, high)  # the clip only removes rounding
    saturation = np.array(
        [
            _cut_sign(u2_nm, k_rp),
            _cut_sign(u3_nm, k_rp),
            _cut_sign(u4_nm, k_yaw),
        ]
    )
    return MixerOutput(
        rotor_speeds_radps=np.sqrt(squared),
        roll_pitch_scale=k_rp,
        yaw_scale=k_yaw,
        thrust_clamped=not math.isclose(demanded, collective, rel_tol=0.0, abs_tol=1e-12),
        torque_saturation=saturation,
    )


def _cut_sign(demand: float, scale: float) -> float:
    """+1 / -1 when a positive / negative demand was cut (scale < 1), else 0."""
    if scale >= 1.0 or demand == 0.0:
        return 0.0
    return 1.0 if demand > 0.0 else -1.0
