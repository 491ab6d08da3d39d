"""Pure pursuit (carrot following) along a polyline, paper section II.B.

A virtual point, the carrot, is placed one lookahead ahead of the vehicle's projection on the
path; the vehicle steers on the circular arc through the carrot (curvature 2 sin(alpha) / L).
Corners are cut by about a lookahead, which is why obstacles are inflated before planning.

Timed carrot (paper Fig. 3): after `schedule(start_s, arrive_s)` the carrot no longer rides one
lookahead ahead of the vehicle but runs along the path on a timetable, one lookahead ahead of
s_ref(t) = (L - arrive_tolerance) p(u), u = (t - start_s) / (arrive_s - start_s): p eases in
from rest over the first EASE_IN fraction of the time, then runs at constant speed, so the
vehicle enters the arrival circle at arrive_s (a timetable that slowed to rest at the goal would
enter it early, by an amount that depends on the path length). The speed command is the
timetable's plus a correction proportional to how far the vehicle is behind; steering stays
pure pursuit on that carrot. Units on paths of different lengths so arrive together.

Frames and signs: world frame x/y in metres; yaw in radians counter-clockwise from +x; a
positive turn rate turns left. Outputs are body speed (m/s, >= 0) and turn rate (rad/s).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from messages.geometry import wrap_angle

# Lowest fraction of max speed inside the slow-down radius, so the vehicle does arrive.
_FLOOR_SPEED_FRACTION = 0.1
# Forward search window for the projection, in lookaheads beyond the last progress.
_FORWARD_WINDOW_LOOKAHEADS = 2.0
# A carrot out of clear sight is pulled back by lookahead / this, step by step.
_CARROT_PULL_STEPS = 6
# Timed carrot: fraction of the duration spent accelerating from rest.
EASE_IN = 0.3
# Segments shorter than this (metres) are dropped as duplicate vertices.
_MIN_SEGMENT_M = 1e-9


@dataclass(frozen=True)
class PursuitParams:
    """Tuning of the tracker.

    lookahead_m: carrot distance ahead of the projection along the path, metres.
    max_speed_mps: cruise speed, m/s. max_turn_rate_radps: turn-rate saturation, rad/s.
    arrive_tolerance_m: distance to the final point that counts as arrived, metres.
    slow_radius_m: inside this distance to the goal the speed falls linearly (to a floor of
    10 % of max speed), metres.
    turn_in_place_rad: above this |heading error| to the carrot, stop and turn in place, rad.
    aligned_rad: a turn in place goes on until |heading error| is below this, rad (hysteresis:
    driving off at the entry threshold would bulge out by a large arc).
    heading_gain: turn rate per radian of heading error when turning in place, 1/s.
    schedule_gain: timed carrot only: extra speed per metre behind the timetable, 1/s.
    """

    lookahead_m: float = 0.3
    max_speed_mps: float = 0.35
    max_turn_rate_radps: float = 2.5
    arrive_tolerance_m: float = 0.03
    slow_radius_m: float = 0.4
    turn_in_place_rad: float = 1.0
    aligned_rad: float = 0.15
    heading_gain: float = 3.0
    schedule_gain: float = 1.5


@dataclass(frozen=True)
class GuidanceOutput:
    """One guidance command and its diagnostics.

    speed_mps: forward speed command, m/s. turn_rate_radps: CCW turn-rate command, rad/s.
    carrot_xy: carrot position, world frame, metres. cross_track_m: distance from the vehicle
    to its projection on the path, metres. remaining_m: path length from the projection to
    the end, metres. arrived: True once within arrive_tolerance_m of the final point with the
    projection within a lookahead of the end (latched); speed and turn rate are then 0.
    """

    speed_mps: float
    turn_rate_radps: float
    carrot_xy: tuple[float, float]
    cross_track_m: float
    remaining_m: float
    arrived: bool


PathClear = Callable[[np.ndarray], bool]
"""is_clear(points_xy): True when the polyline (N, 2), metres, crosses no inflated cell."""


class PathTracker:
    """Follows one polyline path in order with pure pursuit; make a new tracker per path.

    points_xy: (N, 2) vertices in metres, world frame, N >= 1; repeated vertices are ignored.
    is_clear: optional map check. When given, the carrot is pulled back along the path until
    the pursuit arc from the vehicle to it is clear, so a corner is cut smoothly but never
    into an inflated obstacle.
    """

    def __init__(
        self, points_xy: np.ndarray, params: PursuitParams, is_clear: PathClear | None = None
    ) -> None:
        points = np.asarray(points_xy, dtype=float)
        if points.ndim != 2 or points.shape[1] != 2 or points.shape[0] < 1:
            raise ValueError(f"points_xy must have shape (N, 2) with N >= 1, got {points.shape}")
        if not np.all(np.isfinite(points)):
            raise ValueError("points_xy must be finite")
        step_m = np.hypot(*np.diff(points, axis=0).T)
        keep = np.concatenate([[True], step_m > _MIN_SEGMENT_M])
        self._points = points[keep]
        self._segment_m = np.hypot(*np.diff(self._points, axis=0).T)
        # Arc length at each vertex, metres.
        self._vertex_s = np.concatenate([[0.0], np.cumsum(self._segment_m)])
        self._params = params
        self._is_clear = is_clear
        self._progress_m = 0.0
        self._arrived = False
        self._schedule: tuple[float, float] | None = None
        self._turning = False

    def schedule(self, start_s: float, arrive_s: float) -> None:
        """Timed carrot: cover the path from start_s to arrive_s (seconds, the caller's clock).

        A duration shorter than `min_travel_time_s` cannot be kept: the vehicle then arrives as
        early as its speed limit allows (after arrive_s it is guided as an untimed tracker).
        """
        if not (math.isfinite(start_s) and math.isfinite(arrive_s)) or arrive_s <= start_s:
            raise ValueError(f"arrive_s ({arrive_s}) must be after start_s ({start_s})")
        self._schedule = (start_s, arrive_s)

    def reference(self, now_s: float) -> tuple[float, float]:
        """(arc length m, speed m/s) of the timetable at now_s; the path's end when untimed."""
        if self._schedule is None:
            return self.length_m, 0.0
        start_s, arrive_s = self._schedule
        duration_s = arrive_s - start_s
        u = min(max((now_s - start_s) / duration_s, 0.0), 1.0)
        span_m = max(self.length_m - self._params.arrive_tolerance_m, 0.0)
        cruise = 1.0 / (1.0 - EASE_IN / 2.0)  # top speed of p, in path lengths per duration
        if u < EASE_IN:
            fraction, rate = cruise * u * u / (2.0 * EASE_IN), cruise * u / EASE_IN
        else:
            fraction, rate = cruise * (u - EASE_IN / 2.0), cruise
        if now_s >= arrive_s:
            rate = 0.0
        return span_m * fraction, span_m * rate / duration_s

    @property
    def length_m(self) -> float:
        """Total path length, metres."""
        return float(self._vertex_s[-1])

    def _point_at(self, s_m: float) -> tuple[float, float]:
        """World point at arc length s_m (clamped to the path), metres."""
        s_m = min(max(s_m, 0.0), self.length_m)
        if self._segment_m.size == 0:
            return float(self._points[0, 0]), float(self._points[0, 1])
        index = int(np.searchsorted(self._vertex_s, s_m, side="right")) - 1
        index = min(max(index, 0), self._segment_m.size - 1)
        fraction = (s_m - self._vertex_s[index]) / self._segment_m[index]
        point = self._points[index] + fraction * (self._points[index + 1] - self._points[index])
        return float(point[0]), float(point[1])

    def _turn_in_place(self, alpha: float) -> bool:
        """Whether to stop and turn: entered above turn_in_place_rad, left below aligned_rad."""
        p = self._params
        limit = p.aligned_rad if self._turning else p.turn_in_place_rad
        self._turning = abs(alpha) > limit
        return self._turning

    def _carrot(
        self, x_m: float, y_m: float, yaw_rad: float, s_proj: float, s_carrot: float
    ) -> tuple[float, float]:
        """The carrot at arc length s_carrot, pulled back towards s_proj until the arc that
        the vehicle would drive to it is clear."""
        carrot = self._point_at(s_carrot)
        if self._is_clear is None:
            return carrot
        step_m = self._params.lookahead_m / _CARROT_PULL_STEPS
        while s_carrot - step_m > s_proj and not self._is_clear(
            pursuit_arc(x_m, y_m, yaw_rad, carrot)
        ):
            s_carrot -= step_m
            carrot = self._point_at(s_carrot)
        return carrot

    def _project(self, x_m: float, y_m: float) -> tuple[float, float]:
        """(arc length, distance) of the nearest path point within the search window, metres.

        The window spans one lookahead behind to two lookaheads ahead of the last progress,
        so a path that doubles back is followed in order.
        """
        if self._segment_m.size == 0:
            return 0.0, math.hypot(x_m - self._points[0, 0], y_m - self._points[0, 1])
        lookahead = self._params.lookahead_m
        s_lo = max(0.0, self._progress_m - lookahead)
        s_hi = min(self.length_m, self._progress_m + _FORWARD_WINDOW_LOOKAHEADS * lookahead)
        segments = self._segment_m.size
        first = int(np.searchsorted(self._vertex_s, s_lo, side="right")) - 1
        first = min(max(first, 0), segments - 1)
        last = int(np.searchsorted(self._vertex_s, s_hi, side="left"))
        last = max(min(last, segments), first + 1)
        starts = self._points[first:last]
        deltas = self._points[first + 1 : last + 1] - starts
        lengths = self._segment_m[first:last]
        # Fraction of each segment, restricted to the part of it inside the window.
        t_lo = np.clip((s_lo - self._vertex_s[first:last]) / lengths, 0.0, 1.0)
        t_hi = np.clip((s_hi - self._vertex_s[first:last]) / lengths, 0.0, 1.0)
        offset = np.array([x_m, y_m]) - starts
        t = np.clip(np.einsum("ij,ij->i", offset, deltas) / lengths**2, t_lo, t_hi)
        distance = np.hypot(*(offset - t[:, np.newaxis] * deltas).T)
        best = int(np.argmin(distance))
        s_best = float(self._vertex_s[first + best] + t[best] * lengths[best])
        return s_best, float(distance[best])

    def _command(
        self,
        x_m: float,
        y_m: float,
        yaw_rad: float,
        carrot: tuple[float, float],
        goal_distance_m: float,
    ) -> tuple[float, float]:
        """(speed m/s, turn rate rad/s) steering towards the carrot; goal distance in metres."""
        p = self._params
        dx_m, dy_m = carrot[0] - x_m, carrot[1] - y_m
        carrot_distance_m = math.hypot(dx_m, dy_m)
        alpha = wrap_angle(math.atan2(dy_m, dx_m) - yaw_rad) if carrot_distance_m > 0 else 0.0
        if self._turn_in_place(alpha):
            turn = min(max(p.heading_gain * alpha, -p.max_turn_rate_radps), p.max_turn_rate_radps)
            return 0.0, turn
        slow_fraction = goal_distance_m / p.slow_radius_m if p.slow_radius_m > 0 else 1.0
        speed = p.max_speed_mps * min(1.0, max(slow_fraction, _FLOOR_SPEED_FRACTION))
        curvature = 2.0 * math.sin(alpha) / carrot_distance_m if carrot_distance_m > 0 else 0.0
        turn = speed * curvature
        if abs(turn) > p.max_turn_rate_radps:
            # Slow down rather than leave the arc: keeps the pursuit geometry at saturation.
            turn = math.copysign(p.max_turn_rate_radps, turn)
            speed = p.max_turn_rate_radps / abs(curvature)
        return speed, turn

    def update(self, x_m: float, y_m: float, yaw_rad: float, now_s: float = 0.0) -> GuidanceOutput:
        """Guidance command for a vehicle at (x_m, y_m) metres with heading yaw_rad (CCW);
        now_s (seconds) matters only for a timed carrot."""
        s_proj, cross_track_m = self._project(x_m, y_m)
        self._progress_m = s_proj
        remaining_m = self.length_m - s_proj
        end = (float(self._points[-1, 0]), float(self._points[-1, 1]))
        end_distance_m = math.hypot(end[0] - x_m, end[1] - y_m)
        # The end must also be near along the path, so a loop ending at its start does not
        # count as arrived before it is driven.
        near_end_m = self._params.lookahead_m + self._params.arrive_tolerance_m
        if end_distance_m <= self._params.arrive_tolerance_m and remaining_m <= near_end_m:
            self._arrived = True
        if self._arrived:
            return GuidanceOutput(0.0, 0.0, end, cross_track_m, remaining_m, True)
        if self._schedule is not None and now_s < self._schedule[1]:
            return self._timed(x_m, y_m, yaw_rad, now_s, s_proj, cross_track_m, remaining_m)
        carrot = self._carrot(x_m, y_m, yaw_rad, s_proj, s_proj + self._params.lookahead_m)
        speed, turn = self._command(x_m, y_m, yaw_rad, carrot, max(remaining_m, end_distance_m))
        return GuidanceOutput(speed, turn, carrot, cross_track_m, remaining_m, False)

    def _timed(
        self,
        x_m: float,
        y_m: float,
        yaw_rad: float,
        now_s: float,
        s_proj: float,
        cross_track_m: float,
        remaining_m: float,
    ) -> GuidanceOutput:
        """The timed carrot: steer on the timetable's carrot, speed from the timetable."""
        p = self._params
        s_ref, speed_ref = self.reference(now_s)
        carrot = self._carrot(x_m, y_m, yaw_rad, s_proj, max(s_ref, s_proj) + p.lookahead_m)
        dx_m, dy_m = carrot[0] - x_m, carrot[1] - y_m
        distance_m = math.hypot(dx_m, dy_m)
        alpha = wrap_angle(math.atan2(dy_m, dx_m) - yaw_rad) if distance_m > 0 else 0.0
        if self._turn_in_place(alpha):
            turn = min(max(p.heading_gain * alpha, -p.max_turn_rate_radps), p.max_turn_rate_radps)
            return GuidanceOutput(0.0, turn, carrot, cross_track_m, remaining_m, False)
        speed = min(max(speed_ref + p.schedule_gain * (s_ref - s_proj), 0.0), p.max_speed_mps)
        curvature = 2.0 * math.sin(alpha) / distance_m if distance_m > 0 else 0.0
        turn = speed * curvature
        if abs(turn) > p.max_turn_rate_radps:
            turn = math.copysign(p.max_turn_rate_radps, turn)
            speed = p.max_turn_rate_radps / abs(curvature)
        return GuidanceOutput(speed, turn, carrot, cross_track_m, remaining_m, False)


def pursuit_arc(
    x_m: float, y_m: float, yaw_rad: float, carrot: tuple[float, float], samples: int = 12
) -> np.ndarray:
    """Points (samples + 1, 2), metres, of the circular arc from the vehicle, tangent to its
    heading, to the carrot: what pure pursuit drives. The chord when the carrot is ahead or
    behind on the heading line."""
    dx_m, dy_m = carrot[0] - x_m, carrot[1] - y_m
    distance_m = math.hypot(dx_m, dy_m)
    alpha = wrap_angle(math.atan2(dy_m, dx_m) - yaw_rad) if distance_m > 0 else 0.0
    t = np.linspace(0.0, 1.0, samples + 1)
    if abs(math.sin(alpha)) < 1e-6 or abs(alpha) > math.pi / 2:
        return np.column_stack([x_m + t * dx_m, y_m + t * dy_m])  # straight (or a turn in place)
    radius_m = distance_m / (2.0 * math.sin(alpha))  # signed: > 0 turns left
    sweep = 2.0 * alpha * t
    forward, left = radius_m * np.sin(sweep), radius_m * (1.0 - np.cos(sweep))
    cos_yaw, sin_yaw = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.column_stack(
        [x_m + forward * cos_yaw - left * sin_yaw, y_m + forward * sin_yaw + left * cos_yaw]
    )


def min_travel_time_s(length_m: float, initial_turn_rad: float, params: PursuitParams) -> float:
    """Shortest duration a timed carrot can keep on a path of length_m (metres) when the
    vehicle must first turn by initial_turn_rad: the timetable's top speed L / (T (1 - EASE_IN/2))
    must stay under the speed limit with a 10 % reserve for catching up."""
    turning_s = abs(initial_turn_rad) / params.max_turn_rate_radps
    return turning_s + length_m / ((1.0 - EASE_IN / 2.0) * 0.9 * params.max_speed_mps)
