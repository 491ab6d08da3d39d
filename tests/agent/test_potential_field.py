"""Oriented potential field (eq. 5-8): eq. 8's signs, the side it turns to, the head-on guard,
and a closed loop that drives a robot at a wall behind which its target waits.

Closed loop: unicycle with eq. 8's wheels, v = (V_L + V_R) / 2, w = (V_R - V_L) / AXLE_M,
wheels limited to V_MAX (the scenario robots: 15 rad/s x 0.03 m), Euler steps of DT_S."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agent.guidance.follow import FollowParams, follow_terms
from agent.guidance.potential_field import (
    FieldParams,
    k_obst_mps,
    potential,
    repulsors,
    velocity_setpoint,
    wheel_speeds_mps,
)

AXLE_M = 0.15
V_MAX = 0.45
DT_S = 0.002
WALL = np.array([[3.0, -3.0, 3.4, 3.0]])


def test_eq8_signs() -> None:
    left, right = wheel_speeds_mps(0.3, 0.1, 0.0)
    assert (left, right) == pytest.approx((0.2, 0.4))  # K_Hphi > 0: right wheel faster, left turn
    left, right = wheel_speeds_mps(0.3, 0.0, 0.1)
    assert (left, right) == pytest.approx((0.4, 0.2))  # K_obst > 0: turn right
    left, right = wheel_speeds_mps(0.3, 0.1, 0.1)
    assert left == right == pytest.approx(0.3)  # they cancel
    # Under a limit the turn keeps priority: a saturated turn leaves no forward speed.
    assert wheel_speeds_mps(0.3, 5.0, 0.0, max_wheel_mps=0.45) == pytest.approx((-0.45, 0.45))
    vx, vy, yaw_rate = velocity_setpoint((0.2, 0.4), math.pi / 2, AXLE_M)
    assert (vx, vy, yaw_rate) == pytest.approx((0.0, 0.3, 0.2 / AXLE_M))


def test_potential_matches_eq5() -> None:
    params = FieldParams(d0_m=1.0, gamma=2.0, beta=2.0)
    assert potential(0.5, params) == pytest.approx(0.5 * 2.0 * (2.0 - 1.0) ** 2)
    assert potential(1.0, params) == 0.0 and potential(3.0, params) == 0.0
    # The d -> 0 guard: finite at 0, equal to the value at min_distance_m.
    assert potential(0.0, params) == potential(params.min_distance_m, params) < math.inf


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_it_turns_away_from_an_obstacle_ahead_on_one_side(side: float) -> None:
    # A box whose nearest point is 0.5 m ahead and 0.2 m to the left (side=1) or right.
    box = np.array(
        [
            [
                0.5,
                side * 0.2 - (0.5 if side < 0 else 0.0),
                1.0,
                side * 0.2 + (0.5 if side > 0 else 0.0),
            ]
        ]
    )
    k = k_obst_mps((0.0, 0.0, 0.0), box, [], FieldParams())
    assert np.sign(k) == side  # obstacle left -> K_obst > 0 -> turn right, and vice versa


def test_head_on_guard_and_vehicles_pass_right() -> None:
    params = FieldParams()
    # Dead ahead, off-centre box: centre to the left -> go right (alpha_rep = +min_alpha).
    box = np.array([[0.5, -0.5, 1.0, 1.5]])
    (r,) = repulsors((0.0, 0.0, 0.0), box, [], params)
    assert r.alpha_rep_rad == pytest.approx(params.min_alpha_rad)
    assert math.isfinite(r.k_obst_mps) and r.k_obst_mps > 0
    # Two vehicles head-on: each is turned to its right.
    k_a = k_obst_mps((0.0, 0.0, 0.0), np.zeros((0, 4)), [(0.6, 0.0)], params)
    k_b = k_obst_mps((0.6, 0.0, math.pi), np.zeros((0, 4)), [(0.0, 0.0)], params)
    assert k_a > 0 and k_b > 0
    # Inside a box (d = 0): finite, pushed out from the centre.
    (inside,) = repulsors((3.1, 0.5, 0.0), WALL, [], params)
    assert inside.distance_m == 0.0 and math.isfinite(inside.k_obst_mps)


def _drive(pose, target, field: FieldParams | None, t_end_s: float) -> float:
    """Closest distance (m) to WALL over a run; the target waits behind the wall."""
    x, y, yaw = pose
    follow = FollowParams(d_trail_m=0.5)
    closest = math.inf
    for _ in range(round(t_end_s / DT_S)):
        terms = follow_terms((x, y, yaw), target, 0.0, follow)
        k_obst = 0.0 if field is None else k_obst_mps((x, y, yaw), WALL, [], field)
        left, right = wheel_speeds_mps(terms.k_hd_mps, terms.k_hphi_mps, k_obst, V_MAX)
        v, w = 0.5 * (left + right), (right - left) / AXLE_M
        x, y, yaw = x + v * math.cos(yaw) * DT_S, y + v * math.sin(yaw) * DT_S, yaw + w * DT_S
        nx, ny = min(max(x, 3.0), 3.4), min(max(y, -3.0), 3.0)
        closest = min(closest, math.hypot(x - nx, y - ny))
    return closest


# Bound: the net turn term saturates the wheels (and the advance stops) wherever
# |K_obst| >= |K_Hphi| + V_MAX. |K_obst| >= k_obst U(d) / pi (|alpha_rep| <= pi) and
# |K_Hphi| <= k_Hphi pi, so the advance stops inside the d* where
# k_obst U(d*) / pi = k_Hphi pi + V_MAX; from outside d* one step moves at most V_MAX DT_S.
def _no_advance_distance(field: FieldParams) -> float:
    k_hphi = FollowParams().k_hphi_mps_per_rad
    u_star = (k_hphi * math.pi + V_MAX) * math.pi / field.k_obst
    inv = (2.0 * u_star / field.gamma) ** (1.0 / field.beta) + 1.0 / field.d0_m
    return 1.0 / inv


@pytest.mark.parametrize(
    "pose",
    [(0.0, 0.0, 0.0), (0.0, 0.5, 0.3), (1.0, -2.0, 0.8), (0.5, 2.5, -0.2)],
)
def test_driven_at_a_wall_it_never_comes_closer_than_the_bound(pose) -> None:
    field = FieldParams()
    bound = _no_advance_distance(field) - V_MAX * DT_S
    assert _drive(pose, (5.0, 0.0), field, 12.0) >= bound
    # Without the field the same run goes into the wall: the field is what keeps it out.
    assert _drive(pose, (5.0, 0.0), None, 12.0) == 0.0
