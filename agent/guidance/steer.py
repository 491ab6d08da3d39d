"""Steering toward a carrot that collision avoidance has moved (pure).

Pure pursuit (agent/guidance/pure_pursuit.py) computes the speed and turn rate for its own
carrot. When DRCA moves the carrot (paper IV.B: avoidance acts on the carrot, not on the
vehicle), the vehicle steers on the circular arc through the moved carrot with the same
geometry: curvature 2 sin(alpha) / d, alpha the heading error and d the carrot's distance. A
heading error beyond turn_in_place_rad turns in place, as the tracker does; a turn rate over
the limit lowers the speed so the vehicle stays on the arc.
"""

from __future__ import annotations

import math

from agent.guidance.pure_pursuit import PursuitParams
from messages.geometry import wrap_angle


def steer_to(
    x_m: float,
    y_m: float,
    yaw_rad: float,
    carrot_xy: tuple[float, float],
    speed_mps: float,
    params: PursuitParams,
) -> tuple[float, float]:
    """(speed m/s >= 0, turn rate rad/s, CCW) to drive toward carrot_xy at about speed_mps."""
    dx_m, dy_m = carrot_xy[0] - x_m, carrot_xy[1] - y_m
    distance_m = math.hypot(dx_m, dy_m)
    if distance_m < 1e-9 or speed_mps <= 0.0:
        return 0.0, 0.0
    alpha = wrap_angle(math.atan2(dy_m, dx_m) - yaw_rad)
    limit = params.max_turn_rate_radps
    if abs(alpha) > params.turn_in_place_rad:
        return 0.0, max(-limit, min(limit, params.heading_gain * alpha))
    speed = min(speed_mps, params.max_speed_mps)
    curvature = 2.0 * math.sin(alpha) / distance_m
    turn = speed * curvature
    if abs(turn) > limit:
        turn = math.copysign(limit, turn)
        speed = limit / abs(curvature)
    return speed, turn


def turn_toward(
    x_m: float, y_m: float, yaw_rad: float, carrot_xy: tuple[float, float], params: PursuitParams
) -> float:
    """The turn rate (rad/s, CCW) of a turn in place toward carrot_xy."""
    dx_m, dy_m = carrot_xy[0] - x_m, carrot_xy[1] - y_m
    if math.hypot(dx_m, dy_m) < 1e-9:
        return 0.0
    alpha = wrap_angle(math.atan2(dy_m, dx_m) - yaw_rad)
    limit = params.max_turn_rate_radps
    return max(-limit, min(limit, params.heading_gain * alpha))
