"""The timed carrot: a vehicle covers its path in the time it is given (paper Fig. 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agent.control.pi import PIGains, WheelSpeedController
from agent.guidance.pure_pursuit import PathTracker, PursuitParams, min_travel_time_s
from sim.vehicles.diffdrive import DiffDriveParams, DiffDriveState, body_to_wheels, step

PARAMS = PursuitParams()
VEHICLE = DiffDriveParams()
DT_S = 0.05


def drive(
    points: list[tuple[float, float]],
    start_s: float,
    arrive_s: float | None,
    yaw_rad: float = 0.0,
    limit_s: float = 120.0,
) -> tuple[float | None, float]:
    """Closed loop with PI wheel control and motors; (arrival time, worst cross-track m)."""
    tracker = PathTracker(np.array(points, dtype=float), PARAMS)
    if arrive_s is not None:
        tracker.schedule(start_s, arrive_s)
    state = DiffDriveState(points[0][0], points[0][1], yaw_rad)
    wheels = WheelSpeedController(PIGains(), VEHICLE.max_wheel_speed_radps)
    now, worst = start_s, 0.0
    while now < limit_s:
        out = tracker.update(state.x_m, state.y_m, state.yaw_rad, now)
        worst = max(worst, out.cross_track_m)
        if out.arrived:
            return now, worst
        left, right = body_to_wheels(
            out.speed_mps, out.turn_rate_radps, VEHICLE.wheel_radius_m, VEHICLE.axle_length_m
        )
        duty = wheels.update(left, right, state.wheel_left_radps, state.wheel_right_radps, DT_S)
        for _ in range(4):
            state = step(state, VEHICLE, *duty, DT_S / 4)
        now += DT_S
    return None, worst


PATHS = {
    "short": [(0.0, 0.0), (1.0, 0.0)],
    "straight": [(0.0, 0.0), (4.0, 0.0)],
    "L": [(0.0, 0.0), (2.5, 0.0), (2.5, 2.0)],
    "zigzag": [(0.0, 0.0), (1.0, 1.0), (2.0, 0.0), (3.0, 1.0), (4.0, 0.0)],
}


@pytest.mark.parametrize("name", PATHS)
@pytest.mark.parametrize("slack", [1.0, 1.5, 3.0])
def test_arrives_on_time(name: str, slack: float) -> None:
    points = PATHS[name]
    length = sum(math.dist(a, b) for a, b in zip(points, points[1:], strict=False))
    duration = slack * min_travel_time_s(length, 0.0, PARAMS)
    arrived, _ = drive(points, 10.0, 10.0 + duration)
    assert arrived is not None
    assert arrived == pytest.approx(10.0 + duration, abs=0.15)


def test_units_on_different_paths_arrive_together() -> None:
    lengths = {
        n: sum(math.dist(a, b) for a, b in zip(p, p[1:], strict=False)) for n, p in PATHS.items()
    }
    tau = max(min_travel_time_s(length, 0.0, PARAMS) for length in lengths.values())
    arrivals = [drive(p, 0.0, tau)[0] for p in PATHS.values()]
    assert all(a is not None for a in arrivals)
    assert max(arrivals) - min(arrivals) <= 0.1  # type: ignore[operator]


def test_an_initial_turn_is_inside_the_minimum_time() -> None:
    points = PATHS["straight"]
    duration = min_travel_time_s(4.0, math.pi, PARAMS)
    arrived, _ = drive(points, 0.0, duration, yaw_rad=math.pi)  # facing away from the path
    assert arrived is not None and arrived == pytest.approx(duration, abs=0.2)


def test_an_impossible_time_arrives_as_early_as_it_can() -> None:
    untimed, _ = drive(PATHS["straight"], 0.0, None)
    rushed, _ = drive(PATHS["straight"], 0.0, 1.0)
    assert untimed is not None and rushed is not None
    assert rushed > 1.0 and rushed == pytest.approx(untimed, abs=1.5)


def test_timed_carrot_keeps_to_the_path() -> None:
    _, worst = drive(PATHS["zigzag"], 0.0, 3.0 * min_travel_time_s(5.66, 0.0, PARAMS))
    assert worst < 0.1


def test_schedule_must_end_after_it_starts() -> None:
    tracker = PathTracker(np.array(PATHS["straight"]), PARAMS)
    with pytest.raises(ValueError):
        tracker.schedule(5.0, 5.0)
    with pytest.raises(ValueError):
        tracker.schedule(0.0, math.nan)


def test_the_timetable_starts_at_rest_and_ends_at_the_arrival_circle() -> None:
    tracker = PathTracker(np.array(PATHS["straight"]), PARAMS)
    tracker.schedule(0.0, 10.0)
    s0, v0 = tracker.reference(0.0)
    s1, v1 = tracker.reference(10.0)
    assert (s0, v0) == (0.0, 0.0)
    assert s1 == pytest.approx(4.0 - PARAMS.arrive_tolerance_m) and v1 == 0.0
    samples = [tracker.reference(t)[0] for t in np.linspace(0, 10, 101)]
    assert all(b >= a for a, b in zip(samples, samples[1:], strict=False))
