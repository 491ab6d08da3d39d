"""Tracking with the whole onboard stack (Kalman filter, pure pursuit, PI wheels) on the
simulated robot: an L-shaped and a zig-zag path are followed without entering the inflated
obstacles, and the true cross-track error stays under a stated bound.

The carrot guard keeps the ESTIMATED pose out of inflated cells; the true pose can differ by
the estimation error, so the true clearance to every obstacle is checked against the
inflation radius less ESTIMATION_ALLOWANCE_M (a cell-level check on the truth, as first
written, failed once in 6 runs by 0.07 mm at a cell edge once the filter learned the radii)."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from messages.command import GoTo
from messages.header import Header
from messages.scenario import Scenario
from messages.validate import distance_to_box_m
from messages.vehicle import Mode
from tests.agent.loop import Loop

CROSS_TRACK_BOUND_M = 0.15  # measured here: at most 0.12 m (the outward bulge after a corner)
ESTIMATION_ALLOWANCE_M = 0.02  # the estimate is within ~1 cm of the truth here
H = Header(stamp_ns=0, sender="central/0", seq=0)


def _world(
    obstacles: list[tuple[float, float, float, float]],
    width: float,
    height: float,
    start: tuple[float, float],
) -> Scenario:
    boxes = [{"xmin_m": a, "ymin_m": b, "xmax_m": c, "ymax_m": d} for a, b, c, d in obstacles]
    return msgspec.convert(
        {
            "name": "tracking",
            "map": {"width_m": width, "height_m": height, "cell_m": 0.1, "obstacles": boxes},
            "vehicles": [{"id": 1, "x_m": start[0], "y_m": start[1], "yaw_rad": 0.0}],
        },
        Scenario,
    )


CASES = {
    # along the bottom corridor, then up the right-hand one
    "L": (_world([(0.0, 1.0, 5.0, 5.0)], 6.0, 5.0, (0.5, 0.5)), (5.5, 4.5)),
    # over, under and over three walls
    "zigzag": (
        _world(
            [(1.5, 0.0, 1.8, 2.0), (3.5, 1.0, 3.8, 3.0), (5.5, 0.0, 5.8, 2.0)], 8.0, 3.0, (0.5, 0.5)
        ),
        (7.5, 0.5),
    ),
}


def _distance_to_polyline(point: np.ndarray, path: np.ndarray) -> float:
    a, b = path[:-1], path[1:]
    ab = b - a
    t = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    return float(np.min(np.hypot(*(point - (a + t[:, None] * ab)).T)))


@pytest.mark.parametrize("seed", [1, 2, 3])
@pytest.mark.parametrize("name", CASES)
def test_stays_out_of_the_inflated_obstacles(name: str, seed: int) -> None:
    scenario, goal = CASES[name]
    loop = Loop(scenario, seed)
    loop.extra = [
        GoTo(header=H, vehicle_id=1, command_id=1, target_id="T", x_m=goal[0], y_m=goal[1])
    ]
    loop.step()
    path = loop.agent.path_xy.copy()
    headings = np.arctan2(*np.diff(path, axis=0).T[::-1])
    assert np.ptp(headings) > (2.0 if name == "zigzag" else 1.0)  # the path really turns
    boxes = scenario.map.obstacles
    allowed_m = loop.agent.inflation_m - ESTIMATION_ALLOWANCE_M
    worst_m, entered = 0.0, []
    while loop.agent.mode != Mode.ARRIVED and loop.sim.time_s < 90.0:
        loop.step()
        x, y = loop.true_xy()
        clearance_m = min(distance_to_box_m(x, y, box) for box in boxes)
        if clearance_m < allowed_m:
            entered.append((round(loop.sim.time_s, 2), x, y, clearance_m))
        worst_m = max(worst_m, _distance_to_polyline(np.array([x, y]), path))
    assert loop.agent.mode == Mode.ARRIVED
    assert math.dist(loop.true_xy(), goal) < 0.06
    assert entered == []
    assert worst_m <= CROSS_TRACK_BOUND_M
    assert loop.sim.truth().collisions == 0
