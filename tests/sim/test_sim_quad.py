"""Quadrotors inside the sim node: IMU samples per tick, 3D camera fixes, crashes, contacts
with vehicles and buildings judged in 3D. The ground robots' behaviour is held by the other
tests of tests/sim."""

from __future__ import annotations

import math

import numpy as np
import pytest

from messages.header import Header
from messages.keys import Keys
from messages.scenario import Scenario, load_scenario_text
from messages.sim import Actuation, CameraFrame, Sensors, Truth
from sim.config import sim_config
from sim.node import SimNode
from sim.vehicles.quadrotor import QuadrotorParams

G_MPS2 = 9.81
HOVER_RADPS = QuadrotorParams().hover_rotor_speed_radps()


def scenario(vehicles: str, boxes: str = "") -> Scenario:
    return load_scenario_text(
        f"""
name = "q"
[map]
width_m = 10.0
height_m = 10.0
obstacles = [{boxes}]
{vehicles}
[sim]
dt_s = 0.01
camera_rate_hz = 25.0
camera_dropout = 0.0
"""
    )


def quad(vid: int, x: float, y: float, z: float = 0.0) -> str:
    return f'[[vehicles]]\nid = {vid}\nkind = "quadrotor"\nx_m = {x}\ny_m = {y}\nz_m = {z}\n'


def ground(vid: int, x: float, y: float) -> str:
    return f"[[vehicles]]\nid = {vid}\nx_m = {x}\ny_m = {y}\n"


def node(s: Scenario) -> SimNode:
    return SimNode(s, sim_config(s), Keys("t"), np.random.default_rng(3))


def rotors(vid: int, tick: int, speed_radps: float) -> Actuation:
    return Actuation(
        header=Header(stamp_ns=0, sender="t", seq=tick),
        tick=tick,
        vehicle_id=vid,
        duty_left=0.0,
        duty_right=0.0,
        rotor_speeds_radps=(speed_radps,) * 4,
    )


def run(sim: SimNode, ticks: int, speeds: dict[int, float]) -> list[object]:
    out: list[object] = []
    for _ in range(ticks):
        out += [m for _, m in sim.outputs()]
        sim.advance({vid: rotors(vid, sim.tick, w) for vid, w in speeds.items()})
    return out + [m for _, m in sim.outputs()]


def test_imu_at_rest_reads_gravity_at_200_hz_or_more() -> None:
    """At rest on the ground, 10 ms ticks: 2 IMU samples per tick (200 Hz), stamped inside
    the tick; the mean specific force is +g up, within the turn-on bias (0.05 m/s^2 std per
    axis, quad_sensors default: 4 sigma = 0.2) plus noise of the mean (negligible)."""
    sim = node(scenario(quad(1, 5.0, 5.0)))
    out = run(sim, 50, {1: 0.0})
    readings = [m for m in out if isinstance(m, Sensors)][1:]
    assert all(len(r.imu) == 2 for r in readings)
    for reading in readings:
        start = reading.header.stamp_ns - sim.dt_ns
        assert all(start < s.stamp_ns <= reading.header.stamp_ns for s in reading.imu)
    accel = np.array([s.accel_mps2 for r in readings for s in r.imu])
    assert abs(accel[:, 2].mean() - G_MPS2) < 0.2
    assert np.all(np.abs(accel[:, :2].mean(axis=0)) < 0.2)
    assert all(r.barometer_altitude_m is not None for r in readings)
    assert all(10.0 < r.battery_voltage_v < 12.7 for r in readings)  # 3 cells, 4.2 V full


def test_camera_sees_a_quadrotor_in_3d_with_yaw() -> None:
    """Hovering at 1.5 m: its fixes carry z within 4 sigma (4 x 1 cm) and a yaw."""
    sim = node(scenario(quad(1, 5.0, 5.0, 1.5)))
    out = run(sim, 20, {1: HOVER_RADPS})
    fixes = [f for m in out if isinstance(m, CameraFrame) for f in m.fixes]
    assert fixes
    for fix in fixes:
        true_z = 1.5  # hover speed holds it (the model's exact hover: no drift in 0.2 s)
        assert abs(fix.z_m - true_z) < 0.04 + 0.01
        assert fix.yaw_rad is not None and abs(fix.yaw_rad) < 0.08


def test_a_fall_is_a_crash_in_the_truth() -> None:
    """Motors cut at 2 m: the touchdown is faster than the model's 0.5 m/s, so a crash, at
    most the free-fall speed sqrt(2 g h) = 6.26 m/s (the decaying rotors only slow it)."""
    sim = node(scenario(quad(1, 5.0, 5.0, 2.0)))
    out = run(sim, 100, {1: 0.0})
    truth = [m for m in out if isinstance(m, Truth)][-1]
    assert len(truth.crashes) == 1
    crash = truth.crashes[0]
    assert 0.5 < crash.touchdown_speed_mps <= math.sqrt(2 * G_MPS2 * 2.0) + 1e-6
    assert truth.vehicles[0].crashed and truth.vehicles[0].z_m == 0.0


@pytest.mark.parametrize(("z_m", "contacts"), [(1.0, 0), (0.0, 1)])
def test_vehicle_contacts_are_judged_in_3d(z_m: float, contacts: int) -> None:
    """A quadrotor right above a ground robot: clear at 1 m (cylinders 0.05 + 0.075 m half
    heights), a contact when both sit on the floor."""
    s = scenario(ground(1, 5.0, 5.0) + quad(2, 5.2, 5.0, z_m))
    sim = node(s)
    out = run(sim, 5, {2: HOVER_RADPS if z_m else 0.0})
    assert [m for m in out if isinstance(m, Truth)][-1].vehicle_contact_count == contacts


@pytest.mark.parametrize(("z_m", "collisions"), [(1.5, 0), (0.5, 1)])
def test_a_quadrotor_above_a_building_is_clear(z_m: float, collisions: int) -> None:
    """Over a 1 m tall building: clear at 1.5 m, in collision at 0.5 m."""
    box = "{ xmin_m = 4.0, ymin_m = 4.0, xmax_m = 6.0, ymax_m = 6.0, height_m = 1.0 }"
    sim = node(scenario(quad(1, 5.0, 5.0, z_m), box))
    out = run(sim, 5, {1: HOVER_RADPS})
    assert [m for m in out if isinstance(m, Truth)][-1].collisions == collisions
