"""How much of its modelled thrust each rotor gives: the rotor-effectiveness estimate behind a
quadrotor's rotor faults (a broken propeller, a dead motor).

The agent knows what it commanded, so it knows the rotor speeds W_i(t) the model predicts
(each follows its clipped command through the first-order motor lag tau). The IMU measures
what the rotors did: the accelerometer's z reads the collective thrust over the mass, the
gyro's change the torques. With effectiveness eta_i (thrust b eta_i W_i^2 and drag torque
d eta_i W_i^2, the sim's rotor_thrust_scale) and S_i = integral of W_i^2 over a window:

    integral f_z dt          = (b / m)    sum_i eta_i S_i
    Ixx delta p + C_x        = l b       (eta_4 S_4 - eta_2 S_2)
    Iyy delta q + C_y        = l b       (eta_3 S_3 - eta_1 S_1)
    Izz delta r + C_z        = d   (-eta_1 S_1 + eta_2 S_2 - eta_3 S_3 + eta_4 S_4)

where C = integral of (w x I w - J_R Omega (q, -p, 0)) dt (the gyroscopic terms, from the
measured rates). Four equations, four unknowns: the mixing matrix of eq. 11 is invertible, so
eta could come from one 4x4 solve per window, but the yaw row is ~20 times noisier than the
roll and pitch rows over 8 ms (a rotor's drag torque is small), and a noisy gyro then shows as
dead rotors: so one rotor at a time is fitted (single-fault isolation, `_solve`). A rotor
commanded (almost) nothing has no observable effectiveness (NaN). Why windows of 8 ms (two
250 Hz samples): a dead rotor at hover pitches the vehicle at 48 rad/s^2, and the two-rotor
descent must take over within ~30 ms of the fault or the vehicle flips
(tests/agent/test_two_rotor.py); over 8 ms the dead rotor's torque still changes the gyro by
0.38 rad/s, far above its noise (2e-3 rad/s on a difference).

Biases: the accelerometer and gyro biases the estimator learned are taken out first (a
0.05 m/s^2 accelerometer bias is 2 % of one rotor's share of the thrust).
Pure: samples carry their own stamps; no clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agent.estimation.quad_rotation import cross
from messages.scenario import QuadrotorSpec
from messages.sim import ImuSample

NS = 1_000_000_000
# Per rotor (1 front, 2 right, 3 rear, 4 left): its sign in the roll, pitch and yaw torques.
_ROLL_SIGN = np.array([0.0, -1.0, 0.0, 1.0])
_PITCH_SIGN = np.array([-1.0, 0.0, 1.0, 0.0])
_YAW_SIGN = np.array([-1.0, 1.0, -1.0, 1.0])


@dataclass(frozen=True)
class RotorEstimate:
    """eta: (4,) effectiveness per rotor (1 = as modelled, 0 = no thrust; NaN unobservable),
    from the window that ended at end_s (s)."""

    eta: np.ndarray
    end_s: float


class RotorEffectiveness:
    """Windowed least-squares of the four rotors' effectiveness (module docstring)."""

    def __init__(
        self, quad: QuadrotorSpec, window_s: float = 0.008, min_speed_fraction: float = 0.3
    ) -> None:
        self.quad, self.window_s = quad, window_s
        self.min_speed_radps = min_speed_fraction * math.sqrt(
            quad.mass_kg * quad.gravity_mps2 / (4 * quad.thrust_coefficient_ns2)
        )
        self.inertia = np.array([quad.ixx_kgm2, quad.iyy_kgm2, quad.izz_kgm2])
        self.speeds_radps = np.zeros(4)
        self._last: ImuSample | None = None
        # 1 / each row's noise per window: the accelerometer's 0.06 m/s^2 and the gyro's
        # 1.4e-3 rad/s (2e-3 on a difference) per 250 Hz sample (sim/vehicles/quad_sensors.py
        # defaults), times the inertia for the torque rows (N m s)
        self._row_weights = 1.0 / np.array(
            [0.06 * window_s, 2e-3 * quad.ixx_kgm2, 2e-3 * quad.iyy_kgm2, 2e-3 * quad.izz_kgm2]
        )
        self._clear()

    def _clear(self) -> None:
        self._s = np.zeros(4)  # integral of W_i^2 dt
        self._fz = 0.0  # integral of the specific force's z dt
        self._coupling = np.zeros(3)
        self._duration_s = 0.0
        self._gyro_start: np.ndarray | None = None

    def reset(self, speeds_radps: np.ndarray | None = None) -> None:
        """Start over (on the ground, or after the rotors were set to speeds_radps)."""
        self.speeds_radps = np.zeros(4) if speeds_radps is None else np.asarray(speeds_radps)
        self._last = None
        self._clear()

    def update(
        self,
        samples: tuple[ImuSample, ...],
        command_radps: np.ndarray,
        gyro_bias_radps: np.ndarray,
        accel_bias_body_mps2: np.ndarray,
    ) -> RotorEstimate | None:
        """Fold in one tick's IMU samples, taken while command_radps (4,) was applied; the
        estimate of the window that closed in it, if one did."""
        q = self.quad
        command = np.clip(command_radps, q.min_rotor_speed_radps, q.max_rotor_speed_radps)
        result: RotorEstimate | None = None
        for sample in samples:
            gyro = np.asarray(sample.gyro_radps) - gyro_bias_radps
            if self._last is None or sample.stamp_ns <= self._last.stamp_ns:
                self._last, self._gyro_start = sample, gyro
                continue
            h_s = (sample.stamp_ns - self._last.stamp_ns) / NS
            start = self.speeds_radps
            decay = math.exp(-h_s / q.motor_time_constant_s)
            self.speeds_radps = command + (start - command) * decay
            middle = command + (start - command) * math.exp(-0.5 * h_s / q.motor_time_constant_s)
            self._s += (start**2 + 4 * middle**2 + self.speeds_radps**2) / 6 * h_s  # Simpson
            accel = np.asarray(sample.accel_mps2) - accel_bias_body_mps2
            self._fz += accel[2] * h_s
            omega_r = float(-middle[0] + middle[1] - middle[2] + middle[3])
            rates = 0.5 * (gyro + np.asarray(self._last.gyro_radps) - gyro_bias_radps)
            gyroscopic = cross(rates, self.inertia * rates) - q.rotor_inertia_kgm2 * omega_r * (
                np.array([rates[1], -rates[0], 0.0])
            )
            self._coupling += gyroscopic * h_s
            self._duration_s += h_s
            self._last = sample
            if self._duration_s >= self.window_s:
                assert self._gyro_start is not None
                result = RotorEstimate(self._solve(gyro), sample.stamp_ns / NS)
                self._clear()
                self._gyro_start = gyro
        return result

    def _solve(self, gyro_end: np.ndarray) -> np.ndarray:
        """Single-fault isolation: the residual of the four rows (measured minus what the
        rotors as modelled give) is fitted by one rotor's loss at a time, each row weighted by
        its signal-to-noise; the rotor whose loss explains the most of the residual gets
        eta = 1 + its fitted change, the others 1. A noisy sensor spreads its residual over
        every column and explains little with any one."""
        q, s = self.quad, self._s
        assert self._gyro_start is not None
        b, d, arm = q.thrust_coefficient_ns2, q.drag_coefficient_nms2, q.arm_length_m
        columns = np.vstack(
            [
                np.full(4, b / q.mass_kg) * s,
                _ROLL_SIGN * (arm * b) * s,
                _PITCH_SIGN * (arm * b) * s,
                _YAW_SIGN * d * s,
            ]
        )
        torques = self.inertia * (gyro_end - self._gyro_start) + self._coupling
        measured = np.concatenate([[self._fz], torques])
        residual = measured - columns.sum(axis=1)
        observable = s > self.min_speed_radps**2 * self._duration_s
        eta = np.ones(4)
        if not observable.any():
            return np.full(4, np.nan)
        weighted_columns = columns * self._row_weights[:, None]
        weighted_residual = residual * self._row_weights
        norms = np.einsum("ij,ij->j", weighted_columns, weighted_columns)
        norms = np.where(observable & (norms > 0.0), norms, np.inf)
        changes = weighted_columns.T @ weighted_residual / norms
        explained = changes**2 * np.where(np.isfinite(norms), norms, 0.0)
        worst = int(np.argmax(explained))
        eta[worst] = 1.0 + changes[worst]
        eta[~observable] = np.nan
        return eta
