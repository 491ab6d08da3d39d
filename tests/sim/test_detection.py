"""Detection sensor: line of sight against an independent sampled-ray test, the sector's
range and field of view, the downward footprint's radius, noise statistics, anonymous mode."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from sim.targets.detection import (
    DownwardSensor,
    GroundSensor,
    detect_downward,
    detect_ground,
    footprint_radius_m,
    segment_blocked,
)

BOXES = np.array([[2.0, 2.0, 4.0, 3.0], [6.0, 1.0, 6.5, 8.0], [1.0, 6.0, 3.0, 9.0]])
SAMPLES = 4001
MARGIN_M = 0.01


def _sampled_hits(a: np.ndarray, b: np.ndarray, boxes: np.ndarray) -> bool:
    """Oracle: SAMPLES points along the segment, any strictly inside a box."""
    t = np.linspace(0.0, 1.0, SAMPLES)[:, None]
    pts = a + t * (b - a)
    for x0, y0, x1, y1 in boxes:
        inside = (pts[:, 0] > x0) & (pts[:, 0] < x1) & (pts[:, 1] > y0) & (pts[:, 1] < y1)
        if inside.any():
            return True
    return False


def test_line_of_sight_matches_sampled_rays() -> None:
    rng = np.random.default_rng(4)
    shrunk = BOXES + np.array([MARGIN_M, MARGIN_M, -MARGIN_M, -MARGIN_M])
    grown = BOXES + np.array([-MARGIN_M, -MARGIN_M, MARGIN_M, MARGIN_M])
    checked_blocked = checked_clear = 0
    for _ in range(600):
        a, b = rng.uniform(0.0, 10.0, size=(2, 2))
        blocked = segment_blocked(tuple(a), tuple(b), BOXES)
        # A ray through a box shrunk by 1 cm is surely blocked; one that misses the box grown
        # by 1 cm is surely clear. With 4001 samples over <= 14.2 m (3.5 mm apart) a chord of
        # >= 2 cm inside the shrunk box always holds a sample, so the oracle is exact outside
        # the 1 cm band; rays grazing within the band are not judged.
        if _sampled_hits(a, b, shrunk):
            assert blocked
            checked_blocked += 1
        elif not _sampled_hits(a, b, grown):
            assert not blocked
            checked_clear += 1
    assert checked_blocked > 100 and checked_clear > 100


def test_sector_range_fov_and_occlusion() -> None:
    rng = np.random.default_rng(0)
    sensor = GroundSensor(range_m=5.0, fov_rad=math.radians(90.0), noise_std_m=0.0)
    pose = (1.0, 1.0, 0.0)  # at (1, 1) looking along +x
    targets = [
        (1, 4.9, 1.0),  # ahead, 3.9 m: seen
        (2, 6.5, 1.0),  # ahead, 5.5 m: out of range
        (3, 1.0, 3.0),  # 90 deg left: out of the 45 deg half-angle
        (4, 1.9, 1.85),  # 43.4 deg left, 1.2 m, left of box 1: inside the sector
        (5, 4.5, 3.8),  # 38.7 deg, 4.5 m, behind box 1 (the line is at y=2.6 at x=3): blocked
    ]
    ids = {s.target_id for s in detect_ground(7, pose, targets, BOXES, sensor, 3.0, rng)}
    assert ids == {1, 4}


def test_footprint_grows_with_altitude() -> None:
    half = math.radians(30.0)
    for altitude in (1.0, 5.0, 20.0):
        assert footprint_radius_m(altitude, half) == pytest.approx(altitude / math.sqrt(3.0))
    sensor = DownwardSensor(half_angle_rad=half, noise_std_m=0.0)
    targets = [(1, 2.0, 0.0), (2, 6.0, 0.0)]
    rng = np.random.default_rng(0)
    low = detect_downward(1, (0.0, 0.0, 5.0), targets, sensor, 0.0, rng)  # r = 2.89 m
    high = detect_downward(1, (0.0, 0.0, 11.0), targets, sensor, 0.0, rng)  # r = 6.35 m
    assert [s.target_id for s in low] == [1]
    assert [s.target_id for s in high] == [1, 2]


def test_noise_is_gaussian_with_the_stated_std_and_ids_can_be_hidden() -> None:
    rng = np.random.default_rng(11)
    sensor = GroundSensor(noise_std_m=0.2, report_ids=False)
    errors = []
    for k in range(800):
        (s,) = detect_ground(1, (0.0, 0.0, 0.0), [(9, 3.0, 0.0)], np.zeros((0, 4)), sensor, k, rng)
        assert s.target_id is None and s.stamp_s == k
        errors.extend([s.x_m - 3.0, s.y_m])
    # 1600 draws: the sample variance * (n-1) / sigma^2 is chi-square with n-1 dof (99 % band).
    n = len(errors)
    statistic = (n - 1) * np.var(errors, ddof=1) / 0.2**2
    assert stats.chi2.ppf(0.005, n - 1) < statistic < stats.chi2.ppf(0.995, n - 1)
    assert abs(np.mean(errors)) < 3.0 * 0.2 / math.sqrt(n)
