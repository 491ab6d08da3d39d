"""The onboard quadrotor cascade: position -> velocity -> attitude -> body rate -> mixer.

Each stage is a P or PID loop with its own gains (agent/control/cascade_gains.py):

1. position (P): v_sp = v_ff + Kp_pos (p_sp - p), clamped to the speed limits;
2. velocity (PID): a_sp = PID(v_sp - v) (world, m/s^2); the thrust vector is
   f = m (a_sp + g e_z). Saturation, collective first: f_z is clamped to the collective range
   [T_min, T_max] (fractions of the rotors' maximum thrust, leaving headroom for torques), then
   the horizontal part is shortened to fit both the tilt limit (|f_h| <= f_z tan(tilt_max)) and
   the thrust limit (|f| <= T_max), keeping its direction;
3. attitude: the body up axis is f / |f|, the yaw is the setpoint's, giving R_d (Z-Y-X); the
   collective U1 = f . z_b is the thrust's projection on the *current* body up axis (a vehicle
   tilted away from the demand does not push sideways at full thrust), clamped to the range;
   the rate setpoint is -Kp_att e_R, e_R = vee(R_d^T R - R^T R_d) / 2 (Lee et al. 2010: defined
   on SO(3), no Euler singularity), clamped;
4. body rate (PID): alpha_sp = PID(w_sp - w), torque = I alpha_sp + w x I w;
5. mixer (agent/control/mixer.py): rotor speeds, roll/pitch scaled together then yaw to fit.

Anti-windup is conditional integration (agent/control/cascade_pid.py): the velocity integrator
stops on an axis the thrust/tilt limit cut in the error's direction, the rate integrator on an
axis the mixer cut; both are also clamped. Saturation is known after the stage runs, so each
integrator sees the previous tick's saturation (one tick late, as in PX4).

Modes, by setpoint type: PositionSetpoint (all stages), VelocitySetpoint (from stage 2),
AttitudeSetpoint (stages 3-5 with a fixed throttle: the paper's first flights).
The input is the *estimated* state: anything with position_m, velocity_mps, attitude_rad
(roll, pitch, yaw) and rates_radps (body p, q, r).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from agent.control.cascade_gains import (
    AttitudeSetpoint,
    CascadeParams,
    PositionGains,
    PositionSetpoint,
    Setpoint,
    VelocitySetpoint,
)
from agent.control.cascade_pid import VectorPID
from agent.control.mixer import MixerOutput, mix
from agent.estimation.quad_rotation import cross, rotation_from_euler, vee

_E_Z = np.array([0.0, 0.0, 1.0])


class StateLike(Protocol):
    """What the cascade reads from a state estimate (or from the true state in tests)."""

    @property
    def position_m(self) -> npt.ArrayLike: ...  # (3,) world ENU, m

    @property
    def velocity_mps(self) -> npt.ArrayLike: ...  # (3,) world ENU, m/s

    @property
    def attitude_rad(self) -> npt.ArrayLike: ...  # (roll, pitch, yaw) Z-Y-X, rad

    @property
    def rates_radps(self) -> npt.ArrayLike: ...  # body (p, q, r), rad/s


@dataclass(frozen=True)
class CascadeOutput:
    """One tick's commands and the setpoints of each stage (for logs and tests).

    rotor_speeds_radps: (4,) rotors 1 front, 2 right, 3 rear, 4 left.
    thrust_n: the collective U1 sent to the mixer. torque_nm: (U2, U3, U4) demanded.
    attitude_setpoint_rad: (roll, pitch, yaw). rate_setpoint_radps: body (p, q, r).
    velocity_setpoint_mps, acceleration_setpoint_mps2: (3,) world, None in attitude mode
    (the acceleration is the limited one, after the tilt and thrust clamps).
    mixer: the mixer's output, with its saturation report.
    """

    rotor_speeds_radps: np.ndarray
    thrust_n: float
    torque_nm: np.ndarray
    attitude_setpoint_rad: tuple[float, float, float]
    rate_setpoint_radps: np.ndarray
    velocity_setpoint_mps: np.ndarray | None
    acceleration_setpoint_mps2: np.ndarray | None
    mixer: MixerOutput


def velocity_from_position(
    gains: PositionGains, position_m: np.ndarray, setpoint: PositionSetpoint
) -> np.ndarray:
    """Stage 1: velocity setpoint (3,) m/s, world, clamped horizontally and vertically."""
    kp = np.array([gains.kp_per_s[0], gains.kp_per_s[0], gains.kp_per_s[1]])
    v = np.asarray(setpoint.velocity_mps, dtype=float) + kp * (
        np.asarray(setpoint.position_m, dtype=float) - position_m
    )
    horizontal = math.hypot(v[0], v[1])
    if horizontal > gains.max_horizontal_speed_mps:
        v[:2] *= gains.max_horizontal_speed_mps / horizontal
    v[2] = min(max(v[2], -gains.max_vertical_speed_mps), gains.max_vertical_speed_mps)
    return v


def thrust_range_n(params: CascadeParams) -> tuple[float, float]:
    """The collective thrust range (T_min, T_max) the cascade allows, N."""
    mixer = params.mixer
    low = max(params.thrust.min_thrust_fraction * mixer.max_thrust_n, mixer.min_thrust_n)
    return low, params.thrust.max_thrust_fraction * mixer.max_thrust_n


def limit_thrust_vector(
    params: CascadeParams, acceleration_mps2: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Stage 2's saturation: the thrust vector f (3,) N for an acceleration demand (world),
    vertical first, then horizontal within the tilt and thrust limits.

    Returns (f, saturation (3,)): per world axis +1 / -1 when a positive / negative
    acceleration demand was cut, else 0.
    """
    thrust_min, thrust_max = thrust_range_n(params)
    force = params.mass_kg * (acceleration_mps2 + params.gravity_mps2 * _E_Z)
    saturation = np.zeros(3)
    vertical = min(max(force[2], thrust_min), thrust_max)
    if vertical != force[2]:
        saturation[2] = 1.0 if force[2] > vertical else -1.0
    horizontal = force[:2]
    horizontal_max = min(
        vertical * math.tan(params.thrust.max_tilt_rad),
        math.sqrt(max(thrust_max**2 - vertical**2, 0.0)),
    )
    norm = float(np.hypot(*horizontal))
    if norm > horizontal_max:
        saturation[:2] = np.sign(horizontal)
        horizontal = horizontal * (horizontal_max / norm)
    return np.array([horizontal[0], horizontal[1], vertical]), saturation


def attitude_from_thrust(force_n: np.ndarray, yaw_rad: float) -> tuple[float, float, float]:
    """Z-Y-X (roll, pitch, yaw) whose body up axis is along force_n (3,), with the given yaw.

    From eq 12's thrust direction: in the yaw-rotated frame the unit axis z has
    (c_psi z_x + s_psi z_y, -s_psi z_x + c_psi z_y, z_z) = (s_theta c_phi, -s_phi, c_theta c_phi).
    """
    z = force_n / np.linalg.norm(force_n)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    forward = c * z[0] + s * z[1]
    lateral = -s * z[0] + c * z[1]
    pitch = math.atan2(forward, float(z[2]))
    roll = math.atan2(-lateral, math.hypot(forward, float(z[2])))
    return roll, pitch, yaw_rad


class QuadCascade:
    """The full cascade; one update per control tick."""

    def __init__(self, params: CascadeParams) -> None:
        self._params = params
        v, r = params.velocity, params.rate
        self._velocity_pid = VectorPID(
            kp=np.array([v.kp_per_s[0], v.kp_per_s[0], v.kp_per_s[1]]),
            ki=np.array([v.ki_per_s2[0], v.ki_per_s2[0], v.ki_per_s2[1]]),
            kd=np.array([v.kd[0], v.kd[0], v.kd[1]]),
            max_integral=np.array(
                [v.max_integral_mps2[0], v.max_integral_mps2[0], v.max_integral_mps2[1]]
            ),
            derivative_time_constant_s=v.derivative_time_constant_s,
        )
        self._rate_pid = VectorPID(
            kp=np.array(r.kp_per_s),
            ki=np.array(r.ki_per_s2),
            kd=np.array(r.kd),
            max_integral=np.array(r.max_integral_radps2),
            derivative_time_constant_s=r.derivative_time_constant_s,
        )
        self._inertia = np.array(params.inertia_kg_m2, dtype=float)
        self._attitude_kp = np.array(params.attitude.kp_per_s, dtype=float)
        self._max_rate_radps = np.array(params.attitude.max_rate_radps, dtype=float)
        self._velocity_saturation = np.zeros(3)
        self._torque_saturation = np.zeros(3)

    @property
    def params(self) -> CascadeParams:
        return self._params

    @property
    def velocity_integral_mps2(self) -> np.ndarray:
        """The velocity loop's integral contribution (3,), m/s^2 (world)."""
        return self._velocity_pid.integral_term

    @property
    def rate_integral_radps2(self) -> np.ndarray:
        """The rate loop's integral contribution (3,), rad/s^2 (body)."""
        return self._rate_pid.integral_term

    def reset(self) -> None:
        """Clear every integrator (e.g. on the ground before take-off)."""
        self._velocity_pid.reset()
        self._rate_pid.reset()
        self._velocity_saturation = np.zeros(3)
        self._torque_saturation = np.zeros(3)

    def update(self, state: StateLike, setpoint: Setpoint, dt_s: float) -> CascadeOutput:
        """Rotor speed commands for this tick from the estimated state and the setpoint."""
        attitude = np.asarray(state.attitude_rad, dtype=float)
        rotation = rotation_from_euler(*attitude)
        velocity_sp: np.ndarray | None = None
        acceleration: np.ndarray | None = None
        if isinstance(setpoint, AttitudeSetpoint):
            roll, pitch, yaw = (float(a) for a in setpoint.attitude_rad)
            attitude_sp = (roll, pitch, yaw)
            thrust_demand_n = setpoint.thrust_n
        else:
            velocity_sp, acceleration, force = self._translation(state, setpoint, dt_s)
            attitude_sp = attitude_from_thrust(force, setpoint.yaw_rad)
            thrust_demand_n = float(force @ rotation[:, 2])
        # The same collective range in every mode: the headroom is kept for the torques.
        thrust_min, thrust_max = thrust_range_n(self._params)
        thrust_n = min(max(thrust_demand_n, thrust_min), thrust_max)
        roll_sp, pitch_sp, yaw_sp = attitude_sp
        rate_sp = self._rate_setpoint(rotation, rotation_from_euler(roll_sp, pitch_sp, yaw_sp))
        torque = self._torque(np.asarray(state.rates_radps, dtype=float), rate_sp, dt_s)
        mixed = mix(self._params.mixer, thrust_n, *torque)
        self._torque_saturation = mixed.torque_saturation
        return CascadeOutput(
            rotor_speeds_radps=mixed.rotor_speeds_radps,
            thrust_n=thrust_n,
            torque_nm=torque,
            attitude_setpoint_rad=(roll_sp, pitch_sp, yaw_sp),
            rate_setpoint_radps=rate_sp,
            velocity_setpoint_mps=velocity_sp,
            acceleration_setpoint_mps2=acceleration,
            mixer=mixed,
        )

    def _translation(
        self, state: StateLike, setpoint: PositionSetpoint | VelocitySetpoint, dt_s: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stages 1-2: (velocity setpoint, limited acceleration, thrust vector f)."""
        p = self._params
        velocity = np.asarray(state.velocity_mps, dtype=float)
        if isinstance(setpoint, PositionSetpoint):
            position = np.asarray(state.position_m, dtype=float)
            velocity_sp = velocity_from_position(p.position, position, setpoint)
        else:
            velocity_sp = np.asarray(setpoint.velocity_mps, dtype=float)
        demand = self._velocity_pid.update(
            velocity_sp - velocity, velocity, dt_s, self._velocity_saturation
        )
        force, self._velocity_saturation = limit_thrust_vector(p, demand)
        acceleration = force / p.mass_kg - p.gravity_mps2 * _E_Z
        return velocity_sp, acceleration, force

    def _rate_setpoint(self, rotation: np.ndarray, rotation_sp: np.ndarray) -> np.ndarray:
        """Stage 3: body rate setpoint (3,) rad/s from the rotation error."""
        error = 0.5 * vee(rotation_sp.T @ rotation - rotation.T @ rotation_sp)
        limit = self._max_rate_radps
        return np.minimum(np.maximum(-self._attitude_kp * error, -limit), limit)

    def _torque(self, rates_radps: np.ndarray, rate_sp: np.ndarray, dt_s: float) -> np.ndarray:
        """Stage 4: body torque (U2, U3, U4) N m from the rate error."""
        alpha = self._rate_pid.update(
            rate_sp - rates_radps, rates_radps, dt_s, self._torque_saturation
        )
        gyroscopic = cross(rates_radps, self._inertia * rates_radps)  # w x I w
        return np.asarray(self._inertia * alpha + gyroscopic)
