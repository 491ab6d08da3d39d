"""Trailing a moving target (paper section II.C.3, eq. 3 and 4).

Speed, eq. 3 as used here (one law for both cases)::

    K_Hd = V_free + k_Hd * (D - d_trail)

D: distance vehicle -> target (m); d_trail: trailing distance (m); V_free: the target's speed
(m/s, from the tracker); k_Hd: gain (1/s). The paper prints the case D < d_trail as
V_free * k_Hd * (D - d_trail), a product where the first case has a sum. We read it as a
misprint and use the sum for both cases, because the printed form
- has units of m^2/s^2, not m/s;
- jumps from V_free to 0 at D = d_trail, so a vehicle trailing at the right distance chatters
  between full speed and standstill (a sliding mode, not a set point);
- vanishes when the target stops (V_free = 0), so a vehicle that is too close never backs off.
With the sum, a vehicle on the target's line of travel has dD/dt = V_free - K_Hd =
-k_Hd (D - d_trail): the distance error decays as exp(-k_Hd t). ``allow_reverse`` False clips
the speed at 0 (a vehicle that should not drive backwards then just waits). The printed law is
kept as ``trailing_speed_printed_mps`` for the comparison in the tests.

Heading, eq. 4: K_Hphi = k_Hphi * e_Ho, with e_Ho the angle (rad, wrapped to [-pi, pi)) from
the vehicle's heading to the vehicle -> target axis, positive to the left. In eq. 8 K_Hphi is
half the difference of the wheel speeds, so its unit is that of the wheel speeds (m/s) and
k_Hphi's is m/s per rad; the paper's k_Hphi = R2D / 5 (R2D = 180 / pi) means 1/5 of the wheel
speed unit per degree of error. Defaults are the paper's (k_Hd = 1, k_Hphi = R2D / 5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from messages.geometry import wrap_angle  # noqa: F401 - re-exported

R2D = 180.0 / math.pi


@dataclass(frozen=True)
class FollowParams:
    """d_trail_m (m, > 0), k_hd_per_s (1/s), k_hphi_mps_per_rad, allow_reverse."""

    d_trail_m: float = 1.0
    k_hd_per_s: float = 1.0
    k_hphi_mps_per_rad: float = R2D / 5.0
    allow_reverse: bool = True


@dataclass(frozen=True)
class FollowTerms:
    """k_hd_mps: speed term K_Hd (m/s); k_hphi_mps: heading term K_Hphi (m/s);
    distance_m: D; heading_error_rad: e_Ho (left positive)."""

    k_hd_mps: float
    k_hphi_mps: float
    distance_m: float
    heading_error_rad: float


def trailing_speed_mps(
    distance_m: float, d_trail_m: float, v_free_mps: float, k_hd_per_s: float
) -> float:
    """Eq. 3 as used: V_free + k_Hd (D - d_trail), both cases (m/s, may be negative)."""
    return v_free_mps + k_hd_per_s * (distance_m - d_trail_m)


def trailing_speed_printed_mps(
    distance_m: float, d_trail_m: float, v_free_mps: float, k_hd_per_s: float
) -> float:
    """Eq. 3 exactly as printed (second case a product); for comparison only."""
    error = distance_m - d_trail_m
    if error >= 0.0:
        return v_free_mps + k_hd_per_s * error
    return v_free_mps * k_hd_per_s * error


def follow_terms(
    pose: tuple[float, float, float],
    target_xy: tuple[float, float],
    v_free_mps: float,
    params: FollowParams,
) -> FollowTerms:
    """K_Hd and K_Hphi (eq. 3, 4) for a vehicle at pose (x_m, y_m, yaw_rad) trailing a target
    at target_xy (m) that moves at v_free_mps (m/s)."""
    x, y, yaw = pose
    dx, dy = target_xy[0] - x, target_xy[1] - y
    distance = math.hypot(dx, dy)
    error = wrap_angle(math.atan2(dy, dx) - yaw) if distance > 0.0 else 0.0
    speed = trailing_speed_mps(distance, params.d_trail_m, v_free_mps, params.k_hd_per_s)
    if not params.allow_reverse:
        speed = max(speed, 0.0)
    return FollowTerms(
        k_hd_mps=speed,
        k_hphi_mps=params.k_hphi_mps_per_rad * error,
        distance_m=distance,
        heading_error_rad=error,
    )
