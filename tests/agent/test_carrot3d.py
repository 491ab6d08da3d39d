"""The 3D carrot (agent/guidance/carrot3d.py) on its own: the speed profile against its closed
form, the corner and climb limits, the leash, and arrival."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agent.guidance.carrot3d import Carrot3D, Carrot3DParams

DT_S = 0.01
PARAMS = Carrot3DParams(max_speed_mps=1.0, max_climb_mps=0.5, decel_mps2=0.5, look_ahead_m=5.0)


def ride(carrot: Carrot3D, max_steps: int = 100_000) -> tuple[np.ndarray, np.ndarray, int]:
    """A vehicle sitting exactly on the carrot: (carrot points (N, 3), speeds (N,), steps to
    arrival)."""
    here, points, speeds = carrot.points[0].copy(), [], []
    for k in range(max_steps):
        out = carrot.step(here, float(np.linalg.norm(speeds[-1] if speeds else 0.0)), DT_S)
        here = np.array(out.carrot_m)
        points.append(here)
        speeds.append(np.linalg.norm(out.velocity_mps))
        if out.arrived:
            return np.array(points), np.array(speeds), k + 1
    raise AssertionError("never arrived")


def test_straight_leg_takes_the_closed_form_time() -> None:
    """A 10 m level leg from rest: speeding up at a to v (v / a s over v^2 / (2 a)), full
    speed, then the stopping profile v = sqrt(2 a d) from d0 = v^2 / (2 a), which takes v / a:
    T = L / v + v / a = 12 s. The discretisation (10 ms steps) is within 10 ticks."""
    carrot = Carrot3D(PARAMS, np.array([[0.0, 0.0, 2.0], [10.0, 0.0, 2.0]]))
    _, speeds, steps = ride(carrot)
    v, a, length = 1.0, 0.5, 10.0
    expected_s = length / v + v / a
    assert abs(steps * DT_S - expected_s) < 0.1
    assert speeds.max() <= v + 1e-9


def test_climb_is_limited_to_its_vertical_speed() -> None:
    """A 45 degree climb: the vertical part of the speed never exceeds max_climb_mps, so the
    speed along the path is at most 0.5 / sin 45 = 0.71 m/s."""
    carrot = Carrot3D(PARAMS, np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 3.0]]))
    points, _, _ = ride(carrot)
    vertical = np.diff(points[:, 2]) / DT_S
    assert vertical.max() <= 0.5 + 1e-6


@pytest.mark.parametrize("turn_deg", [45.0, 90.0, 135.0])
def test_corner_speed_bounds_the_velocity_jump(turn_deg: float) -> None:
    """Through a corner the path velocity jumps by 2 v sin(turn / 2): at the vertex it is at
    most corner_dv_mps (0.1 m/s), so v there <= 0.1 / (2 sin(turn / 2))."""
    turn = math.radians(turn_deg)
    corner = np.array([5.0, 0.0, 2.0])
    after = corner + 5.0 * np.array([math.cos(turn), math.sin(turn), 0.0])
    carrot = Carrot3D(PARAMS, np.array([[0.0, 0.0, 2.0], corner, after]))
    points, speeds, _ = ride(carrot)
    at_vertex = int(np.argmin(np.linalg.norm(points - corner, axis=1)))
    bound = 0.1 / (2.0 * math.sin(turn / 2.0))
    # the tick that crosses the vertex moves at most a tick's acceleration above the bound
    assert speeds[at_vertex] <= bound + 2 * PARAMS.decel_mps2 * DT_S


def test_the_carrot_waits_for_a_vehicle_that_lags() -> None:
    """A vehicle that does not move: the carrot stops look_ahead_m down the path."""
    params = Carrot3DParams(look_ahead_m=0.3)
    carrot = Carrot3D(params, np.array([[0.0, 0.0, 2.0], [10.0, 0.0, 2.0]]))
    for _ in range(500):
        out = carrot.step(np.array([0.0, 0.0, 2.0]), 0.0, DT_S)
    assert out.carrot_m[0] == pytest.approx(0.3, abs=1e-9)
    assert not out.arrived


def test_arrival_needs_the_goal_the_tolerance_and_a_slow_vehicle() -> None:
    params = Carrot3DParams(arrival_tolerance_m=0.05, arrival_speed_mps=0.1, look_ahead_m=1.0)
    goal = np.array([1.0, 0.0, 2.0])
    carrot = Carrot3D(params, np.array([[0.0, 0.0, 2.0], goal]))
    for _ in range(1000):
        carrot.step(goal, 0.0, DT_S)  # the vehicle is already there: the carrot catches up
    assert carrot.step(goal + [0.06, 0.0, 0.0], 0.0, DT_S).arrived is False  # too far
    assert carrot.step(goal + [0.0, 0.0, 0.04], 0.2, DT_S).arrived is False  # too fast
    assert carrot.step(goal + [0.0, 0.0, 0.04], 0.05, DT_S).arrived is True
