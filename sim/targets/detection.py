"""A vehicle's target detection sensor (the camera of paper section II.C.3, simulated).

Ground vehicle: a forward sector of radius ``range_m`` and full angle ``fov_rad`` centred on
the heading; a target is seen when it is inside the sector and the segment from the sensor to
it crosses no box (line of sight, 2D). Quadrotor: a downward cone of half-angle
``half_angle_rad``; its footprint on the ground is a disc of radius altitude_m * tan(half
angle) under the vehicle. Boxes carry no height, so the downward view is not occluded (a
target on the ground is never inside a box).

A detected target is reported with probability ``detection_prob`` (seeded draw), its position
with isotropic Gaussian noise of ``noise_std_m`` per axis, the stamp being the time passed in,
and its id, or None when the sensor cannot tell targets apart (``report_ids`` False).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

# Segments shorter than this (m) are treated as points for the line-of-sight test.
_DEGENERATE_M = 1e-12


@dataclass(frozen=True)
class Sighting:
    """One detection: target_id (None if anonymous), world position (m) with noise, the
    time stamp_s (s), the sensor's vehicle id, and the noise std (m) per axis it was made with."""

    target_id: int | None
    x_m: float
    y_m: float
    stamp_s: float
    sensor_id: int
    noise_std_m: float


@dataclass(frozen=True)
class GroundSensor:
    """Forward sector: range_m (> 0), fov_rad in (0, 2 pi], noise_std_m (>= 0),
    detection_prob in [0, 1], report_ids."""

    range_m: float = 5.0
    fov_rad: float = math.radians(90.0)
    noise_std_m: float = 0.05
    detection_prob: float = 1.0
    report_ids: bool = True


@dataclass(frozen=True)
class DownwardSensor:
    """Downward cone of half-angle half_angle_rad in (0, pi/2); noise and ids as above."""

    half_angle_rad: float = math.radians(30.0)
    noise_std_m: float = 0.05
    detection_prob: float = 1.0
    report_ids: bool = True


def footprint_radius_m(altitude_m: float, half_angle_rad: float) -> float:
    """Radius (m) of the ground footprint of a downward cone: altitude_m * tan(half_angle)."""
    return max(altitude_m, 0.0) * math.tan(half_angle_rad)


def segment_blocked(
    start_xy: tuple[float, float], end_xy: tuple[float, float], boxes: np.ndarray
) -> bool:
    """True if the segment start -> end meets the interior or boundary of any box.

    boxes: (N, 4) rows (xmin_m, ymin_m, xmax_m, ymax_m). Slab method (Liang-Barsky): the
    segment p(t) = start + t (end - start), t in [0, 1], meets a box iff the intervals of t
    inside the x slab and the y slab overlap within [0, 1].
    """
    if len(boxes) == 0:
        return False
    p = np.asarray(start_xy, dtype=float)
    d = np.asarray(end_xy, dtype=float) - p
    t_low = np.zeros(len(boxes))
    t_high = np.ones(len(boxes))
    for axis in (0, 1):
        lo, hi = boxes[:, axis], boxes[:, axis + 2]
        if abs(d[axis]) < _DEGENERATE_M:
            outside = (p[axis] < lo) | (p[axis] > hi)
            t_high = np.where(outside, -1.0, t_high)
            continue
        t_a = (lo - p[axis]) / d[axis]
        t_b = (hi - p[axis]) / d[axis]
        t_low = np.maximum(t_low, np.minimum(t_a, t_b))
        t_high = np.minimum(t_high, np.maximum(t_a, t_b))
    return bool(np.any(t_low <= t_high))


def _report(
    target_id: int,
    x_m: float,
    y_m: float,
    sensor_id: int,
    now_s: float,
    noise_std_m: float,
    report_ids: bool,
    rng: np.random.Generator,
) -> Sighting:
    nx, ny = rng.normal(0.0, noise_std_m, size=2) if noise_std_m > 0 else (0.0, 0.0)
    return Sighting(
        target_id=target_id if report_ids else None,
        x_m=float(x_m + nx),
        y_m=float(y_m + ny),
        stamp_s=now_s,
        sensor_id=sensor_id,
        noise_std_m=noise_std_m,
    )


def detect_ground(
    sensor_id: int,
    pose: tuple[float, float, float],
    targets: Sequence[tuple[int, float, float]],
    boxes: np.ndarray,
    sensor: GroundSensor,
    now_s: float,
    rng: np.random.Generator,
) -> list[Sighting]:
    """Sightings from a ground vehicle at pose (x_m, y_m, yaw_rad) of targets (id, x_m, y_m).

    Seen: distance <= range_m, |bearing - yaw| <= fov_rad / 2, and line of sight clear.
    """
    x, y, yaw = pose
    seen = []
    for target_id, tx, ty in targets:
        distance = math.hypot(tx - x, ty - y)
        if distance > sensor.range_m:
            continue
        off_axis = (math.atan2(ty - y, tx - x) - yaw + math.pi) % (2.0 * math.pi) - math.pi
        if distance > 0.0 and abs(off_axis) > 0.5 * sensor.fov_rad:
            continue
        if segment_blocked((x, y), (tx, ty), boxes):
            continue
        if rng.random() >= sensor.detection_prob:
            continue
        seen.append(
            _report(target_id, tx, ty, sensor_id, now_s, sensor.noise_std_m, sensor.report_ids, rng)
        )
    return seen


def detect_downward(
    sensor_id: int,
    position: tuple[float, float, float],
    targets: Sequence[tuple[int, float, float]],
    sensor: DownwardSensor,
    now_s: float,
    rng: np.random.Generator,
) -> list[Sighting]:
    """Sightings from a quadrotor at (x_m, y_m, altitude_m) of ground targets (id, x_m, y_m):
    those within footprint_radius_m(altitude_m, half_angle_rad) of the point below it."""
    x, y, altitude = position
    radius = footprint_radius_m(altitude, sensor.half_angle_rad)
    seen = []
    for target_id, tx, ty in targets:
        if math.hypot(tx - x, ty - y) > radius:
            continue
        if rng.random() >= sensor.detection_prob:
            continue
        seen.append(
            _report(target_id, tx, ty, sensor_id, now_s, sensor.noise_std_m, sensor.report_ids, rng)
        )
    return seen
