"""Oriented repulsive potential field for trailing a target among obstacles (paper section
II.C.3, eq. 5-8). It steers around what is near; it does not replace the distributed reactive
collision avoidance (DRCA) between vehicles, which runs after it on the resulting command.

Eq. 5, one obstacle i at distance d_i (m) from the vehicle at q, vicinity d_0 (m)::

    U_i = 1/2 gamma (1/d_i - 1/d_0)^beta   if d_i < d_0,   else 0

Obstacles are the boxes (d_i to the box's nearest point) and the other vehicles (points).
Eq. 6: k_q = sum_i U_i. The paper gives no gamma, beta, d_0; defaults gamma = 1, beta = 2
(the classic squared form), d_0 = 1 m.

Eq. 7, our reading. alpha_q is the direction (rad, world frame) of obstacle i's push on the
vehicle: from its nearest point to the vehicle. alpha_rep is the signed angle, wrapped to
[-pi, pi), from the vehicle's backward heading theta + pi to that push::

    alpha_rep_i = wrap(alpha_q_i - (theta + pi)),   K_obst = sum_i k_obst U_i / alpha_rep_i

A head-on obstacle pushes straight backwards (alpha_rep -> 0, the strongest turn); one abeam
gives |alpha_rep| = pi/2. The paper prints mod(theta + pi, 2 pi) - alpha_q, the opposite sign;
with angles counter-clockwise and eq. 8's V_R - V_L = 2 (K_Hphi - K_obst) that would turn
the vehicle towards the obstacle, so we take the sign that turns it away (the printed form
holds in a clockwise, screen-like frame). With several obstacles each has its own alpha_q,
so eq. 7 is applied per obstacle and the terms summed (linear, like eq. 6).

Orientation (Fig. 5), i.e. on which side to go around: outside a band |alpha_rep| <
min_alpha_rad the sign of alpha_rep decides, and it is self-reinforcing (a vehicle aiming a
little left of head-on is pushed further left). Inside the band the side is the shorter way
around the box: away from the box's centre (if the centre is left of the heading, go right);
a point obstacle (a vehicle) or a dead-centre approach goes right, so two vehicles meeting
head-on both turn right. In the band |alpha_rep| is replaced by min_alpha_rad: that is the
guard of the singularity alpha_rep -> 0. The guard of d -> 0: d is floored at
min_distance_m, and inside a box the push points from the box's centre.

Eq. 8, differential drive: V_L = K_Hd - (K_Hphi - K_obst), V_R = K_Hd + (K_Hphi - K_obst).
With a wheel limit the turn has priority (its term clipped to the limit, the speed term to what
is left), so a strong repulsion stops the advance and turns on the spot. Quadrotor: flown as
the same virtual differential drive of track width axle_m: forward speed (V_L + V_R) / 2
along the heading and yaw rate (V_R - V_L) / axle_m, i.e. a world-frame velocity set point
(v cos theta, v sin theta) and a yaw-rate set point.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from agent.guidance.follow import wrap_angle

# Below this (m) the vehicle and the box's centre coincide and the push has no direction.
_COINCIDENT_M = 1e-12


@dataclass(frozen=True)
class FieldParams:
    """d0_m: vicinity (m, > 0); gamma, beta: eq. 5; k_obst: eq. 7 gain (paper: 100);
    min_distance_m: floor on d (m); min_alpha_rad: band of the head-on guard (rad)."""

    d0_m: float = 1.0
    gamma: float = 1.0
    beta: float = 2.0
    k_obst: float = 100.0
    min_distance_m: float = 0.01
    min_alpha_rad: float = 0.1


@dataclass(frozen=True)
class Repulsor:
    """One obstacle's part: distance_m, push_rad (alpha_q), potential (U_i), alpha_rep_rad
    (after the guard), k_obst_mps (its K_obst term)."""

    distance_m: float
    push_rad: float
    potential: float
    alpha_rep_rad: float
    k_obst_mps: float


def potential(distance_m: float, params: FieldParams) -> float:
    """Eq. 5: U_i for an obstacle at distance_m (floored at min_distance_m)."""
    d = max(distance_m, params.min_distance_m)
    if d >= params.d0_m:
        return 0.0
    return 0.5 * params.gamma * (1.0 / d - 1.0 / params.d0_m) ** params.beta


def _nearest_on_box(x: float, y: float, box: Sequence[float]) -> tuple[float, float]:
    """(distance_m, push_rad) from box (xmin, ymin, xmax, ymax) to the point (x, y); inside
    the box the distance is 0 and the push points from the box's centre."""
    nx, ny = min(max(x, box[0]), box[2]), min(max(y, box[1]), box[3])
    d = math.hypot(x - nx, y - ny)
    if d > 0.0:
        return d, math.atan2(y - ny, x - nx)
    cx, cy = 0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3])
    push = math.atan2(y - cy, x - cx) if math.hypot(x - cx, y - cy) > _COINCIDENT_M else 0.0
    return 0.0, push


def _oriented_alpha(
    pose: tuple[float, float, float],
    push_rad: float,
    centre_xy: tuple[float, float],
    params: FieldParams,
) -> float:
    """alpha_rep with the head-on guard (see the module docstring)."""
    x, y, yaw = pose
    alpha = wrap_angle(push_rad - (yaw + math.pi))
    if abs(alpha) >= params.min_alpha_rad:
        return alpha
    # Inside the band: go around on the side away from the centre; positive = turn right.
    cross = math.cos(yaw) * (centre_xy[1] - y) - math.sin(yaw) * (centre_xy[0] - x)
    side = 1.0 if cross >= 0.0 else -1.0  # centre on the left (or ahead): go right
    return side * params.min_alpha_rad


def repulsors(
    pose: tuple[float, float, float],
    boxes: np.ndarray,
    others_xy: Sequence[tuple[float, float]],
    params: FieldParams,
) -> list[Repulsor]:
    """Every obstacle within d0_m of the vehicle at pose (x_m, y_m, yaw_rad): boxes (N, 4)
    rows (xmin, ymin, xmax, ymax) m, and other vehicles at others_xy (m)."""
    x, y, _ = pose
    found = []
    items: list[tuple[float, float, tuple[float, float]]] = []
    for box in np.asarray(boxes, dtype=float).reshape(-1, 4):
        d, push = _nearest_on_box(x, y, tuple(float(v) for v in box))
        items.append((d, push, (0.5 * (box[0] + box[2]), 0.5 * (box[1] + box[3]))))
    for ox, oy in others_xy:
        d = math.hypot(x - ox, y - oy)
        push = math.atan2(y - oy, x - ox) if d > 0.0 else pose[2] + math.pi
        items.append((d, push, (ox, oy)))
    for d, push, centre in items:
        u = potential(d, params)
        if u <= 0.0:
            continue
        alpha = _oriented_alpha(pose, push, centre, params)
        found.append(Repulsor(d, push, u, alpha, params.k_obst * u / alpha))
    return found


def k_obst_mps(
    pose: tuple[float, float, float],
    boxes: np.ndarray,
    others_xy: Sequence[tuple[float, float]],
    params: FieldParams,
) -> float:
    """K_obst of eq. 7 summed over the obstacles (m/s; positive turns the vehicle right)."""
    return float(sum(r.k_obst_mps for r in repulsors(pose, boxes, others_xy, params)))


def wheel_speeds_mps(
    k_hd_mps: float, k_hphi_mps: float, k_obst: float, max_wheel_mps: float = math.inf
) -> tuple[float, float]:
    """Eq. 8: (V_L, V_R) in m/s; under a wheel limit the turn term keeps priority."""
    turn = float(np.clip(k_hphi_mps - k_obst, -max_wheel_mps, max_wheel_mps))
    room = max_wheel_mps - abs(turn)
    forward = float(np.clip(k_hd_mps, -room, room))
    return forward - turn, forward + turn


def velocity_setpoint(
    wheels_mps: tuple[float, float], yaw_rad: float, axle_m: float
) -> tuple[float, float, float]:
    """Quadrotor set point from eq. 8's wheels: (vx_mps, vy_mps, yaw_rate_radps), world frame."""
    left, right = wheels_mps
    speed = 0.5 * (left + right)
    return speed * math.cos(yaw_rad), speed * math.sin(yaw_rad), (right - left) / axle_m
