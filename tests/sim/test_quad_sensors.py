"""Tests of the quadrotor's sensors: physics of the readings and their noise statistics.

Statistical bounds: for N independent N(mu, sigma^2) samples the sample mean has std
sigma / sqrt(N) and the sample std has std ~ sigma / sqrt(2 (N - 1)); the sample variance of M
draws has relative std sqrt(2 / (M - 1)). Every bound below is 4 of those stds (a two-sided
miss probability of 6e-5 per check; the generators are seeded, so the outcome is fixed).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from sim.vehicles.quad_sensors import (
    BarometerParams,
    BatteryParams,
    ImuBiases,
    ImuParams,
    OverheadCameraParams,
    RangeFinderParams,
    battery_current_a,
    discharge_mah,
    initial_imu_biases,
    measure_barometer,
    measure_battery,
    measure_camera,
    measure_imu,
    measure_range,
    open_circuit_voltage_v,
)
from sim.vehicles.quadrotor import QuadrotorParams, QuadrotorState, step

QUAD = QuadrotorParams()
WH = QUAD.hover_rotor_speed_radps()
IDEAL_IMU = ImuParams(
    gyro_noise_density_radps_rthz=0.0,
    gyro_bias_std_radps=0.0,
    gyro_bias_walk_radps_rts=0.0,
    accel_noise_density_mps2_rthz=0.0,
    accel_bias_std_mps2=0.0,
    accel_bias_walk_mps2_rts=0.0,
)
ZERO_BIAS = ImuBiases(gyro_radps=(0.0, 0.0, 0.0), accel_mps2=(0.0, 0.0, 0.0))


def _four_sigma_mean(sigma: float, n: int) -> float:
    return 4.0 * sigma / math.sqrt(n)


def _four_sigma_std(sigma: float, n: int) -> float:
    return 4.0 * sigma / math.sqrt(2.0 * (n - 1))


@pytest.mark.parametrize(
    ("state", "command", "expected_mps2"),
    [
        # Resting level on the ground: the ground pushes up with m g.
        (QuadrotorState(on_ground=True), (0.0,) * 4, (0.0, 0.0, 9.81)),
        # Hovering: thrust U1 = m g along z_b.
        (
            QuadrotorState(position_m=(0, 0, 5), rotor_speeds_radps=(WH,) * 4),
            (WH,) * 4,
            (0, 0, 9.81),
        ),
        # Free fall: nothing but gravity acts, the accelerometer reads 0.
        (QuadrotorState(position_m=(0, 0, 50)), (0.0,) * 4, (0.0, 0.0, 0.0)),
    ],
)
def test_accelerometer_reads_specific_force(
    state: QuadrotorState, command: tuple[float, ...], expected_mps2: tuple[float, ...]
) -> None:
    result = step(state, QUAD, command, 0.004)
    reading, _ = measure_imu(
        ZERO_BIAS,
        IDEAL_IMU,
        result.body_rates_radps,
        result.specific_force_body_mps2,
        np.random.default_rng(0),
    )
    assert reading.accel_mps2 == pytest.approx(expected_mps2, abs=1e-9)
    assert reading.gyro_radps == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)


def test_imu_noise_std_and_bias_recovered_from_samples() -> None:
    params = replace(ImuParams(), gyro_bias_walk_radps_rts=0.0, accel_bias_walk_mps2_rts=0.0)
    rng = np.random.default_rng(1)
    biases = initial_imu_biases(params, rng)
    n = 20000
    gyro, accel = np.empty((n, 3)), np.empty((n, 3))
    truth_rate, truth_force = (0.1, -0.2, 0.3), (0.0, 0.0, 9.81)
    for k in range(n):
        reading, biases = measure_imu(biases, params, truth_rate, truth_force, rng)
        gyro[k], accel[k] = reading.gyro_radps, reading.accel_mps2
    for samples, truth, bias, sigma in (
        (gyro, truth_rate, biases.gyro_radps, params.gyro_noise_std_radps()),
        (accel, truth_force, biases.accel_mps2, params.accel_noise_std_mps2()),
    ):
        err = samples - np.array(truth)
        assert np.all(np.abs(err.mean(axis=0) - bias) < _four_sigma_mean(sigma, n))
        assert np.all(np.abs(err.std(axis=0, ddof=1) - sigma) < _four_sigma_std(sigma, n))
    # The per-sample std is the density times sqrt(rate): 8.7e-5 sqrt(250) = 1.38e-3 rad/s.
    assert params.gyro_noise_std_radps() == pytest.approx(8.7e-5 * math.sqrt(250.0))


def test_turn_on_biases_have_the_configured_spread() -> None:
    params, m = ImuParams(), 4000
    rng = np.random.default_rng(2)
    draws = np.array([initial_imu_biases(params, rng).gyro_radps for _ in range(m)])
    sigma = params.gyro_bias_std_radps
    assert np.all(np.abs(draws.mean(axis=0)) < _four_sigma_mean(sigma, m))
    assert np.all(np.abs(draws.std(axis=0, ddof=1) - sigma) < _four_sigma_std(sigma, m))


def test_bias_random_walk_variance_grows_linearly() -> None:
    params = replace(IDEAL_IMU, gyro_bias_walk_radps_rts=1e-3, accel_bias_walk_mps2_rts=2e-3)
    rng = np.random.default_rng(3)
    chains, steps = 500, 20
    gyro, accel = np.empty((chains, 3)), np.empty((chains, 3))
    for c in range(chains):
        biases = ZERO_BIAS
        for _ in range(steps):
            _, biases = measure_imu(biases, params, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), rng)
        gyro[c], accel[c] = biases.gyro_radps, biases.accel_mps2
    t_s = steps / params.rate_hz
    # Three independent axes per chain: M = 3 x 500 draws of each walk.
    for finals, walk in ((gyro, 1e-3), (accel, 2e-3)):
        m = finals.size
        # The walks start at 0 (known mean), so mean(b^2) estimates the variance.
        relative = abs(np.mean(finals**2) / (walk**2 * t_s) - 1.0)
        assert relative < 4.0 * math.sqrt(2.0 / (m - 1))


def test_barometer_noise_and_gauss_markov_drift() -> None:
    params = BarometerParams(noise_std_m=0.1, drift_std_m=0.5, drift_time_constant_s=10.0)
    rng = np.random.default_rng(4)
    # Noise alone: no drift, so the readings scatter about the truth by noise_std_m.
    n = 10000
    readings = np.array(
        [measure_barometer(0.0, params, 7.0, 0.0, rng)[0].altitude_m for _ in range(n)]
    )
    assert abs(readings.mean() - 7.0) < _four_sigma_mean(0.1, n)
    assert abs(readings.std(ddof=1) - 0.1) < _four_sigma_std(0.1, n)
    # Drift from 0 after t: variance sigma_d^2 (1 - e^{-2 t / T}); here t = T, 10 steps.
    chains = 2000
    finals = np.empty(chains)
    for c in range(chains):
        drift = 0.0
        for _ in range(10):
            _, drift = measure_barometer(drift, params, 0.0, 1.0, rng)
        finals[c] = drift
    expected = 0.5**2 * (1.0 - math.exp(-2.0))
    assert abs(finals.var(ddof=1) / expected - 1.0) < 4.0 * math.sqrt(2.0 / (chains - 1))


def test_range_finder_geometry_and_limits() -> None:
    params = replace(RangeFinderParams(), noise_std_m=0.0)
    rng = np.random.default_rng(5)
    assert measure_range(params, 2.0, 0.0, 0.0, rng).range_m == pytest.approx(2.0)
    # Tilted by roll 0.3 and pitch 0.2 the beam meets the ground at h / (cos 0.3 cos 0.2).
    slant = measure_range(params, 2.0, 0.3, 0.2, rng).range_m
    assert slant == pytest.approx(2.0 / (math.cos(0.3) * math.cos(0.2)), rel=1e-12)
    assert measure_range(params, 2.0, 0.6, 0.0, rng).range_m is None  # beyond max tilt
    assert measure_range(params, 13.0, 0.0, 0.0, rng).range_m is None  # beyond max range
    assert measure_range(params, 0.05, 0.0, 0.0, rng).range_m is None  # below min range


def test_camera_fix_noise_and_yaw_wrap() -> None:
    params = OverheadCameraParams(position_std_m=0.02, yaw_std_rad=0.05)
    rng = np.random.default_rng(6)
    n = 5000
    fixes = [measure_camera(params, (1.0, 2.0, 3.0), math.pi - 0.01, rng) for _ in range(n)]
    pos_err = np.array([f.position_m for f in fixes]) - np.array([1.0, 2.0, 3.0])
    assert np.all(np.abs(pos_err.mean(axis=0)) < _four_sigma_mean(0.02, n))
    assert np.all(np.abs(pos_err.std(axis=0, ddof=1) - 0.02) < _four_sigma_std(0.02, n))
    yaws = np.array([f.yaw_rad for f in fixes])
    assert np.all((yaws >= -math.pi) & (yaws < math.pi)) and np.any(yaws < 0.0)
    yaw_err = np.angle(np.exp(1j * (yaws - (math.pi - 0.01))))
    assert abs(yaw_err.std(ddof=1) - 0.05) < _four_sigma_std(0.05, n)


def test_battery_voltage_drops_under_load_and_with_charge_used() -> None:
    params = replace(BatteryParams(), voltage_noise_std_v=0.0)
    rng = np.random.default_rng(7)
    # Full and unloaded but for the avionics: V = 3 x 4.2 - R I with I ~ 5 W / 12.6 V.
    idle = measure_battery(params, 0.0, 0.0, rng)
    assert idle.voltage_v == pytest.approx(12.6 - 0.03 * idle.current_a, rel=1e-12)
    hover_power_w = step(
        QuadrotorState(position_m=(0, 0, 5), rotor_speeds_radps=(WH,) * 4), QUAD, (WH,) * 4, 0.01
    ).rotor_power_w
    # Shaft power at hover: 4 d W_h^3 = 4 x 7.5e-7 x 203.8^3 = 25.4 W.
    assert hover_power_w == pytest.approx(4 * 7.5e-7 * WH**3, rel=1e-12)
    loaded = measure_battery(params, 0.0, hover_power_w, rng)
    half = measure_battery(params, 1100.0, hover_power_w, rng)
    assert loaded.voltage_v < idle.voltage_v and half.voltage_v < loaded.voltage_v
    # Power balance V I = P_shaft / eta + P_avionics at the terminals.
    assert loaded.voltage_v * loaded.current_a == pytest.approx(hover_power_w / 0.5 + 5.0)
    assert half.voltage_v * half.current_a == pytest.approx(hover_power_w / 0.5 + 5.0)
    # Half the charge used: V_oc = 3 (4.2 - 0.7 / 2) = 11.55 V.
    assert open_circuit_voltage_v(params, 1100.0) == pytest.approx(11.55)
    assert half.remaining_fraction == pytest.approx(0.5)


def test_battery_discharge_integrates_current() -> None:
    params = BatteryParams()
    # 2.2 A for one hour is 2200 mAh: the whole pack.
    used = 0.0
    for _ in range(3600):
        used = discharge_mah(used, 2.2, 1.0)
    assert used == pytest.approx(2200.0, rel=1e-9)
    assert open_circuit_voltage_v(params, used) == pytest.approx(3 * 3.5)
    # Beyond the maximum power V_oc^2 / (4 R) the current is capped at V_oc / (2 R).
    assert battery_current_a(params, 0.0, 1e6) == pytest.approx(12.6 / (2 * 0.03))
