"""The wall shield (agent/guidance/shield.py) against the sim's own contact rule: a robot
driven straight at a wall, with actuation lagging several ticks as an overloaded agent's does,
stops short of it, measured on the sim's true pose (sim/world.py, the contact test of every
physics sub-step); along and away from the wall it is not limited."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from agent.guidance.shield import ShieldParams, WallShield
from messages.scenario import Scenario
from sim.vehicles.diffdrive import DiffDriveParams, DiffDriveState, step
from sim.world import World

BODY_M = 0.09
SCENARIO = msgspec.convert(
    {
        "name": "wall",
        "map": {
            "width_m": 6.0,
            "height_m": 4.0,
            "obstacles": [{"xmin_m": 4.0, "ymin_m": 0.0, "xmax_m": 5.0, "ymax_m": 4.0}],
        },
        "vehicles": [{"id": 1, "x_m": 1.0, "y_m": 2.0}],
    },
    Scenario,
)


def test_clearance_is_the_distance_from_the_body_surface() -> None:
    shield = WallShield(SCENARIO.map, BODY_M)
    assert shield.clearance_m(3.0, 2.0) == pytest.approx(1.0 - BODY_M)
    assert shield.clearance_m(3.0, 0.05) == pytest.approx(0.05 - BODY_M)  # the map's edge
    assert shield.clearance_m(3.0, 2.0, [(3.2, 2.0)]) == pytest.approx(0.2 - BODY_M)  # a hit


def test_speed_is_kept_away_from_walls_and_along_them() -> None:
    shield = WallShield(SCENARIO.map, BODY_M)
    assert shield.speed_mps((2.0, 2.0, 0.0), 0.3) == 0.3  # far
    assert shield.speed_mps((3.85, 2.0, math.pi / 2), 0.3) == 0.3  # along the wall
    assert shield.speed_mps((3.85, 2.0, math.pi), 0.3) == 0.3  # away from it
    assert shield.speed_mps((3.85, 2.0, 0.0), -0.3) == 0.3 * -1  # backing away
    # 6 cm clear, toward the wall: what reaches the 4 cm margin over the 0.5 s horizon
    assert shield.speed_mps((3.85, 2.0, 0.0), 0.3) == pytest.approx(0.02 / 0.5)
    assert shield.speed_mps((3.88, 2.0, 0.0), 0.3) == 0.0  # inside the margin, toward it


def test_an_arc_that_turns_into_the_wall_is_slowed_one_that_turns_away_is_not() -> None:
    """Along the wall (6 cm clear, the wall on its right): straight ahead keeps the clearance,
    but a right turn curves the body into the block within the horizon."""
    shield = WallShield(SCENARIO.map, BODY_M)
    along = (3.85, 2.0, math.pi / 2)
    assert shield.speed_mps(along, 0.3, turn_rate_radps=-1.0) < 0.3
    assert shield.speed_mps(along, 0.3, turn_rate_radps=1.0) == 0.3


def _duty(gain: float, setpoint_radps: float, measured_radps: float) -> float:
    duty = gain * (setpoint_radps - measured_radps) / 100 + setpoint_radps / 40
    return float(np.clip(duty, -1.0, 1.0))


@pytest.mark.parametrize("lag_ticks", [0, 3, 8])
def test_a_robot_driven_at_the_wall_with_late_actuation_never_touches_it(lag_ticks: int) -> None:
    """Pure pursuit at full speed toward a point inside the block; each duty reaches the
    wheels lag_ticks ticks late (the overloaded agent). The sim's world says whether the body
    touches the block at any sub-step."""
    params, world = DiffDriveParams(), World(SCENARIO.map)
    shield = WallShield(SCENARIO.map, params.body_radius_m, ShieldParams())
    state = DiffDriveState(x_m=3.0, y_m=2.0, yaw_rad=0.0)
    dt, substeps, gain = 0.05, 10, 4.0
    wanted = [(0.0, 0.0)] * (lag_ticks + 1)
    touched, limited = False, 0
    for _ in range(200):  # 10 s
        speed = shield.speed_mps((state.x_m, state.y_m, state.yaw_rad), 0.35)
        limited += speed < 0.35
        # wheel speed setpoints for (speed, 0), as duties through a P loop on the wheels
        setpoint = speed / params.wheel_radius_m
        wanted.append((setpoint, setpoint))
        left, right = wanted.pop(0)
        for _ in range(substeps):
            duty_l = _duty(gain, left, state.wheel_left_radps)
            duty_r = _duty(gain, right, state.wheel_right_radps)
            state = step(state, params, duty_l, duty_r, dt / substeps)
            touched |= world.in_collision(state.x_m, state.y_m, params.body_radius_m)
    assert limited > 0  # it did come up against the wall
    assert not touched, (state.x_m, lag_ticks)
    assert state.x_m > 4.0 - params.body_radius_m - 0.3  # and got close: not stopped far off
