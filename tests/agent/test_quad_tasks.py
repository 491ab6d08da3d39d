"""A quadrotor's trailing law (agent/quad_tasks.py) in closed loop with the test's own point
mass: its velocity follows the setpoint with a first-order lag (the cascade's velocity loop,
about TAU_S), integrated here; the target moves at a constant velocity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agent.pipeline.follow import TargetEstimate
from agent.quad_tasks import (
    CLIMB_FIRST,
    footprint_radius_m,
    trail_params,
    trail_velocity_mps,
)
from messages.scenario_free import DownwardDetectionSpec

DT_S = 0.01
TAU_S = 0.3  # the velocity loop's lag in this model (kp 3-4 /s in the cascade)
CONE = DownwardDetectionSpec(half_angle_deg=40.0)


def estimate(x: float, y: float, vx: float, vy: float) -> TargetEstimate:
    return TargetEstimate(stamp_s=0.0, x_m=x, y_m=y, vx_mps=vx, vy_mps=vy, age_s=0.0)


def fly(
    here: np.ndarray, target_xy: np.ndarray, target_v: np.ndarray, seconds: float, d_trail: float
) -> list[float]:
    """Horizontal distances at every tick."""
    params = trail_params(d_trail, 0.5, 1.0, 0.5, 3.0, CONE)
    velocity = np.zeros(3)
    distances = []
    for _ in range(round(seconds / DT_S)):
        wanted = trail_velocity_mps(here, estimate(*target_xy, *target_v), params)
        velocity += (wanted - velocity) * DT_S / TAU_S
        here = here + velocity * DT_S
        target_xy = target_xy + target_v * DT_S
        distances.append(float(math.dist(here[:2], target_xy)))
    return distances


def test_a_target_driving_away_is_trailed_at_d_trail_inside_the_cone() -> None:
    # Along the axis the law gives dD/dt = -k_hd (D - d_trail) once the velocity loop has
    # caught up: after 40 s at k_hd 0.5 /s the error is far below 1 cm; the lag tau adds a
    # steady error of 0 for a constant target velocity (V_free is fed forward). From 4 m
    # away the follower never gets closer than d_trail less its lag's overshoot (a few cm).
    start, target, v = np.array([0.0, 0.0, 3.0]), np.array([4.0, 0.0]), np.array([0.3, 0.0])
    distances = fly(start, target, v, 40.0, 1.0)
    assert distances[-1] == pytest.approx(1.0, abs=0.01)
    assert min(distances) > 0.9


def test_the_trailing_distance_keeps_the_target_in_the_downward_cone() -> None:
    # d_trail 3 m asked, the footprint at 3 m and 40 deg is 2.52 m in radius: it trails at half
    # of that, so the target stays in view.
    radius_m = footprint_radius_m(3.0, CONE)
    assert radius_m == pytest.approx(3.0 * math.tan(math.radians(40.0)))
    params = trail_params(3.0, 0.5, 1.0, 0.5, 3.0, CONE)
    assert params.d_trail_m == pytest.approx(0.5 * radius_m)
    start, target, v = np.array([0.0, 0.0, 3.0]), np.array([2.0, 1.0]), np.array([0.0, 0.2])
    distances = fly(start, target, v, 40.0, 3.0)
    assert distances[-1] == pytest.approx(0.5 * radius_m, abs=0.01)
    assert max(distances[round(10.0 / DT_S) :]) < radius_m


def test_below_the_climb_height_it_only_climbs_and_speed_is_limited() -> None:
    params = trail_params(1.0, 0.5, 1.0, 0.5, 3.0, CONE)
    low_m = np.array([0.0, 0.0, CLIMB_FIRST * 3.0 - 0.1])
    low = trail_velocity_mps(low_m, estimate(9, 0, 0, 0), params)
    assert low[:2] == pytest.approx([0.0, 0.0]) and low[2] > 0.0
    far = trail_velocity_mps(np.array([0.0, 0.0, 3.0]), estimate(30.0, 40.0, 0, 0), params)
    assert math.hypot(far[0], far[1]) == pytest.approx(1.0)  # max_speed_mps
    assert far[0] / far[1] == pytest.approx(30.0 / 40.0)  # along the axis
    assert far[2] == pytest.approx(0.0)  # at the cruise height
