"""The avoid stage's last-resort brake for a differential drive (agent/pipeline/avoid.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agent.avoidance import Neighbour
from agent.pipeline.avoid import brake_speed_mps

R, MARGIN, LOOKAHEAD = 0.09, 0.03, 0.3
GUARD = 2 * R + MARGIN


def parked(x: float, y: float) -> Neighbour:
    return Neighbour(
        vehicle_id=2, position_m=np.array([x, y]), velocity_mps=np.zeros(2), stamp_s=0.0
    )


def enters_guard(speed: float, yaw: float, other: tuple[float, float]) -> bool:
    """The oracle: sample the straight line driven for LOOKAHEAD s at `speed`, 1000 points,
    and say whether any is closer than the guard radius to the neighbour."""
    t = np.linspace(0.0, LOOKAHEAD, 1001)
    xs, ys = speed * t * math.cos(yaw), speed * t * math.sin(yaw)
    start = math.hypot(*other)
    inside = np.hypot(xs - other[0], ys - other[1]) < min(GUARD, start) - 1e-9
    return bool(inside.any())


@pytest.mark.parametrize("seed", range(40))
def test_the_capped_speed_keeps_the_line_out_of_the_guard_circle(seed: int) -> None:
    rng = np.random.default_rng(seed)
    other = tuple(rng.uniform(-0.6, 0.6, 2))
    if math.hypot(*other) < GUARD:  # the brake guards entry, not a start already inside
        other = tuple(np.array(other) * (GUARD + 0.01) / math.hypot(*other))
    yaw = float(rng.uniform(-math.pi, math.pi))
    asked = 0.35
    allowed = brake_speed_mps((0.0, 0.0), yaw, asked, R, (parked(*other),), 0.0, MARGIN, LOOKAHEAD)
    assert 0.0 <= allowed <= asked
    assert not enters_guard(allowed, yaw, other)
    if allowed < asked:  # capped: a little faster would enter (the cap is not too strict)
        assert enters_guard(allowed + 0.01, yaw, other)


def test_straight_ahead_the_cap_is_the_gap_over_the_lookahead() -> None:
    allowed = brake_speed_mps((0.0, 0.0), 0.0, 0.35, R, (parked(0.3, 0.0),), 0.0, MARGIN, 0.3)
    assert allowed == pytest.approx((0.3 - GUARD) / 0.3)


def test_behind_beside_and_passing_outside_are_not_capped() -> None:
    for other in [(-0.25, 0.0), (0.0, 0.25), (0.5, GUARD + 0.01)]:
        neighbours = (parked(*other),)
        assert brake_speed_mps((0.0, 0.0), 0.0, 0.35, R, neighbours, 0.0, MARGIN, 0.3) == 0.35


def test_a_neighbour_coming_closer_is_taken_where_it_will_be() -> None:
    """Its state is 0.5 s old and it drove toward us: its extrapolated position counts."""
    coming = Neighbour(
        vehicle_id=2,
        position_m=np.array([0.6, 0.0]),
        velocity_mps=np.array([-0.6, 0.0]),
        stamp_s=0.0,
    )
    allowed = brake_speed_mps((0.0, 0.0), 0.0, 0.35, R, (coming,), 0.5, MARGIN, 0.3)
    assert allowed == pytest.approx((0.3 - GUARD) / 0.3)  # at x = 0.3 now, not 0.6
