"""Closed-loop tests of the pure-pursuit tracker on the simulated differential-drive vehicle."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest

from agent.guidance.pure_pursuit import GuidanceOutput, PathTracker, PursuitParams
from sim.vehicles.diffdrive import DiffDriveParams, DiffDriveState, body_to_wheels, step

DT_S = 0.02
MOTOR_SUBSTEPS = 4
PARAMS = PursuitParams()
VEHICLE = DiffDriveParams()
# Cross-track bounds: the straight path starts 1 cm off the line and 0.1 rad off heading;
# on the L the carrot cuts the 90 degree corner.
MAX_CROSS_TRACK_STRAIGHT_M = 0.02
MAX_CROSS_TRACK_L_CORNER_M = 0.10
# After "arrived" the motors spin down (time constant 50 ms) and coast a few millimetres.
COAST_M = 0.005
# Numerical slack on "remaining never increases", metres.
PROGRESS_SLACK_M = 1e-9


@dataclass
class Run:
    outputs: list[GuidanceOutput]
    final: DiffDriveState


def _closed_loop(
    points: list[tuple[float, float]], start: DiffDriveState, duration_s: float
) -> Run:
    """Guidance at 50 Hz; ideal wheel commands through the first-order motors."""
    tracker = PathTracker(np.array(points), PARAMS)
    state = start
    outputs = []
    for _ in range(round(duration_s / DT_S)):
        out = tracker.update(state.x_m, state.y_m, state.yaw_rad)
        outputs.append(out)
        left, right = body_to_wheels(
            out.speed_mps, out.turn_rate_radps, VEHICLE.wheel_radius_m, VEHICLE.axle_length_m
        )
        duty_left = left / VEHICLE.max_wheel_speed_radps
        duty_right = right / VEHICLE.max_wheel_speed_radps
        for _ in range(MOTOR_SUBSTEPS):
            state = step(state, VEHICLE, duty_left, duty_right, DT_S / MOTOR_SUBSTEPS)
    return Run(outputs, state)


def _check_run(run: Run, goal: tuple[float, float], max_cross_track_m: float) -> None:
    arrived = [out.arrived for out in run.outputs]
    assert any(arrived), "never arrived"
    first = arrived.index(True)
    assert all(arrived[first:]), "arrival must latch"
    assert all(o.speed_mps == 0.0 and o.turn_rate_radps == 0.0 for o in run.outputs[first:])
    assert math.dist((run.final.x_m, run.final.y_m), goal) <= PARAMS.arrive_tolerance_m + COAST_M
    assert max(o.cross_track_m for o in run.outputs) <= max_cross_track_m
    remaining = np.array([o.remaining_m for o in run.outputs])
    assert np.all(np.diff(remaining) <= PROGRESS_SLACK_M), "went backwards along the path"
    assert all(o.speed_mps <= PARAMS.max_speed_mps + 1e-12 for o in run.outputs)
    assert all(abs(o.turn_rate_radps) <= PARAMS.max_turn_rate_radps + 1e-12 for o in run.outputs)


def test_straight_path() -> None:
    run = _closed_loop([(0.0, 0.0), (2.0, 0.0)], DiffDriveState(0.0, 0.01, 0.1), duration_s=9.0)
    _check_run(run, (2.0, 0.0), MAX_CROSS_TRACK_STRAIGHT_M)
    assert run.outputs[0].remaining_m == pytest.approx(2.0)
    assert max(o.speed_mps for o in run.outputs) == pytest.approx(PARAMS.max_speed_mps)


def test_l_shaped_path() -> None:
    points = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)]
    run = _closed_loop(points, DiffDriveState(0.0, 0.0, 0.0), duration_s=9.0)
    _check_run(run, (1.0, 1.0), MAX_CROSS_TRACK_L_CORNER_M)
    # The carrot does cut the corner (the run is not trivially on the path).
    assert max(o.cross_track_m for o in run.outputs) > 0.01


def test_turns_in_place_towards_a_path_behind() -> None:
    tracker = PathTracker(np.array([(0.0, 0.0), (1.0, 0.0)]), PARAMS)
    out = tracker.update(0.0, 0.0, math.pi)  # facing away from the path
    assert out.speed_mps == 0.0
    assert abs(out.turn_rate_radps) == PARAMS.max_turn_rate_radps


def test_doubling_back_is_followed_in_order() -> None:
    # Out along y = 0 and back along y = 0.2: the return leg is nearer to the vehicle, but
    # progress must stay on the outbound leg.
    points = np.array([(0.0, 0.0), (1.0, 0.0), (1.0, 0.2), (0.0, 0.2)])
    tracker = PathTracker(points, PARAMS)
    first = tracker.update(0.1, 0.12, 0.0)
    assert first.remaining_m == pytest.approx(tracker.length_m - 0.1)
    assert first.carrot_xy == pytest.approx((0.4, 0.0))
    assert first.cross_track_m == pytest.approx(0.12)


def test_projection_never_jumps_back_more_than_a_lookahead() -> None:
    tracker = PathTracker(np.array([(0.0, 0.0), (2.0, 0.0)]), PARAMS)
    # Progress also advances at most two lookaheads per update.
    assert tracker.update(1.0, 0.0, 0.0).remaining_m == pytest.approx(2.0 - 2 * PARAMS.lookahead_m)
    assert tracker.update(1.0, 0.0, 0.0).remaining_m == pytest.approx(1.0)
    pushed_back = tracker.update(0.2, 0.0, 0.0)  # e.g. a bad position fix far behind
    assert pushed_back.remaining_m == pytest.approx(1.0 + PARAMS.lookahead_m)
    assert pushed_back.cross_track_m == pytest.approx(1.0 - PARAMS.lookahead_m - 0.2)


def test_loop_ending_at_its_start_is_not_arrived_at_the_start() -> None:
    points = np.array([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 0.0)])
    out = PathTracker(points, PARAMS).update(0.0, 0.0, 0.0)
    assert not out.arrived and out.speed_mps > 0.0


def test_single_point_path() -> None:
    tracker = PathTracker(np.array([(0.5, 0.0)]), PARAMS)
    assert tracker.length_m == 0.0
    out = tracker.update(0.0, 0.0, 0.0)
    assert out.carrot_xy == (0.5, 0.0) and out.speed_mps > 0.0 and not out.arrived
    assert tracker.update(0.49, 0.0, 0.0).arrived
