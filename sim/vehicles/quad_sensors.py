"""Onboard sensors of the quadrotor: IMU, barometer, range-finder, overhead camera, battery.

Pure measurement functions: each takes the truth (from `sim.vehicles.quadrotor`), its
parameters, its own small state where it has one (biases, drift, charge) and a seeded
`numpy.random.Generator`, and returns a typed reading and the next state. Latency, rates and
dropouts are the sim node's business. Frames as in `quadrotor.py`: world ENU, body
front/left/up.

Noise models (standard inertial-sensor error model, e.g. IEEE Std 952 / Allan-variance terms):

- White noise given as a density sigma_c (unit/sqrt(Hz)); sampled at rate f its per-sample
  standard deviation is sigma_c sqrt(f).
- Constant (turn-on) bias drawn once per vehicle from N(0, bias_std^2) per axis.
- Bias random walk: b_{k+1} = b_k + sigma_w sqrt(dt) n_k, n_k ~ N(0, 1), so its variance grows
  as sigma_w^2 t.
- Barometric drift (weather, temperature) as a first-order Gauss-Markov process of stationary
  standard deviation sigma_d and correlation time T:
  d_{k+1} = d_k e^{-dt/T} + sigma_d sqrt(1 - e^{-2 dt/T}) n_k (exact discretisation).

Battery: the "Rint" equivalent circuit (an open-circuit voltage behind an internal resistance,
e.g. He, Xiong and Fan, "Evaluation of lithium-ion battery equivalent circuit models for state
of charge estimation", Energies 2011), with the open-circuit voltage falling linearly with the
charge used (a simplification of the LiPo discharge curve over its flat middle part)::

    V_oc = n_cells (V_full - (V_full - V_empty) used / capacity)
    V    = V_oc - R I,   with V I = P_e = P_shaft / eta + P_avionics
    =>  I = (V_oc - sqrt(V_oc^2 - 4 R P_e)) / (2 R)

The shaft power is the rotors' aerodynamic power sum_i d W_i^3 (drag torque d W^2 of eq 11
times the speed), `StepResult.rotor_power_w`; eta lumps motor, gearbox and ESC efficiency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

Vec3 = tuple[float, float, float]


def _vec3(a: np.ndarray) -> Vec3:
    return (float(a[0]), float(a[1]), float(a[2]))


def _check(name: str, value: float, low: float, strict: bool = False) -> None:
    if value < low or (strict and value == low) or math.isnan(value):
        raise ValueError(f"{name} must be {'>' if strict else '>='} {low}, got {value}")


# --- IMU --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ImuParams:
    """IMU error model; defaults of an MPU-6000 class MEMS part.

    rate_hz: sample rate, Hz, >= 200.
    gyro_noise_density_radps_rthz: gyro white noise, rad/s/sqrt(Hz), >= 0 (0.005 deg/s/rtHz).
    gyro_bias_std_radps: std of the constant turn-on bias per axis, rad/s, >= 0.
    gyro_bias_walk_radps_rts: bias random walk, rad/s/sqrt(s), >= 0.
    accel_noise_density_mps2_rthz: accelerometer white noise, m/s^2/sqrt(Hz), >= 0
        (400 micro-g/rtHz).
    accel_bias_std_mps2: std of the constant turn-on bias per axis, m/s^2, >= 0.
    accel_bias_walk_mps2_rts: bias random walk, m/s^2/sqrt(s), >= 0.
    """

    rate_hz: float = 250.0
    gyro_noise_density_radps_rthz: float = 8.7e-5
    gyro_bias_std_radps: float = 0.01
    gyro_bias_walk_radps_rts: float = 1e-4
    accel_noise_density_mps2_rthz: float = 3.9e-3
    accel_bias_std_mps2: float = 0.05
    accel_bias_walk_mps2_rts: float = 1e-3

    def __post_init__(self) -> None:
        _check("ImuParams.rate_hz", self.rate_hz, 200.0)
        for name in (
            "gyro_noise_density_radps_rthz",
            "gyro_bias_std_radps",
            "gyro_bias_walk_radps_rts",
            "accel_noise_density_mps2_rthz",
            "accel_bias_std_mps2",
            "accel_bias_walk_mps2_rts",
        ):
            _check(f"ImuParams.{name}", getattr(self, name), 0.0)

    def gyro_noise_std_radps(self) -> float:
        """Per-sample white-noise std of the gyro, rad/s: density x sqrt(rate)."""
        return self.gyro_noise_density_radps_rthz * math.sqrt(self.rate_hz)

    def accel_noise_std_mps2(self) -> float:
        """Per-sample white-noise std of the accelerometer, m/s^2: density x sqrt(rate)."""
        return self.accel_noise_density_mps2_rthz * math.sqrt(self.rate_hz)


@dataclass(frozen=True)
class ImuBiases:
    """Current IMU biases (body frame): gyro_radps, accel_mps2."""

    gyro_radps: Vec3
    accel_mps2: Vec3


@dataclass(frozen=True)
class ImuReading:
    """One IMU sample, body frame: angular rate (rad/s) and specific force (m/s^2).

    The accelerometer measures specific force (non-gravitational acceleration), so a vehicle
    at rest and level reads (0, 0, +g) and one in free fall reads (0, 0, 0).
    """

    gyro_radps: Vec3
    accel_mps2: Vec3


def initial_imu_biases(params: ImuParams, rng: np.random.Generator) -> ImuBiases:
    """Turn-on biases drawn from N(0, bias_std^2) per axis."""
    return ImuBiases(
        gyro_radps=_vec3(rng.normal(0.0, params.gyro_bias_std_radps, 3)),
        accel_mps2=_vec3(rng.normal(0.0, params.accel_bias_std_mps2, 3)),
    )


def measure_imu(
    biases: ImuBiases,
    params: ImuParams,
    body_rates_radps: Vec3,
    specific_force_body_mps2: Vec3,
    rng: np.random.Generator,
) -> tuple[ImuReading, ImuBiases]:
    """One sample: truth + bias + white noise; then the biases walk over one period 1 / rate."""
    gyro_bias, accel_bias = np.array(biases.gyro_radps), np.array(biases.accel_mps2)
    reading = ImuReading(
        gyro_radps=_vec3(
            np.array(body_rates_radps)
            + gyro_bias
            + rng.normal(0.0, params.gyro_noise_std_radps(), 3)
        ),
        accel_mps2=_vec3(
            np.array(specific_force_body_mps2)
            + accel_bias
            + rng.normal(0.0, params.accel_noise_std_mps2(), 3)
        ),
    )
    root_dt = math.sqrt(1.0 / params.rate_hz)
    walked = ImuBiases(
        gyro_radps=_vec3(
            gyro_bias + params.gyro_bias_walk_radps_rts * root_dt * rng.normal(size=3)
        ),
        accel_mps2=_vec3(
            accel_bias + params.accel_bias_walk_mps2_rts * root_dt * rng.normal(size=3)
        ),
    )
    return reading, walked


# --- Barometer and range-finder ---------------------------------------------------------------


@dataclass(frozen=True)
class BarometerParams:
    """Barometric altimeter (MS5611 class).

    noise_std_m: white noise per sample, m, >= 0.
    drift_std_m: stationary std of the Gauss-Markov drift, m, >= 0.
    drift_time_constant_s: its correlation time T, s, > 0.
    """

    noise_std_m: float = 0.1
    drift_std_m: float = 0.5
    drift_time_constant_s: float = 300.0

    def __post_init__(self) -> None:
        _check("BarometerParams.noise_std_m", self.noise_std_m, 0.0)
        _check("BarometerParams.drift_std_m", self.drift_std_m, 0.0)
        _check("BarometerParams.drift_time_constant_s", self.drift_time_constant_s, 0.0, True)


@dataclass(frozen=True)
class BarometerReading:
    """Altitude above the take-off datum z = 0, m (world up), with drift and noise."""

    altitude_m: float


def measure_barometer(
    drift_m: float,
    params: BarometerParams,
    altitude_m: float,
    dt_s: float,
    rng: np.random.Generator,
) -> tuple[BarometerReading, float]:
    """One sample of z + drift + noise; returns it and the drift dt_s later (exact GM step)."""
    reading = BarometerReading(
        altitude_m=altitude_m + drift_m + rng.normal(0.0, params.noise_std_m)
    )
    decay = math.exp(-dt_s / params.drift_time_constant_s)
    next_drift = drift_m * decay + params.drift_std_m * math.sqrt(1.0 - decay * decay) * float(
        rng.normal()
    )
    return reading, next_drift


@dataclass(frozen=True)
class RangeFinderParams:
    """Downward range-finder (TFmini class) along -z_b.

    min_range_m, max_range_m: valid span, m, 0 <= min < max.
    noise_std_m: white noise, m, >= 0.
    max_tilt_rad: beyond this tilt of z_b from vertical no return, rad, in (0, pi / 2).
    """

    min_range_m: float = 0.1
    max_range_m: float = 12.0
    noise_std_m: float = 0.02
    max_tilt_rad: float = 0.5

    def __post_init__(self) -> None:
        _check("RangeFinderParams.min_range_m", self.min_range_m, 0.0)
        if not self.max_range_m > self.min_range_m:
            raise ValueError("RangeFinderParams.max_range_m must exceed min_range_m")
        _check("RangeFinderParams.noise_std_m", self.noise_std_m, 0.0)
        if not 0.0 < self.max_tilt_rad < math.pi / 2:
            raise ValueError("RangeFinderParams.max_tilt_rad must lie in (0, pi / 2)")


@dataclass(frozen=True)
class RangeReading:
    """Slant distance to the ground along -z_b, m; None when out of range or too tilted."""

    range_m: float | None


def measure_range(
    params: RangeFinderParams,
    height_above_ground_m: float,
    roll_rad: float,
    pitch_rad: float,
    rng: np.random.Generator,
) -> RangeReading:
    """Distance h / (cos roll cos pitch) to a flat ground, plus noise, if within limits."""
    cos_tilt = math.cos(roll_rad) * math.cos(pitch_rad)
    if cos_tilt < math.cos(params.max_tilt_rad):
        return RangeReading(range_m=None)
    slant_m = height_above_ground_m / cos_tilt
    if not params.min_range_m <= slant_m <= params.max_range_m:
        return RangeReading(range_m=None)
    return RangeReading(range_m=slant_m + float(rng.normal(0.0, params.noise_std_m)))


# --- Overhead camera --------------------------------------------------------------------------


@dataclass(frozen=True)
class OverheadCameraParams:
    """The tracking camera's 3D fix: position_std_m per axis, yaw_std_rad; both >= 0."""

    position_std_m: float = 0.02
    yaw_std_rad: float = 0.02

    def __post_init__(self) -> None:
        _check("OverheadCameraParams.position_std_m", self.position_std_m, 0.0)
        _check("OverheadCameraParams.yaw_std_rad", self.yaw_std_rad, 0.0)


@dataclass(frozen=True)
class CameraFix3D:
    """World ENU position (m) and yaw (rad, [-pi, pi)) with the stds the camera claims."""

    position_m: Vec3
    yaw_rad: float
    position_std_m: float
    yaw_std_rad: float


def measure_camera(
    params: OverheadCameraParams, position_m: Vec3, yaw_rad: float, rng: np.random.Generator
) -> CameraFix3D:
    """Position and yaw with independent Gaussian noise; yaw wrapped to [-pi, pi)."""
    noisy = np.array(position_m) + rng.normal(0.0, params.position_std_m, 3)
    yaw = (yaw_rad + float(rng.normal(0.0, params.yaw_std_rad)) + math.pi) % (2 * math.pi)
    return CameraFix3D(
        position_m=_vec3(noisy),
        yaw_rad=yaw - math.pi,
        position_std_m=params.position_std_m,
        yaw_std_rad=params.yaw_std_rad,
    )


# --- Battery ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class BatteryParams:
    """A LiPo pack under the Rint model (module docstring).

    cells: cells in series, >= 1.
    capacity_mah: rated capacity, mAh, > 0.
    full_cell_voltage_v, empty_cell_voltage_v: open-circuit voltage per cell at 0 and at full
        charge used, V, full > empty > 0.
    internal_resistance_ohm: pack resistance R, ohm, >= 0.
    propulsion_efficiency: eta, shaft power / electrical power, in (0, 1].
    avionics_power_w: constant draw of the electronics, W, >= 0.
    voltage_noise_std_v: noise of the voltage sensor, V, >= 0.
    """

    cells: int = 3
    capacity_mah: float = 2200.0
    full_cell_voltage_v: float = 4.2
    empty_cell_voltage_v: float = 3.5
    internal_resistance_ohm: float = 0.03
    propulsion_efficiency: float = 0.5
    avionics_power_w: float = 5.0
    voltage_noise_std_v: float = 0.01

    def __post_init__(self) -> None:
        _check("BatteryParams.cells", self.cells, 1)
        _check("BatteryParams.capacity_mah", self.capacity_mah, 0.0, True)
        if not self.full_cell_voltage_v > self.empty_cell_voltage_v > 0.0:
            raise ValueError("BatteryParams: need full_cell_voltage_v > empty_cell_voltage_v > 0")
        _check("BatteryParams.internal_resistance_ohm", self.internal_resistance_ohm, 0.0)
        if not 0.0 < self.propulsion_efficiency <= 1.0:
            raise ValueError("BatteryParams.propulsion_efficiency must lie in (0, 1]")
        _check("BatteryParams.avionics_power_w", self.avionics_power_w, 0.0)
        _check("BatteryParams.voltage_noise_std_v", self.voltage_noise_std_v, 0.0)


@dataclass(frozen=True)
class BatteryReading:
    """voltage_v at the terminals (with sensor noise), current_a drawn, charge_used_mah, and
    remaining_fraction = 1 - used / capacity (clipped to [0, 1])."""

    voltage_v: float
    current_a: float
    charge_used_mah: float
    remaining_fraction: float


def open_circuit_voltage_v(params: BatteryParams, charge_used_mah: float) -> float:
    """V_oc, V: linear in the charge used, from n V_full down to n V_empty (held there)."""
    used = min(max(charge_used_mah / params.capacity_mah, 0.0), 1.0)
    per_cell = (
        params.full_cell_voltage_v
        - (params.full_cell_voltage_v - params.empty_cell_voltage_v) * used
    )
    return params.cells * per_cell


def battery_current_a(params: BatteryParams, charge_used_mah: float, shaft_power_w: float) -> float:
    """Current I, A, delivering P_e = P_shaft / eta + P_avionics through R: V I = P_e.

    The smaller root of R I^2 - V_oc I + P_e = 0; a demand beyond the pack's maximum power
    V_oc^2 / (4 R) is capped at that point (I = V_oc / (2 R)).
    """
    voc = open_circuit_voltage_v(params, charge_used_mah)
    power_w = max(shaft_power_w, 0.0) / params.propulsion_efficiency + params.avionics_power_w
    r = params.internal_resistance_ohm
    if r == 0.0:
        return power_w / voc
    disc = voc * voc - 4.0 * r * power_w
    if disc <= 0.0:
        return voc / (2.0 * r)
    return 2.0 * power_w / (voc + math.sqrt(disc))


def discharge_mah(charge_used_mah: float, current_a: float, dt_s: float) -> float:
    """Charge used after drawing current_a for dt_s: used + I dt / 3.6 (A s to mAh)."""
    return charge_used_mah + current_a * dt_s / 3.6


def measure_battery(
    params: BatteryParams,
    charge_used_mah: float,
    shaft_power_w: float,
    rng: np.random.Generator,
) -> BatteryReading:
    """Terminal voltage V_oc - R I under the given shaft power, with sensor noise."""
    current = battery_current_a(params, charge_used_mah, shaft_power_w)
    voltage = (
        open_circuit_voltage_v(params, charge_used_mah) - params.internal_resistance_ohm * current
    )
    return BatteryReading(
        voltage_v=voltage + float(rng.normal(0.0, params.voltage_noise_std_v)),
        current_a=current,
        charge_used_mah=charge_used_mah,
        remaining_fraction=min(max(1.0 - charge_used_mah / params.capacity_mah, 0.0), 1.0),
    )
