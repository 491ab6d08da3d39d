"""Quadrotor faults injected by the sim (messages/scenario.py FaultKind): each changes what
the model or a sensor does, by the amount its closed form says. Paired runs share a seed, so
the fault is the only difference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from messages.keys import Keys
from messages.scenario import load_scenario_text
from messages.sim import Sensors
from sim.config import sim_config
from sim.node import SimNode
from tests.sim.test_sim_quad import HOVER_RADPS, rotors

G_MPS2 = 9.81


def flown(
    fault: str, z_m: float = 0.0, ticks: int = 20, speed: float = 0.0
) -> tuple[SimNode, list[Sensors]]:
    """One quadrotor, with `fault` (a TOML inline table body, "" for none) from t = 0."""
    faults = f"faults = [{{ vehicle = 1, {fault} }}]\n" if fault else ""
    scenario = load_scenario_text(
        f"""name = "f"
{faults}
[map]
width_m = 10.0
height_m = 10.0
[[vehicles]]
id = 1
kind = "quadrotor"
x_m = 5.0
y_m = 5.0
z_m = {z_m}
[sim]
dt_s = 0.01
camera_dropout = 0.0
"""
    )
    sim = SimNode(scenario, sim_config(scenario), Keys("t"), np.random.default_rng(5))
    readings: list[Sensors] = []
    for _ in range(ticks):
        readings += [m for _, m in sim.outputs() if isinstance(m, Sensors)]
        sim.advance({1: rotors(1, sim.tick, speed)})
    return sim, readings


def test_a_dead_rotor_takes_a_quarter_of_the_lift() -> None:
    """Rotor 1 dead at hover speed: the lift drops to 3/4 of the weight, a downward
    acceleration of g / 4, so z falls by g t^2 / 8 = 12.3 mm in 0.1 s (the tilt it starts
    changes the vertical thrust only at second order: cos of a few degrees)."""
    healthy, _ = flown("", z_m=2.0, ticks=10, speed=HOVER_RADPS)
    broken, _ = flown('kind = "rotor_dead", rotor = 1', z_m=2.0, ticks=10, speed=HOVER_RADPS)
    drop_m = healthy.quads[1].state.position_m[2] - broken.quads[1].state.position_m[2]
    assert drop_m == pytest.approx(G_MPS2 * 0.1**2 / 8.0, rel=0.05)
    assert broken.quads[1].state.attitude_rad[1] > 0.0  # rear heavier: U3 > 0, nose down


def test_partial_thrust_is_the_given_fraction() -> None:
    """Rotor 2 at half thrust: lift (3.5 / 4) W, z falls by (g / 8) t^2 / 2 in 0.1 s."""
    healthy, _ = flown("", z_m=2.0, ticks=10, speed=HOVER_RADPS)
    weak, _ = flown('kind = "rotor_thrust", rotor = 2, scale = 0.5', 2.0, 10, HOVER_RADPS)
    drop_m = healthy.quads[1].state.position_m[2] - weak.quads[1].state.position_m[2]
    assert drop_m == pytest.approx(G_MPS2 / 8.0 * 0.1**2 / 2.0, rel=0.05)


@pytest.mark.parametrize(
    ("kind", "field"), [("imu_accel_bias", "accel_mps2"), ("imu_gyro_bias", "gyro_radps")]
)
def test_imu_bias_steps_add_exactly_their_vector(kind: str, field: str) -> None:
    vector = (0.3, -0.2, 0.1)
    clean, biased = flown("")[1], flown(f'kind = "{kind}", vector = [0.3, -0.2, 0.1]')[1]
    for a, b in zip(clean, biased, strict=True):
        for sa, sb in zip(a.imu, b.imu, strict=True):
            np.testing.assert_allclose(np.subtract(getattr(sb, field), getattr(sa, field)), vector)


def test_gyro_noise_adds_its_std() -> None:
    """Extra white noise of 0.05 rad/s: the gyro's std at rest is sqrt(s0^2 + 0.05^2), with
    s0 the part's own 8.7e-5 x sqrt(200 Hz) = 1.2 mrad/s; 400 samples per axis x 3 axes put
    the sample std within 10 % (chi-square, 1200 dof: 2 sigma = 8 %)."""
    _, noisy = flown('kind = "gyro_noise", std_radps = 0.05', ticks=200)
    gyro = np.array([s.gyro_radps for r in noisy for s in r.imu])
    centred = gyro - gyro.mean(axis=0)
    expected = math.hypot(8.7e-5 * math.sqrt(200.0), 0.05)
    assert float(np.sqrt(np.mean(centred**2))) == pytest.approx(expected, rel=0.1)


def test_barometer_drift_grows_at_its_rate() -> None:
    """0.2 m/s of drift from t = 0: the reading at t is off by 0.2 t exactly."""
    clean, drifting = flown("")[1], flown('kind = "baro_drift", rate_per_s = 0.2')[1]
    for a, b in zip(clean, drifting, strict=True):
        t_s = a.header.stamp_ns / 1e9
        assert a.barometer_altitude_m is not None and b.barometer_altitude_m is not None
        assert b.barometer_altitude_m - a.barometer_altitude_m == pytest.approx(0.2 * t_s)


def test_battery_sag_drops_the_voltage_by_the_extra_resistance() -> None:
    """Internal resistance x 3 at rest (5 W of avionics from ~12.6 V: I = 0.40 A): the
    terminal voltage drops by a further 2 R I = 2 x 0.03 x 0.40 = 24 mV (5 %)."""
    clean, sagging = flown("")[1], flown('kind = "battery_sag", scale = 3.0')[1]
    drop = [a.battery_voltage_v - b.battery_voltage_v for a, b in zip(clean, sagging, strict=True)]
    current_a = 5.0 / 12.6
    assert np.mean(drop) == pytest.approx(2 * 0.03 * current_a, rel=0.05)
