"""Closed-loop tests of the quadrotor cascade and mixer on the model of sim/vehicles/quadrotor.py:
the paper's attitude-only first flights (section IV.A), the full cascade's 5 cm hover on the
true and on the estimated state, and the saturation order with its anti-windup."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pytest
from scipy import signal
from scipy.linalg import expm, solve_continuous_lyapunov

from agent.control.cascade import QuadCascade, StateLike, attitude_from_thrust, thrust_range_n
from agent.control.cascade_gains import (
    AttitudeSetpoint,
    CascadeParams,
    PositionSetpoint,
    Setpoint,
    VelocitySetpoint,
)
from agent.control.mixer import MixerParams, mix, unconstrained_squared_speeds
from agent.estimation.quad_estimator import QuadEstimator, QuadEstimatorParams
from agent.estimation.quad_position import QuadPositionParams
from sim.vehicles.quad_sensors import (
    BarometerParams,
    ImuBiases,
    ImuParams,
    OverheadCameraParams,
    initial_imu_biases,
    measure_barometer,
    measure_camera,
    measure_imu,
)
from sim.vehicles.quadrotor import (
    QuadrotorParams,
    QuadrotorState,
    StepResult,
    rotation_body_to_world,
    rotor_speeds_for,
    rotor_wrench,
    step,
)

VEHICLE = QuadrotorParams()  # 0.53 kg, arm 0.232 m, hover at 204 rad/s of 300
MIXER = MixerParams(
    thrust_coefficient_n_s2=VEHICLE.thrust_coefficient_ns2,
    drag_coefficient_n_m_s2=VEHICLE.drag_coefficient_nms2,
    arm_length_m=VEHICLE.arm_length_m,
    min_rotor_speed_radps=VEHICLE.min_rotor_speed_radps,
    max_rotor_speed_radps=VEHICLE.max_rotor_speed_radps,
)
PARAMS = CascadeParams(
    mass_kg=VEHICLE.mass_kg,
    inertia_kg_m2=(VEHICLE.ixx_kgm2, VEHICLE.iyy_kgm2, VEHICLE.izz_kgm2),
    mixer=MIXER,
    gravity_mps2=VEHICLE.gravity_mps2,
)
DT_S = 0.005  # 200 Hz control and IMU
HOVER_Z_M = 1.0
HOVER_REQUIREMENT_M = 0.05  # issue 9: hold the hover within 5 cm

# Sensor noise of the simple estimated-state runs (SensorModel; ModelSensors below uses
# sim/vehicles/quad_sensors.py instead):
# per 200 Hz sample for the IMU, per fix for the camera (25 Hz, 40 ms latency) and barometer.
GYRO_STD_RADPS = 0.003
ACCEL_STD_MPS2 = 0.05
CAMERA_STD_M = 0.005
CAMERA_YAW_STD_RAD = 0.01
CAMERA_EVERY = 8  # ticks: 25 Hz
CAMERA_LATENCY_TICKS = 8  # 40 ms
BARO_STD_M = 0.1
BARO_EVERY = 20  # ticks: 10 Hz
# The estimator told the sensors' noise (the rest its defaults).
ESTIMATOR = QuadEstimatorParams(
    position=QuadPositionParams(camera_std_m=CAMERA_STD_M, barometer_std_m=BARO_STD_M)
)


def hover_state(
    position_m: tuple[float, float, float] = (0.0, 0.0, HOVER_Z_M),
    attitude_rad: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> QuadrotorState:
    w = VEHICLE.hover_rotor_speed_radps()
    return QuadrotorState(
        position_m=position_m, attitude_rad=attitude_rad, rotor_speeds_radps=(w, w, w, w)
    )


@dataclass
class SensorModel:
    """A simple IMU, camera and barometer (noise above), with optional constant IMU biases."""

    rng: np.random.Generator
    accel_bias_body_mps2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    gyro_bias_radps: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def imu(self, result: StepResult) -> tuple[np.ndarray, np.ndarray]:
        gyro = np.array(result.body_rates_radps) + self.gyro_bias_radps
        accel = np.array(result.specific_force_body_mps2) + self.accel_bias_body_mps2
        return (
            gyro + self.rng.normal(0.0, GYRO_STD_RADPS, 3),
            accel + self.rng.normal(0.0, ACCEL_STD_MPS2, 3),
        )

    def camera(self, state: QuadrotorState) -> tuple[np.ndarray, float]:
        position = np.array(state.position_m) + self.rng.normal(0.0, CAMERA_STD_M, 3)
        return position, state.attitude_rad[2] + float(self.rng.normal(0.0, CAMERA_YAW_STD_RAD))

    def barometer(self, state: QuadrotorState) -> float:
        return state.position_m[2] + float(self.rng.normal(0.0, BARO_STD_M))


@dataclass
class ModelSensors:
    """The other side's sensor models (sim/vehicles/quad_sensors.py) at their defaults: IMU
    turn-on biases (0.01 rad/s, 0.05 m/s^2 per axis), noise and bias walk at 200 Hz; camera
    2 cm and 0.02 rad; barometer 0.1 m noise on a 0.5 m, 300 s Gauss-Markov drift."""

    rng: np.random.Generator
    imu_params: ImuParams = field(default_factory=lambda: ImuParams(rate_hz=1.0 / DT_S))
    camera_params: OverheadCameraParams = field(default_factory=OverheadCameraParams)
    baro_params: BarometerParams = field(default_factory=BarometerParams)
    biases: ImuBiases | None = None
    drift_m: float = 0.0

    def imu(self, result: StepResult) -> tuple[np.ndarray, np.ndarray]:
        if self.biases is None:
            self.biases = initial_imu_biases(self.imu_params, self.rng)
        reading, self.biases = measure_imu(
            self.biases,
            self.imu_params,
            result.body_rates_radps,
            result.specific_force_body_mps2,
            self.rng,
        )
        return np.array(reading.gyro_radps), np.array(reading.accel_mps2)

    def camera(self, state: QuadrotorState) -> tuple[np.ndarray, float]:
        fix = measure_camera(self.camera_params, state.position_m, state.attitude_rad[2], self.rng)
        return np.array(fix.position_m), fix.yaw_rad

    def barometer(self, state: QuadrotorState) -> float:
        reading, self.drift_m = measure_barometer(
            self.drift_m, self.baro_params, state.position_m[2], BARO_EVERY * DT_S, self.rng
        )
        return reading.altitude_m


# The estimator told quad_sensors' noise: camera 2 cm; the barometer's drift as its noise.
MODEL_SENSORS_ESTIMATOR = QuadEstimatorParams(
    position=QuadPositionParams(camera_std_m=0.02, barometer_std_m=0.5)
)


@dataclass
class Flight:
    """Samples after every tick: true position (N, 3), attitude (N, 3), velocity (N, 3),
    estimated position and attitude (N, 3, NaN on truth runs), estimator, cascade."""

    position_m: np.ndarray
    attitude_rad: np.ndarray
    velocity_mps: np.ndarray
    estimated_position_m: np.ndarray
    estimated_attitude_rad: np.ndarray
    estimator: QuadEstimator | None
    cascade: QuadCascade

    def after(self, t_s: float) -> slice:
        return slice(round(t_s / DT_S), None)


def fly(
    setpoint: Setpoint | Callable[[float], Setpoint],
    duration_s: float,
    start: QuadrotorState,
    sensors: SensorModel | ModelSensors | None = None,
    cascade: QuadCascade | None = None,
    estimator_params: QuadEstimatorParams | None = None,
    align_s: float = 0.0,
) -> Flight:
    """Closed loop for duration_s: the cascade on the true state (sensors None) or on the
    estimate from noisy sensors (camera fixes delivered late, fused at their capture time).
    setpoint: fixed, or a function of the time (s). align_s > 0: first align the estimator
    on align_s seconds of IMU samples of the vehicle resting level on the ground (take-off is
    not part of the run: the flight then starts from `start`)."""
    cascade = QuadCascade(PARAMS) if cascade is None else cascade
    truth, result = start, step(start, VEHICLE, start.rotor_speeds_radps, 1e-6)
    estimator = None
    if sensors is not None:
        estimator = QuadEstimator(
            start.position_m, estimator_params or ESTIMATOR, start.attitude_rad
        )
        if align_s > 0.0:
            resting = step(QuadrotorState(on_ground=True), VEHICLE, np.zeros(4), DT_S)
            samples = [sensors.imu(resting) for _ in range(round(align_s / DT_S))]
            gyro, accel = zip(*samples, strict=True)
            estimator.align_at_rest(np.array(gyro), np.array(accel), start.attitude_rad[2])
    pending: list[tuple[int, float, np.ndarray, float]] = []  # (deliver tick, capture, fix)
    samples: dict[str, list[np.ndarray]] = {"p": [], "a": [], "v": [], "e": [], "ea": []}
    for tick in range(1, round(duration_s / DT_S) + 1):
        state: StateLike = truth
        if sensors is not None and estimator is not None:
            estimator.predict(*sensors.imu(result), DT_S, now_s=tick * DT_S)
            if tick % CAMERA_EVERY == 0:
                position, yaw = sensors.camera(truth)
                pending.append((tick + CAMERA_LATENCY_TICKS, tick * DT_S, position, yaw))
            while pending and pending[0][0] <= tick:
                _, capture_s, position, yaw = pending.pop(0)
                estimator.update_camera(position, capture_s=capture_s, yaw_rad=yaw)
            if tick % BARO_EVERY == 0:
                estimator.update_barometer(sensors.barometer(truth))
            state = estimator.estimate
        target = setpoint(tick * DT_S) if callable(setpoint) else setpoint
        command = cascade.update(state, target, DT_S)
        result = step(truth, VEHICLE, command.rotor_speeds_radps, DT_S)
        truth = result.state
        samples["p"].append(np.array(truth.position_m))
        samples["a"].append(np.array(truth.attitude_rad))
        samples["v"].append(np.array(truth.velocity_mps))
        estimate = None if estimator is None else estimator.estimate
        samples["e"].append(np.full(3, np.nan) if estimate is None else estimate.position_m)
        samples["ea"].append(
            np.full(3, np.nan) if estimate is None else np.array(estimate.attitude_rad)
        )
    return Flight(
        *(np.array(samples[k]) for k in ("p", "a", "v", "e", "ea")),
        estimator=estimator,
        cascade=cascade,
    )


# -- mixer ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(5))
def test_mixer_inverts_the_models_eq_11_inside_the_limits(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(50):
        # Random rotor speeds well inside the range: their wrench must map back to them.
        speeds = rng.uniform(120.0, 280.0, 4)
        wrench = rotor_wrench(VEHICLE, speeds, np.ones(4))
        out = mix(MIXER, *wrench)
        np.testing.assert_allclose(out.rotor_speeds_radps, speeds, rtol=1e-9)
        np.testing.assert_allclose(out.rotor_speeds_radps, rotor_speeds_for(VEHICLE, *wrench))
        assert out.roll_pitch_scale == 1.0 and out.yaw_scale == 1.0
        assert not np.any(out.torque_saturation)


def test_mixer_saturation_keeps_thrust_then_torque_direction_then_gives_up_yaw() -> None:
    hover = VEHICLE.mass_kg * VEHICLE.gravity_mps2
    # A roll + pitch demand 10x what fits about hover, and a yaw demand that would need the
    # rotor the roll/pitch scaling left at its floor (rotor 2) to slow down further.
    roll_nm, pitch_nm, yaw_nm = 2.0, -1.0, -0.05
    out = mix(MIXER, hover, roll_nm, pitch_nm, yaw_nm)
    low, high = MIXER.min_rotor_speed_radps**2, MIXER.max_rotor_speed_radps**2
    squared = out.rotor_speeds_radps**2
    assert np.all(squared >= low - 1e-9) and np.all(squared <= high + 1e-9)
    u1, u2, u3, u4 = rotor_wrench(VEHICLE, out.rotor_speeds_radps, np.ones(4))
    assert u1 == pytest.approx(hover, rel=1e-9)  # the collective is kept
    assert u2 / u3 == pytest.approx(roll_nm / pitch_nm, rel=1e-9)  # the torque direction too
    assert 0.0 < out.roll_pitch_scale < 1.0 and out.yaw_scale == 0.0  # a rotor is at its limit
    assert u4 == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_array_equal(out.torque_saturation, [1.0, -1.0, -1.0])
    assert out.rotor_speeds_radps[1] == pytest.approx(MIXER.min_rotor_speed_radps, abs=1e-6)
    # The exact inverse demands a negative squared speed there: unreachable.
    assert np.min(unconstrained_squared_speeds(MIXER, hover, roll_nm, pitch_nm, yaw_nm)) < 0.0


# -- the paper's first flights: attitude loop only ------------------------------------------------
def _linear_attitude_axis(inertia_kgm2: float, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Linearised closed loop of one tilt axis about hover: states (angle, rate, delivered
    torque, rate integral). Rate setpoint -ka angle (e_R = sin(angle) ~ angle), torque command
    I (kr (w_sp - w) + kir integral), delivered torque lagged by the motors' tau (W^2 follows
    W's first-order lag to first order about hover), angle'' = torque / I (eq 12)."""
    ka = PARAMS.attitude.kp_per_s[axis]
    kr, kir = PARAMS.rate.kp_per_s[axis], PARAMS.rate.ki_per_s2[axis]
    tau = VEHICLE.motor_time_constant_s
    a = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0 / inertia_kgm2, 0.0],
            [
                -inertia_kgm2 * kr * ka / tau,
                -inertia_kgm2 * kr / tau,
                -1.0 / tau,
                inertia_kgm2 * kir / tau,
            ],
            [-ka, -1.0, 0.0, 0.0],
        ]
    )
    return a, np.array([1.0, 0.0, 0.0, 0.0])


def test_attitude_only_hover_is_stable_and_drifts_as_the_linear_loop_predicts() -> None:
    """Paper IV.A: throttle fixed at the hover thrust, level attitude setpoint, no position loop.
    From a 3 degree pitch and 2 degree roll disturbance the attitude settles and stays inside
    the initial disturbance; the vehicle keeps the velocity it picked up while tilted (nothing
    feeds position back), the paper's 'slight drift': measured 0.072 m/s east and 0.048 m/s
    south (linear 0.0734 and 0.0489), i.e. 0.71 m and 0.47 m after 10 s."""
    pitch0, roll0 = math.radians(3.0), math.radians(2.0)
    flight = fly(
        AttitudeSetpoint((0.0, 0.0, 0.0), PARAMS.hover_thrust_n),
        10.0,
        hover_state(attitude_rad=(roll0, pitch0, 0.0)),
    )
    g = VEHICLE.gravity_mps2
    for axis, angle0, inertia, velocity_axis, sign in (
        (1, pitch0, VEHICLE.iyy_kgm2, 0, 1.0),  # x'' = g theta
        (0, roll0, VEHICLE.ixx_kgm2, 1, -1.0),  # y'' = -g phi
    ):
        a, c = _linear_attitude_axis(inertia, axis)
        x0 = np.array([angle0, 0.0, 0.0, 0.0])
        assert np.all(np.linalg.eigvals(a).real < 0.0)
        # Oracle 1: the peak |angle| of the linear response (exact matrix exponential).
        transition = expm(a * 0.001)  # exact 1 ms transition, iterated over 3 s
        states = [x0]
        for _ in range(3000):
            states.append(transition @ states[-1])
        response = np.array(states) @ c
        peak_linear = float(np.max(np.abs(response)))
        assert peak_linear == pytest.approx(angle0, rel=1e-6)  # monotone: the peak is the start
        angles = flight.attitude_rad[:, axis]
        # Bound: the initial disturbance plus 5 % for the 200 Hz sampling and linearisation.
        assert np.max(np.abs(angles)) <= 1.05 * peak_linear
        assert np.max(np.abs(angles[flight.after(2.0)])) < 0.01 * angle0  # settled
        # Oracle 2: drift speed g * integral of the angle = -g c A^-1 x0 (A is Hurwitz).
        drift_mps = sign * g * float(-c @ np.linalg.solve(a, x0))
        measured_mps = flight.velocity_mps[-1, velocity_axis]
        # Measured within 2 % of the linear figure; 10 % for the 200 Hz ZOH and small angles.
        assert measured_mps == pytest.approx(drift_mps, rel=0.1)
        assert abs(measured_mps) > 0.01  # a drift there is
    # Altitude: the fixed thrust's vertical part is U1 cos(roll) cos(pitch), so the vehicle
    # sinks at -g/2 integral (roll^2 + pitch^2) dt = -g/2 sum x0^T W x0 with W the Lyapunov
    # solution of A^T W + W A = -c^T c (the integral of the squared linear response).
    sink_mps = 0.0
    for axis, angle0, inertia in ((1, pitch0, VEHICLE.iyy_kgm2), (0, roll0, VEHICLE.ixx_kgm2)):
        a, c = _linear_attitude_axis(inertia, axis)
        w = solve_continuous_lyapunov(a.T, -np.outer(c, c))
        x0 = np.array([angle0, 0.0, 0.0, 0.0])
        sink_mps -= 0.5 * g * float(x0 @ w @ x0)
    # Measured -2.2 mm/s against -1.98 predicted: the motors lag W, not W^2, so while the
    # rotors differ the thrust also loses a second-order term of the same order: 20 %.
    assert flight.velocity_mps[-1, 2] == pytest.approx(sink_mps, rel=0.2)


# -- full cascade ---------------------------------------------------------------------------------
def test_full_cascade_hovers_within_5_cm_on_the_true_state() -> None:
    """From a 0.5 m offset (and a small tilt), holding (0, 0, 1 m): within 5 cm for the 10 s
    after settling (settling allowed: 4 s, about 4 / (position gain 1.2 /s))."""
    flight = fly(
        PositionSetpoint((0.0, 0.0, HOVER_Z_M)),
        14.0,
        hover_state(position_m=(0.5, 0.0, HOVER_Z_M), attitude_rad=(0.05, -0.05, 0.0)),
    )
    error = np.linalg.norm(flight.position_m - [0.0, 0.0, HOVER_Z_M], axis=1)
    assert np.max(error[flight.after(4.0)]) <= HOVER_REQUIREMENT_M
    assert error[-1] < 0.005  # the integrators leave no steady error


@pytest.mark.parametrize("source", ["simple", "quad_sensors"])
def test_full_cascade_hovers_within_5_cm_on_the_estimated_state(source: str) -> None:
    """The same hover with the estimator in the loop and noisy sensors (simple: the noise
    above; quad_sensors: sim/vehicles/quad_sensors.py, with unknown turn-on IMU biases), camera
    fixes 40 ms late and fused at capture time: still within the 5 cm requirement. With
    quad_sensors the estimator is first aligned on 2 s at rest (gyro turn-on bias up to
    0.026 rad/s in these seeds; the Mahony integral alone would need ~27 s). Measured after
    4 s, seeds 0-4: 3.9-4.6 cm max, ~2 cm RMS: the 2 cm camera noise is what is left."""
    rng = np.random.default_rng(0)
    flight = fly(
        PositionSetpoint((0.0, 0.0, HOVER_Z_M)),
        14.0,
        hover_state(position_m=(0.5, 0.0, HOVER_Z_M)),
        sensors=SensorModel(rng) if source == "simple" else ModelSensors(rng),
        estimator_params=ESTIMATOR if source == "simple" else MODEL_SENSORS_ESTIMATOR,
        align_s=0.0 if source == "simple" else 2.0,
    )
    error = np.linalg.norm(flight.position_m - [0.0, 0.0, HOVER_Z_M], axis=1)
    assert np.max(error[flight.after(4.0)]) <= HOVER_REQUIREMENT_M
    assert flight.estimator is not None and flight.estimator.position_filter.late_fixes > 0


def test_thrust_direction_and_yaw_give_the_attitude_setpoint() -> None:
    """Oracle: the model's own rotation (sim/vehicles/quadrotor.rotation_body_to_world) of the
    returned angles has its body up axis along the demanded force, at the demanded yaw."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        force = rng.normal(0.0, 2.0, 3) + [0.0, 0.0, 6.0]
        yaw = float(rng.uniform(-math.pi, math.pi))
        roll, pitch, yaw_out = attitude_from_thrust(force, yaw)
        up = rotation_body_to_world(roll, pitch, yaw_out)[:, 2]
        np.testing.assert_allclose(up, force / np.linalg.norm(force), atol=1e-12)
        assert yaw_out == yaw


def test_yaw_setpoint_is_reached_while_holding_the_hover() -> None:
    """A quarter turn of yaw while holding position: after 2 s (the turn takes ~1 s at the
    2 rad/s yaw-rate clamp) the heading stays within 0.01 rad, half the camera's own yaw noise
    (quad_sensors OverheadCameraParams, 0.02 rad), and the position within the 5 cm
    requirement throughout."""
    target_yaw = 0.5 * math.pi
    flight = fly(PositionSetpoint((0.0, 0.0, HOVER_Z_M), yaw_rad=target_yaw), 5.0, hover_state())
    assert np.max(np.abs(flight.attitude_rad[flight.after(2.0), 2] - target_yaw)) < 0.01
    error = np.linalg.norm(flight.position_m - [0.0, 0.0, HOVER_Z_M], axis=1)
    assert np.max(error) <= HOVER_REQUIREMENT_M


def test_velocity_mode_tracks_a_velocity_as_the_pi_loop_predicts() -> None:
    """Velocity setpoint only (no position loop): 1 m/s east. Oracle: the velocity PI on the
    plant v' = a, with the attitude loop as a first-order lag of time constant 1 / kp_att
    (the tilt follows its setpoint at the attitude gain, the rate loop being 3x faster):
    V / V_sp = (kp s + ki) / (tau s^3 + s^2 + kp s + ki), its step response by scipy. Bound
    0.03 m/s after 1 s (measured 0.017; the rate loop and motors, left out, add lag)."""
    flight = fly(VelocitySetpoint((1.0, 0.0, 0.0)), 6.0, hover_state())
    kp, ki = PARAMS.velocity.kp_per_s[0], PARAMS.velocity.ki_per_s2[0]
    tau = 1.0 / PARAMS.attitude.kp_per_s[1]
    times = DT_S * np.arange(1, len(flight.velocity_mps) + 1)
    _, predicted = signal.step(([kp, ki], [tau, 1.0, kp, ki]), T=times)
    late = flight.after(1.0)
    np.testing.assert_allclose(flight.velocity_mps[late, 0], predicted[late], atol=0.03)
    assert np.max(flight.velocity_mps[:, 0]) == pytest.approx(np.max(predicted), abs=0.03)
    np.testing.assert_allclose(flight.velocity_mps[:, 1], 0.0, atol=1e-3)  # nothing north
    # Up: tilting to 17 degrees (3 m/s^2) costs m g (1 / cos - 1) ~ 5 % of the vertical force
    # until the vertical loop (kp 4 /s) makes it up: a dip of about 0.05 g / 4 /s ~ 0.1 m/s if
    # instant, less over the ~0.2 s the tilt takes; measured 0.022 m/s.
    assert np.max(np.abs(flight.velocity_mps[:, 2])) < 0.05


# -- saturation order and anti-windup --------------------------------------------------------------
def test_saturated_climb_keeps_attitude_control_and_the_integrators_frozen() -> None:
    """A climb demand far beyond the rotors (20 m/s up) from a 0.3 rad roll: the collective sits
    at its limit, yet the roll is corrected (the headroom above the collective is left to the
    torques) and the vertical integrator does not wind up. Released to a zero-velocity
    setpoint, the vertical speed undershoots by at most what the unsaturated PI loop gives."""
    cascade = QuadCascade(PARAMS)
    roll0 = 0.3
    climb = fly(
        VelocitySetpoint((0.0, 0.0, 20.0)),
        2.0,
        hover_state(position_m=(0.0, 0.0, 5.0), attitude_rad=(roll0, 0.0, 0.0)),
        cascade=cascade,
    )
    _, thrust_max = thrust_range_n(PARAMS)
    climb_accel = thrust_max / VEHICLE.mass_kg - VEHICLE.gravity_mps2
    # Saturated the whole time: the speed grows at the capped thrust's acceleration.
    assert climb.velocity_mps[-1, 2] == pytest.approx(climb_accel * 2.0, rel=0.05)
    roll = climb.attitude_rad[:, 0]
    assert np.max(np.abs(roll)) <= roll0 + 1e-6  # never further than the disturbance: no flip
    assert np.max(np.abs(climb.attitude_rad[climb.after(1.0), :2])) < 0.01  # levelled
    # Conditional integration: frozen from the second tick (saturation is reported one tick
    # late), so it holds one tick of the 20 m/s error, far below its 3 m/s^2 clamp.
    one_tick = PARAMS.velocity.ki_per_s2[1] * 20.0 * DT_S
    assert abs(cascade.velocity_integral_mps2[2]) <= one_tick + 1e-9
    v_release = climb.velocity_mps[-1, 2]
    stop = fly(
        VelocitySetpoint((0.0, 0.0, 0.0)),
        6.0,
        QuadrotorState(
            position_m=tuple(climb.position_m[-1]),
            velocity_mps=tuple(climb.velocity_mps[-1]),
            attitude_rad=tuple(climb.attitude_rad[-1]),
            rotor_speeds_radps=(VEHICLE.hover_rotor_speed_radps(),) * 4,
        ),
        cascade=cascade,
    )
    # Oracle: braking at the thrust floor until kp |v| fits (v_d = a_floor / kp), then the PI
    # loop v' = -kp v - ki int v from v_d with an empty integrator, whose undershoot is a
    # closed-form fraction of v_d (roots of s^2 + kp s + ki).
    kp, ki = PARAMS.velocity.kp_per_s[1], PARAMS.velocity.ki_per_s2[1]
    thrust_min, _ = thrust_range_n(PARAMS)
    v_desaturate = (VEHICLE.gravity_mps2 - thrust_min / VEHICLE.mass_kg) / kp
    r1, r2 = sorted(np.roots([1.0, kp, ki]).real)  # r1 fast, r2 slow
    amp1 = v_desaturate * (-kp - r2) / (r1 - r2)
    amp2 = v_desaturate - amp1
    t_peak = math.log(-amp2 * r2 / (amp1 * r1)) / (r1 - r2)
    undershoot = -(amp1 * math.exp(r1 * t_peak) + amp2 * math.exp(r2 * t_peak))
    assert v_release > 5.0 * v_desaturate  # the braking starts saturated at the thrust floor
    # 25 % over the first-order prediction: the motors' 30 ms lag delays the release.
    # Measured 0.1375 m/s against 0.1588 predicted; 10 % for the motors' 30 ms lag.
    assert -np.min(stop.velocity_mps[:, 2]) <= 1.1 * undershoot
    # Then the slow root r2 decays what is left: desaturated after braking at the floor.
    a_floor = VEHICLE.gravity_mps2 - thrust_min / VEHICLE.mass_kg
    t_unsaturated = 6.0 - (v_release - v_desaturate) / a_floor
    assert abs(stop.velocity_mps[-1, 2]) <= 1.1 * abs(amp2) * math.exp(r2 * t_unsaturated)
    # Braking at the thrust floor leaves room for a horizontal correction (the 0.7 m/s the roll
    # disturbance gave while the collective used everything): tilted up to the tilt limit,
    # plus 2 % for the attitude loop's tracking lag, never more.
    tilt = np.arccos(np.cos(stop.attitude_rad[:, 0]) * np.cos(stop.attitude_rad[:, 1]))
    assert np.max(tilt) <= 1.02 * PARAMS.thrust.max_tilt_rad
    assert np.max(tilt[stop.after(3.0)]) < 0.01
