"""A 3D carrot on a 3D polyline path: the reference a quadrotor's position loop tracks.

The carrot is a point moving along the path at arc length s_ref (m from the path's start).
Each step it advances by v dt, where the speed v is the smallest of:

- the cruise limit max_speed_mps, and on a segment that climbs or descends the speed whose
  vertical part is max_climb_mps: v <= max_climb / |t_z| (t the unit tangent);
- the stopping profile sqrt(2 a d) to the goal (d the arc length left, a = decel_mps2);
- the corner profile sqrt(v_c^2 + 2 a d_c) to the next vertex (d_c the arc length to it), with
  the corner speed v_c = corner_dv_mps / (2 sin(turn / 2)): the velocity jump at the corner,
  2 v sin(turn / 2), is then at most corner_dv_mps (the position loop turns that into a
  deviation of about corner_dv_mps over its bandwidth);
- the speed a moment ago plus decel_mps2 dt: it speeds up at that rate too (from rest, and
  after a corner: the velocity feed-forward never jumps by more than corner_dv_mps);
- a leash: the carrot stays within look_ahead_m of the vehicle's projection on the path (the
  carrot waits when the vehicle lags, e.g. while dodging a neighbour).

The output is the carrot (m) and the path's velocity there, v t (m/s), as feed-forward for the
position loop: with both, the position loop's error is the tracking error alone, not the lag
of a carrot pulled ahead. Arrival: the carrot is at the goal and the vehicle within
arrival_tolerance_m (3D) of it at under arrival_speed_mps. Pure: numpy only, no clock.

Timed carrot (a rendezvous): after `schedule(start_s, arrive_s)`, and while the `now_s` given to
`step` is before arrive_s, the carrot also never runs ahead of a timetable (timetable3d.py) that
starts from rest at start_s and stops at the goal at arrive_s within every limit above: the
speed is further bounded by what reaches the timetable's arc length at now_s. A carrot held
back by the leash catches up within the same limits. A duration under `min_duration_s` cannot be
kept: the timetable is then the fastest feasible profile. From arrive_s on the carrot is untimed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agent.guidance.timetable3d import Timetable, fit_timetable, limit_profile


@dataclass(frozen=True)
class Carrot3DParams:
    """Speeds (m/s), deceleration (m/s^2) and distances (m); all > 0."""

    max_speed_mps: float = 1.0
    max_climb_mps: float = 0.5
    decel_mps2: float = 0.5
    look_ahead_m: float = 0.3
    arrival_tolerance_m: float = 0.1
    arrival_speed_mps: float = 0.15
    corner_dv_mps: float = 0.1

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not value > 0.0:
                raise ValueError(f"Carrot3DParams.{name} must be > 0, got {value}")


@dataclass(frozen=True)
class CarrotOutput:
    """carrot_m: (3,) world ENU, m. velocity_mps: (3,) the path's velocity at the carrot.
    remaining_m: arc length from the carrot to the goal. arrived: see the module docstring.
    progress_m: the vehicle's projection on the path (arc length, m). wanted_speed_mps: the
    speed the carrot would move at if the vehicle kept up, m/s: velocity_mps is 0 while the
    leash holds the carrot for a vehicle that lags (one held back by a neighbour), this is
    not; the avoider must be given this one (0 only at the goal or waiting for the timetable).
    """

    carrot_m: tuple[float, float, float]
    velocity_mps: tuple[float, float, float]
    remaining_m: float
    arrived: bool
    progress_m: float
    wanted_speed_mps: float = 0.0


class Carrot3D:
    """The carrot on one path (follow() starts a new one)."""

    def __init__(self, params: Carrot3DParams, points_m: np.ndarray) -> None:
        points = np.asarray(points_m, dtype=float).reshape(-1, 3)
        keep = np.concatenate([[True], np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-9])
        self.params, self.points = params, points[keep]
        if len(self.points) == 1:
            self.points = np.vstack([self.points, self.points])
        seg = np.diff(self.points, axis=0)
        self.lengths = np.linalg.norm(seg, axis=1)
        safe = np.where(self.lengths > 0, self.lengths, 1.0)
        self.tangents = seg / safe[:, None]
        self.starts = np.concatenate([[0.0], np.cumsum(self.lengths)])  # arc length of vertices
        self.length_m = float(self.starts[-1])
        self.corner_mps = self._corner_speeds()
        self.s_ref = 0.0
        self.s_vehicle = 0.0
        self.speed_mps = 0.0  # the carrot's speed along the path at the last step
        self.wanted_mps = 0.0  # the same with no leash: what a vehicle that kept up would do
        self.timetable: Timetable | None = None
        self.start_s = self.arrive_s = 0.0  # the timetable's span (s, the caller's clock)

    def _corner_speeds(self) -> np.ndarray:
        """v_c at every vertex (0 at the goal, max at the start)."""
        p = self.params
        speeds = np.full(len(self.points), p.max_speed_mps)
        for i in range(1, len(self.points) - 1):
            cos_turn = float(np.clip(self.tangents[i - 1] @ self.tangents[i], -1.0, 1.0))
            jump = math.sqrt(2.0 * (1.0 - cos_turn))  # |t_i - t_{i-1}| = 2 sin(turn / 2)
            speeds[i] = min(p.max_speed_mps, p.corner_dv_mps / max(jump, 1e-9))
        speeds[-1] = 0.0
        return speeds

    def segment_limits_mps(self) -> np.ndarray:
        """The cruise limit of each segment: max_speed, or max_climb / |t_z| on a climb."""
        p = self.params
        climb = np.abs(self.tangents[:, 2])
        safe = np.where(climb < 1e-9, 1.0, climb)
        return np.where(
            climb < 1e-9, p.max_speed_mps, np.minimum(p.max_speed_mps, p.max_climb_mps / safe)
        )

    def fastest_profile(self) -> tuple[np.ndarray, np.ndarray]:
        """(arc length m, speed m/s) of the fastest feasible profile from rest to rest."""
        limits = self.segment_limits_mps()
        return limit_profile(self.starts, limits, self.corner_mps, self.params.decel_mps2)

    def min_duration_s(self) -> float:
        """The shortest time (s) the carrot can take from the start to the goal, from rest."""
        return fit_timetable(*self.fastest_profile(), 0.0).duration_s

    def schedule(self, start_s: float, arrive_s: float) -> None:
        """Timed carrot: stop at the goal at arrive_s, having set off at start_s (s)."""
        if not (math.isfinite(start_s) and math.isfinite(arrive_s)) or arrive_s <= start_s:
            raise ValueError(f"arrive_s ({arrive_s}) must be after start_s ({start_s})")
        self.timetable = fit_timetable(*self.fastest_profile(), arrive_s - start_s)
        self.start_s, self.arrive_s = start_s, arrive_s

    def _segment(self, s_m: float) -> int:
        index = int(np.searchsorted(self.starts, s_m, side="right")) - 1
        return min(max(index, 0), len(self.lengths) - 1)

    def point(self, s_m: float) -> np.ndarray:
        i = self._segment(s_m)
        return self.points[i] + self.tangents[i] * (s_m - self.starts[i])

    def project(self, position_m: np.ndarray) -> float:
        """Arc length of the closest path point to position, looking from the last projection
        to the carrot (the path may pass near itself: no jumps back or ahead)."""
        first, last = self._segment(self.s_vehicle), self._segment(self.s_ref)
        best_s, best_d = self.s_vehicle, math.inf
        for i in range(first, last + 1):
            along = float(np.clip((position_m - self.points[i]) @ self.tangents[i], 0, None))
            along = min(along, float(self.lengths[i]))
            d = float(np.linalg.norm(self.points[i] + self.tangents[i] * along - position_m))
            if d < best_d:
                best_s, best_d = float(self.starts[i]) + along, d
        return max(self.s_vehicle, min(best_s, self.s_ref))

    def speed_at(self, s_m: float) -> float:
        """The speed limit at arc length s (module docstring), m/s."""
        p = self.params
        i = self._segment(s_m)
        climb = abs(float(self.tangents[i][2]))
        limit = p.max_speed_mps if climb < 1e-9 else min(p.max_speed_mps, p.max_climb_mps / climb)
        to_goal = max(0.0, self.length_m - s_m)
        to_corner = max(0.0, float(self.starts[i + 1]) - s_m)
        corner = math.sqrt(self.corner_mps[i + 1] ** 2 + 2.0 * p.decel_mps2 * to_corner)
        return min(limit, math.sqrt(2.0 * p.decel_mps2 * to_goal), corner)

    def step(
        self, position_m: np.ndarray, speed_mps: float, dt_s: float, now_s: float | None = None
    ) -> CarrotOutput:
        """Advance the carrot by one step of dt_s for a vehicle at position_m (m) moving at
        speed_mps (m/s, for the arrival test); now_s (s) matters only for a timed carrot."""
        p = self.params
        position = np.asarray(position_m, dtype=float)
        self.s_vehicle = self.project(position)
        cap = self.speed_at(self.s_ref)
        if self.timetable is not None and now_s is not None and now_s < self.arrive_s:
            s_timed, _ = self.timetable.at(now_s - self.start_s)
            cap = min(cap, max(0.0, s_timed - self.s_ref) / dt_s) if dt_s > 0 else 0.0
        speed = min(cap, self.speed_mps + p.decel_mps2 * dt_s)
        self.wanted_mps = min(cap, self.wanted_mps + p.decel_mps2 * dt_s)
        leash = self.s_vehicle + p.look_ahead_m
        before = self.s_ref
        self.s_ref = min(self.length_m, max(self.s_ref, min(self.s_ref + speed * dt_s, leash)))
        if self.length_m - self.s_ref < 1e-3:  # sqrt(2 a d) -> 0: close the last millimetre
            self.s_ref = self.length_m
        self.speed_mps = min(speed, (self.s_ref - before) / dt_s) if dt_s > 0 else 0.0
        carrot = self.point(self.s_ref)
        velocity = self.tangents[self._segment(self.s_ref)] * self.speed_mps
        if self.s_ref >= self.length_m:
            velocity = np.zeros(3)
        at_goal = self.s_ref >= self.length_m
        near = float(np.linalg.norm(position - self.points[-1])) <= p.arrival_tolerance_m
        arrived = at_goal and near and speed_mps <= p.arrival_speed_mps
        return CarrotOutput(
            carrot_m=(float(carrot[0]), float(carrot[1]), float(carrot[2])),
            velocity_mps=(float(velocity[0]), float(velocity[1]), float(velocity[2])),
            remaining_m=self.length_m - self.s_ref,
            arrived=arrived,
            progress_m=self.s_vehicle,
            wanted_speed_mps=0.0 if at_goal else float(self.wanted_mps),
        )


def min_duration_s(params: Carrot3DParams, points_m: np.ndarray) -> float:
    """The shortest time (s) a 3D carrot with params takes along points_m (N, 3), from rest
    to rest: what a timed carrot can keep at best (the quadrotor's bid, min_travel_s)."""
    return Carrot3D(params, points_m).min_duration_s()
