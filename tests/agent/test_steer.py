"""Steering toward a moved carrot: the pure-pursuit arc through it."""

from __future__ import annotations

import math

import pytest

from agent.guidance.pure_pursuit import PursuitParams
from agent.guidance.steer import steer_to

P = PursuitParams()


def test_straight_ahead_drives_straight_at_the_asked_speed() -> None:
    assert steer_to(0.0, 0.0, 0.0, (0.3, 0.0), 0.2, P) == (0.2, 0.0)


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_the_arc_passes_through_the_carrot(side: float) -> None:
    carrot = (0.3, side * 0.1)
    speed, turn = steer_to(0.0, 0.0, 0.0, carrot, 0.2, P)
    radius = speed / turn  # signed: > 0 turns left
    # the circle tangent to the heading at the origin, centre (0, radius), holds the carrot
    assert math.hypot(carrot[0], carrot[1] - radius) == pytest.approx(abs(radius))
    assert math.copysign(1.0, turn) == side


def test_a_carrot_behind_turns_in_place_and_the_limits_hold() -> None:
    speed, turn = steer_to(0.0, 0.0, 0.0, (-0.3, 0.01), 0.3, P)
    assert speed == 0.0 and 0 < turn <= P.max_turn_rate_radps
    speed, turn = steer_to(0.0, 0.0, 0.0, (0.05, 0.04), 0.35, P)  # tight: speed gives way
    assert abs(turn) == pytest.approx(P.max_turn_rate_radps)
    assert speed <= 0.35 and speed * 2 * math.sin(math.atan2(0.04, 0.05)) / math.hypot(
        0.05, 0.04
    ) == pytest.approx(turn)
