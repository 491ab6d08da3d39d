"""Quadrotor: the simulator's model of a zenswarm flying unit (paper section IV.A, eq 9-12).

Frames (fixed for the whole project):

- World frame ENU: x east, y north, z up, metres; the same x/y as the 2D map. Gravity is -z.
- Body frame front / left / up (the paper's B-frame): x_b to the front rotor, y_b to the left
  rotor, z_b along the rotor axes, up when level.
- Attitude: roll phi about x_b, pitch theta about y_b, yaw psi about z (ZYX Euler angles);
  R = Rz(psi) Ry(theta) Rx(phi) maps body to world. Yaw 0 faces east, counter-clockwise positive.
- Rotors ("+" configuration): 1 front (+x_b), 2 right (-y_b), 3 rear (-x_b), 4 left (+y_b), each
  at the arm length l from the centre. Rotors 1 and 3 spin counter-clockwise seen from above
  (angular velocity +z_b), 2 and 4 clockwise; each pushes air down and the body feels the
  reaction of its drag torque, opposite to its spin (hence the signs of U4).

Inputs, eq 11, with the printed misprints decided as follows (tests hold each sign)::

    U1 = b (W1^2 + W2^2 + W3^2 + W4^2)          total thrust, N
    U2 = l b (W4^2 - W2^2)                      roll torque, N m: more left thrust lifts the left
    U3 = l b (W3^2 - W1^2)                      pitch torque, N m: printed "l b - (W1^2 + W3^2)"
                                                is a sign misprint; positive pitch = nose down
    U4 = d (-W1^2 + W2^2 - W3^2 + W4^2)          yaw torque, N m
    Omega = -W1 + W2 - W3 + W4                  residual rotor speed, rad/s

Equations of motion, eq 12, with U2 / Ixx and U3 / Iyy (the printed extra factor l counts the
arm twice: U2 and U3 are already torques)::

    phi''   = theta' psi' (Iyy - Izz) / Ixx + J_R Omega theta' / Ixx + U2 / Ixx
    theta'' = phi' psi' (Izz - Ixx) / Iyy   - J_R Omega phi' / Iyy   + U3 / Iyy
    psi''   = phi' theta' (Ixx - Iyy) / Izz                          + U4 / Izz
    x''     = (s_psi s_phi + c_psi s_theta c_phi) U1 / m  + F_drag,x / m
    y''     = (-c_psi s_phi + s_psi s_theta c_phi) U1 / m + F_drag,y / m
    z''     = -g + c_theta c_phi U1 / m                   + F_drag,z / m

Gyroscopic sign: the rotors' angular momentum is h = J_R (W1 - W2 + W3 - W4) z_b = -J_R Omega
z_b with the spin directions above, and Euler's equation I w' + w x (I w + h) = tau gives the
torque -w x h = J_R Omega (q, -p, 0). The printed signs (-theta' Omega J_R / Ixx,
+phi' Omega J_R / Iyy) belong to the opposite spin directions, inconsistent with U4; we keep the
printed Omega and take the sign that conserves angular momentum (a test checks that).

Small-angle form: eq 12 (Bouabdallah's model) uses the Euler-angle rates (phi', theta', psi') as
if they were the body rates (p, q, r). The true relation is p = phi' - psi' s_theta,
q = theta' c_phi + psi' s_phi c_theta, r = -theta' s_phi + psi' c_phi c_theta: the two agree to
first order in the angles, and exactly for motion about one axis from level. At large angles
the rotational dynamics are those of a slightly different body (an error of order
angle x rate in the rates, e.g. a 20 degree bank while pitching feeds ~34 % of the pitch rate
into yaw); the model is meant for the near-hover flight of the paper, not for aerobatics, and
it is singular for no angle (eq 12 has no 1 / cos theta). `body_rates_radps` gives the
kinematically exact body rates of the attitude trajectory (what a gyro measures).

Additions to the paper: a first-order motor lag (each rotor speed follows its clipped command
with time constant tau), per-rotor thrust scale (a rotor losing thrust; its drag torque scales
with it, as for a damaged propeller), a linear aerodynamic drag F_drag = -c (v - v_wind) on the
air-relative velocity (c = 0: off), and flat ground at z = 0.

Integration: fixed-step RK4 over sub-steps of at most 2 ms (and at most tau / 5) inside the
step. Why: the fastest mode is the motor lag (tau = 30 ms by default, h / tau = 0.07, where
RK4's per-step relative error (h / tau)^5 / 120 ~ 1e-8), a sim tick of 50 ms is too coarse
for a closed attitude loop, and the ground crossing is found inside one sub-step (solved for
a constant acceleration over it: exact in free fall).

Ground contact: on the ground the body is held level (roll, pitch, rates and velocity zero, yaw
and x, y kept) while the rotors spin up; it lifts off in the sub-step where U1 exceeds m g.
Crossing z = 0 downwards is a touchdown at the interpolated vertical speed: at or below
touchdown_speed_mps it is gentle, above it the step result reports a crash. The body then sits
on the ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from messages.geometry import wrap_angle

# Sub-step bounds for RK4 (see the module docstring for why).
MAX_SUBSTEP_S = 0.002
_SUBSTEPS_PER_TAU = 5
# State vector layout, paper eq 10 order then the rotors.
_PHI, _DPHI, _THETA, _DTHETA, _PSI, _DPSI, _X, _DX, _Y, _DY, _Z, _DZ = range(12)
_ROTORS = slice(12, 16)
STATE_SIZE = 16


@dataclass(frozen=True)
class QuadrotorParams:
    """Physical parameters; defaults are Bouabdallah's OS4 (the ~0.5 kg frame of the paper).

    mass_kg: total mass m, kg, > 0.
    arm_length_m: l, centre to rotor axis, m, > 0.
    ixx_kgm2, iyy_kgm2, izz_kgm2: principal inertias, kg m^2, > 0.
    thrust_coefficient_ns2: b, thrust = b W^2, N s^2 (per rad^2), > 0.
    drag_coefficient_nms2: d, drag torque = d W^2, N m s^2, >= 0.
    rotor_inertia_kgm2: J_R, rotor (and motor) inertia about its axis, kg m^2, >= 0.
    min_rotor_speed_radps, max_rotor_speed_radps: command limits, rad/s, 0 <= min < max.
    motor_time_constant_s: tau of the first-order rotor lag, s, > 0.
    touchdown_speed_mps: highest gentle vertical landing speed, m/s, > 0.
    body_radius_m: radius of the rotor disc span (contacts, inflation), m, > arm_length_m.
    body_height_m: height of the body (legs to top), m, > 0.
    linear_drag_coefficient_nspm: c of F = -c (v - v_wind), N s/m, >= 0 (0 = no drag).
    gravity_mps2: g, m/s^2, > 0.
    """

    mass_kg: float = 0.53
    arm_length_m: float = 0.232
    ixx_kgm2: float = 6.228e-3
    iyy_kgm2: float = 6.228e-3
    izz_kgm2: float = 1.121e-2
    thrust_coefficient_ns2: float = 3.13e-5
    drag_coefficient_nms2: float = 7.5e-7
    rotor_inertia_kgm2: float = 6e-5
    min_rotor_speed_radps: float = 0.0
    # 4 b W_max^2 = 11.3 N: a thrust-to-weight ratio of 2.2 (hover at 204 rad/s).
    max_rotor_speed_radps: float = 300.0
    motor_time_constant_s: float = 0.03
    touchdown_speed_mps: float = 0.5
    body_radius_m: float = 0.35
    body_height_m: float = 0.15
    linear_drag_coefficient_nspm: float = 0.0
    gravity_mps2: float = 9.81

    def __post_init__(self) -> None:
        positive = (
            "mass_kg",
            "arm_length_m",
            "ixx_kgm2",
            "iyy_kgm2",
            "izz_kgm2",
            "thrust_coefficient_ns2",
            "motor_time_constant_s",
            "touchdown_speed_mps",
            "body_height_m",
            "gravity_mps2",
        )
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ValueError(f"QuadrotorParams.{name} must be > 0, got {getattr(self, name)}")
        for name in ("drag_coefficient_nms2", "rotor_inertia_kgm2", "linear_drag_coefficient_nspm"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"QuadrotorParams.{name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.min_rotor_speed_radps < self.max_rotor_speed_radps:
            raise ValueError("QuadrotorParams: need 0 <= min_rotor_speed_radps < max_rotor_speed")
        if not self.body_radius_m > self.arm_length_m:
            raise ValueError("QuadrotorParams.body_radius_m must exceed arm_length_m")

    def hover_rotor_speed_radps(self) -> float:
        """W_h = sqrt(m g / (4 b)), rad/s: the rotor speed whose thrust balances the weight."""
        return math.sqrt(self.mass_kg * self.gravity_mps2 / (4.0 * self.thrust_coefficient_ns2))


Vec3 = tuple[float, float, float]
Vec4 = tuple[float, float, float, float]


@dataclass(frozen=True)
class QuadrotorState:
    """Truth state of one quadrotor.

    position_m: (x, y, z) world ENU, m. velocity_mps: its time derivative, m/s.
    attitude_rad: (roll, pitch, yaw), ZYX Euler angles, rad; yaw wrapped to [-pi, pi).
    rates_radps: (roll', pitch', yaw') Euler-angle rates as in eq 12, rad/s.
    rotor_speeds_radps: (W1, W2, W3, W4), front, right, rear, left, rad/s.
    on_ground: resting on the ground plane z = 0.
    """

    position_m: Vec3 = (0.0, 0.0, 0.0)
    velocity_mps: Vec3 = (0.0, 0.0, 0.0)
    attitude_rad: Vec3 = (0.0, 0.0, 0.0)
    rates_radps: Vec3 = (0.0, 0.0, 0.0)
    rotor_speeds_radps: Vec4 = (0.0, 0.0, 0.0, 0.0)
    on_ground: bool = False

    def as_vector(self) -> np.ndarray:
        """The 16-vector [phi, phi', theta, theta', psi, psi', x, x', y, y', z, z', W1..W4]."""
        x = np.empty(STATE_SIZE)
        x[[_PHI, _THETA, _PSI]] = self.attitude_rad
        x[[_DPHI, _DTHETA, _DPSI]] = self.rates_radps
        x[[_X, _Y, _Z]] = self.position_m
        x[[_DX, _DY, _DZ]] = self.velocity_mps
        x[_ROTORS] = self.rotor_speeds_radps
        return x

    @staticmethod
    def from_vector(x: np.ndarray, on_ground: bool = False) -> QuadrotorState:
        """Inverse of `as_vector` (eq 10 order, then the four rotor speeds)."""
        v = [float(e) for e in np.asarray(x, dtype=float).reshape(STATE_SIZE)]
        return QuadrotorState(
            position_m=(v[_X], v[_Y], v[_Z]),
            velocity_mps=(v[_DX], v[_DY], v[_DZ]),
            attitude_rad=(v[_PHI], v[_THETA], v[_PSI]),
            rates_radps=(v[_DPHI], v[_DTHETA], v[_DPSI]),
            rotor_speeds_radps=(v[12], v[13], v[14], v[15]),
            on_ground=on_ground,
        )


@dataclass(frozen=True)
class StepResult:
    """Outcome of `step`.

    state: the state at the end of the step.
    crashed: a touchdown faster than touchdown_speed_mps happened during the step.
    touchdown_speed_mps: downward speed at the (first) touchdown in the step, m/s; None if none.
    lifted_off: the vehicle left the ground during the step.
    specific_force_body_mps2: (non-gravitational force) / m in the body frame at the end of
        the step, m/s^2: what an ideal accelerometer reads; (0, 0, +g) when resting level.
    body_rates_radps: (p, q, r) body angular rates at the end of the step, rad/s (a gyro).
    rotor_power_w: aerodynamic shaft power sum_i d s_i W_i^3 at the end of the step, W.
    substeps: RK4 sub-steps the step used.
    """

    state: QuadrotorState
    crashed: bool
    touchdown_speed_mps: float | None
    lifted_off: bool
    specific_force_body_mps2: Vec3
    body_rates_radps: Vec3
    rotor_power_w: float
    substeps: int = field(default=1)


def rotation_body_to_world(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll): body (front/left/up) vectors to world ENU."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def body_rates_radps(attitude_rad: Vec3, euler_rates_radps: Vec3) -> Vec3:
    """(p, q, r), rad/s: body angular rates of an attitude moving at the given Euler rates."""
    roll, pitch, _ = attitude_rad
    droll, dpitch, dyaw = euler_rates_radps
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    return (
        droll - dyaw * sp,
        dpitch * cr + dyaw * sr * cp,
        -dpitch * sr + dyaw * cr * cp,
    )


def rotor_wrench(
    params: QuadrotorParams, rotor_speeds_radps: np.ndarray, thrust_scale: np.ndarray
) -> tuple[float, float, float, float]:
    """(U1 N, U2 N m, U3 N m, U4 N m) of eq 11 from rotor speeds, each rotor scaled."""
    w2 = thrust_scale * rotor_speeds_radps * rotor_speeds_radps
    b, d = params.thrust_coefficient_ns2, params.drag_coefficient_nms2
    lb = params.arm_length_m * b
    return (
        b * float(w2[0] + w2[1] + w2[2] + w2[3]),
        lb * float(w2[3] - w2[1]),
        lb * float(w2[2] - w2[0]),
        d * float(-w2[0] + w2[1] - w2[2] + w2[3]),
    )


def rotor_speeds_for(
    params: QuadrotorParams, u1_n: float, u2_nm: float, u3_nm: float, u4_nm: float
) -> np.ndarray:
    """Rotor speeds (4,), rad/s, producing (U1, U2, U3, U4): the exact inverse of eq 11.

    With A = U1/b, B = U2/(l b), C = U3/(l b), D = U4/d the squared speeds are
    W1^2 = (A - D)/4 - C/2, W3^2 = (A - D)/4 + C/2, W2^2 = (A + D)/4 - B/2, W4^2 = (A + D)/4 + B/2.
    Unclipped: a wrench that needs a negative W_i^2 gives -sqrt(|W_i^2|) (unreachable; the
    caller clips). Needs d > 0.
    """
    if params.drag_coefficient_nms2 <= 0.0:
        raise ValueError("rotor_speeds_for needs drag_coefficient_nms2 > 0 (yaw is uncontrollable)")
    a = u1_n / params.thrust_coefficient_ns2
    lb = params.arm_length_m * params.thrust_coefficient_ns2
    b_, c_ = u2_nm / lb, u3_nm / lb
    d_ = u4_nm / params.drag_coefficient_nms2
    squares = np.array(
        [(a - d_) / 4 - c_ / 2, (a + d_) / 4 - b_ / 2, (a - d_) / 4 + c_ / 2, (a + d_) / 4 + b_ / 2]
    )
    return np.sign(squares) * np.sqrt(np.abs(squares))


def rotor_power_w(
    params: QuadrotorParams, rotor_speeds_radps: np.ndarray, thrust_scale: np.ndarray
) -> float:
    """Aerodynamic shaft power sum_i (d s_i W_i^2) |W_i|, W: drag torque times rotor speed."""
    w = np.asarray(rotor_speeds_radps, dtype=float)
    return float(np.sum(params.drag_coefficient_nms2 * thrust_scale * w * w * np.abs(w)))


def derivative(
    x: np.ndarray,
    params: QuadrotorParams,
    command_radps: np.ndarray,
    wind_mps: np.ndarray,
    thrust_scale: np.ndarray,
) -> np.ndarray:
    """dX/dt of eq 12 plus the motor lag, for the 16-vector of `QuadrotorState.as_vector`.

    In scalars (floats, not 3-vectors): RK4 calls this four times a sub-step for every
    quadrotor, and numpy's per-call cost on 3-vectors was most of the sim's time."""
    p = params
    phi, dphi, theta, dtheta, psi, dpsi, _, vx, _, vy, _, vz, w1, w2, w3, w4 = x.tolist()
    s1, s2, s3, s4 = thrust_scale.tolist()
    q1, q2, q3, q4 = s1 * w1 * w1, s2 * w2 * w2, s3 * w3 * w3, s4 * w4 * w4
    b, lb = p.thrust_coefficient_ns2, p.arm_length_m * p.thrust_coefficient_ns2
    u1, u2, u3 = b * (q1 + q2 + q3 + q4), lb * (q4 - q2), lb * (q3 - q1)
    u4 = p.drag_coefficient_nms2 * (-q1 + q2 - q3 + q4)
    omega_r = -w1 + w2 - w3 + w4
    jr = p.rotor_inertia_kgm2
    # the body z axis in the world: the third column of R = Rz(psi) Ry(theta) Rx(phi)
    cr, sr, cp, sp = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    cy, sy = math.cos(psi), math.sin(psi)
    zx, zy, zz = cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr
    thrust = u1 / p.mass_kg
    drag = p.linear_drag_coefficient_nspm / p.mass_kg
    wx, wy, wz = wind_mps.tolist()
    c1, c2, c3, c4 = command_radps.tolist()
    tau = p.motor_time_constant_s
    return np.array(
        (
            dphi,
            (dtheta * dpsi * (p.iyy_kgm2 - p.izz_kgm2) + jr * omega_r * dtheta + u2) / p.ixx_kgm2,
            dtheta,
            (dphi * dpsi * (p.izz_kgm2 - p.ixx_kgm2) - jr * omega_r * dphi + u3) / p.iyy_kgm2,
            dpsi,
            (dphi * dtheta * (p.ixx_kgm2 - p.iyy_kgm2) + u4) / p.izz_kgm2,
            vx,
            zx * thrust - drag * (vx - wx),
            vy,
            zy * thrust - drag * (vy - wy),
            vz,
            zz * thrust - drag * (vz - wz) - p.gravity_mps2,
            (c1 - w1) / tau,
            (c2 - w2) / tau,
            (c3 - w3) / tau,
            (c4 - w4) / tau,
        )
    )


def rk4_step(
    x: np.ndarray,
    h_s: float,
    params: QuadrotorParams,
    command_radps: np.ndarray,
    wind_mps: np.ndarray,
    thrust_scale: np.ndarray,
) -> np.ndarray:
    """One classical RK4 step of length h_s (inputs held constant over the step)."""
    args = (params, command_radps, wind_mps, thrust_scale)
    k1 = derivative(x, *args)
    k2 = derivative(x + 0.5 * h_s * k1, *args)
    k3 = derivative(x + 0.5 * h_s * k2, *args)
    k4 = derivative(x + h_s * k3, *args)
    return x + (h_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def default_substeps(params: QuadrotorParams, dt_s: float) -> int:
    """Sub-steps so that h <= MAX_SUBSTEP_S and h <= tau / 5 (see the module docstring)."""
    h_max = min(MAX_SUBSTEP_S, params.motor_time_constant_s / _SUBSTEPS_PER_TAU)
    return max(1, math.ceil(dt_s / h_max - 1e-9))


def _grounded(x: np.ndarray) -> np.ndarray:
    """The state held by the ground: z, velocity, roll, pitch and all rates zero."""
    g = x.copy()
    g[[_Z, _DX, _DY, _DZ, _PHI, _THETA, _DPHI, _DTHETA, _DPSI]] = 0.0
    return g


def _lag_rotors_exactly(x: np.ndarray, command_radps: np.ndarray, h_s: float, tau_s: float) -> None:
    """On the ground only the rotors move: W <- W_c + (W - W_c) exp(-h / tau), in place."""
    x[_ROTORS] = command_radps + (x[_ROTORS] - command_radps) * math.exp(-h_s / tau_s)


def _crossing_fraction(z0_m: float, vz0_mps: float, vz1_mps: float, h_s: float) -> float:
    """Fraction of a sub-step at which z reaches 0, for the constant vertical acceleration
    (vz1 - vz0) / h: the first root of z0 + vz0 t + a t^2 / 2 (exact in free fall)."""
    if z0_m <= 0.0:
        return 0.0
    accel = (vz1_mps - vz0_mps) / h_s
    disc = vz0_mps * vz0_mps - 2.0 * accel * z0_m
    denominator = -vz0_mps + math.sqrt(max(disc, 0.0))
    if disc < 0.0 or denominator <= 0.0:
        return 1.0
    return min(1.0, 2.0 * z0_m / denominator / h_s)


def specific_force_body_mps2(
    x: np.ndarray,
    params: QuadrotorParams,
    on_ground: bool,
    wind_mps: np.ndarray,
    thrust_scale: np.ndarray,
) -> Vec3:
    """(non-gravitational force) / m in the body frame, m/s^2, for the 16-vector x.

    In flight: thrust (0, 0, U1 / m) plus the drag rotated into the body frame. At rest on the
    ground the ground carries what the thrust does not, so the sum is R^T (0, 0, g).
    """
    rotation = rotation_body_to_world(x[_PHI], x[_THETA], x[_PSI])
    if on_ground:
        f = rotation.T @ np.array([0.0, 0.0, params.gravity_mps2])
    else:
        u1 = rotor_wrench(params, x[_ROTORS], thrust_scale)[0]
        drag_world = -params.linear_drag_coefficient_nspm * (x[[_DX, _DY, _DZ]] - wind_mps)
        f = np.array([0.0, 0.0, u1 / params.mass_kg]) + rotation.T @ drag_world / params.mass_kg
    return (float(f[0]), float(f[1]), float(f[2]))


def step(
    state: QuadrotorState,
    params: QuadrotorParams,
    rotor_command_radps: np.ndarray | tuple[float, ...],
    dt_s: float,
    substeps: int | None = None,
    wind_mps: tuple[float, float, float] = (0.0, 0.0, 0.0),
    rotor_thrust_scale: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0),
) -> StepResult:
    """Advance by dt_s with the rotor command held constant (zero-order hold).

    rotor_command_radps: commanded W1..W4, rad/s, clipped to [min, max] rotor speed.
    substeps: RK4 sub-steps; None picks `default_substeps` (h <= 2 ms and <= tau / 5).
    wind_mps: steady wind, world ENU, m/s (acts through linear_drag_coefficient_nspm).
    rotor_thrust_scale: per-rotor factor in [0, 1] on thrust and drag torque (0 = dead rotor).
    """
    if not dt_s > 0.0:
        raise ValueError(f"dt_s must be > 0, got {dt_s}")
    scale = np.asarray(rotor_thrust_scale, dtype=float).reshape(4)
    if np.any(scale < 0.0) or np.any(scale > 1.0):
        raise ValueError(f"rotor_thrust_scale must lie in [0, 1], got {rotor_thrust_scale}")
    command = np.clip(
        np.asarray(rotor_command_radps, dtype=float).reshape(4),
        params.min_rotor_speed_radps,
        params.max_rotor_speed_radps,
    )
    wind = np.asarray(wind_mps, dtype=float).reshape(3)
    n = default_substeps(params, dt_s) if substeps is None else int(substeps)
    if n < 1:
        raise ValueError(f"substeps must be >= 1, got {substeps}")
    h = dt_s / n
    x, on_ground = state.as_vector(), state.on_ground
    if on_ground:
        x = _grounded(x)
    touchdown: float | None = None
    lifted = False
    weight_n = params.mass_kg * params.gravity_mps2
    for _ in range(n):
        if on_ground:
            _lag_rotors_exactly(x, command, h, params.motor_time_constant_s)
            if rotor_wrench(params, x[_ROTORS], scale)[0] > weight_n:
                on_ground, lifted = False, True
            continue
        x_next = rk4_step(x, h, params, command, wind, scale)
        if x_next[_Z] < 0.0:
            frac = _crossing_fraction(float(x[_Z]), float(x[_DZ]), float(x_next[_DZ]), h)
            vz = x[_DZ] + frac * (x_next[_DZ] - x[_DZ])
            if touchdown is None:
                touchdown = max(0.0, -float(vz))
            x_next = _grounded(x + frac * (x_next - x))
            _lag_rotors_exactly(x_next, command, (1.0 - frac) * h, params.motor_time_constant_s)
            on_ground = True
        x = x_next
    x[_PSI] = wrap_angle(float(x[_PSI]))
    final = QuadrotorState.from_vector(x, on_ground=on_ground)
    return StepResult(
        state=final,
        crashed=touchdown is not None and touchdown > params.touchdown_speed_mps,
        touchdown_speed_mps=touchdown,
        lifted_off=lifted,
        specific_force_body_mps2=specific_force_body_mps2(x, params, on_ground, wind, scale),
        body_rates_radps=body_rates_radps(final.attitude_rad, final.rates_radps),
        rotor_power_w=rotor_power_w(params, x[_ROTORS], scale),
        substeps=n,
    )
