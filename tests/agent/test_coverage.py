"""Patrol loops: every free cell of the zone within the sensor radius of the loop (a distance
transform of the loop sampled here), the loop closed, inside the free map, mostly inside its
zone; and a bigger footprint gives a shorter loop, never shorter than the swept-area bound."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from agent.guidance.coverage import coverage_path
from agent.planning.grid import GridSpec, OccupancyGrid
from central.surveillance.division import divide_area

CELL_M = 0.25
SPEC = GridSpec.covering(40.0, 40.0, CELL_M)
CITY = [(3 + 10 * i, 3 + 10 * j, 10 + 10 * i, 10 + 10 * j) for i in range(4) for j in range(4)]
GRID = OccupancyGrid.from_boxes(SPEC, CITY, inflation_radius_m=0.3)


def _samples(path_xy: np.ndarray, step_m: float) -> np.ndarray:
    out = [path_xy[:1]]
    for a, b in zip(path_xy[:-1], path_xy[1:], strict=True):
        n = max(1, math.ceil(np.hypot(*(b - a)) / step_m))
        out.append(a + np.linspace(0.0, 1.0, n + 1)[1:, None] * (b - a))
    return np.vstack(out)


def _distance_to_path_m(path_xy: np.ndarray) -> np.ndarray:
    """Oracle: distance (m) from each cell centre to the nearest of dense samples of the loop,
    via the distance transform of a fine (CELL_M / 5) raster of the samples."""
    fine = 5
    mask = np.zeros((SPEC.rows * fine, SPEC.cols * fine), dtype=bool)
    pts = _samples(path_xy, CELL_M / fine / 2)
    cols = np.clip((pts[:, 0] / (CELL_M / fine)).astype(int), 0, mask.shape[1] - 1)
    rows = np.clip((pts[:, 1] / (CELL_M / fine)).astype(int), 0, mask.shape[0] - 1)
    mask[rows, cols] = True
    d = ndimage.distance_transform_edt(~mask) * (CELL_M / fine)
    # The fine cell containing each coarse cell's centre.
    centre = fine // 2 + fine * np.arange(SPEC.rows)
    return d[np.ix_(centre, fine // 2 + fine * np.arange(SPEC.cols))]


@pytest.mark.parametrize(("n_units", "radius_m"), [(4, 2.0), (2, 3.0), (8, 3.0)])
def test_every_free_cell_of_each_zone_is_seen_from_its_loop(n_units: int, radius_m: float):
    free = ~GRID.inflated
    cells = np.argwhere(free)
    pick = np.random.default_rng(n_units).choice(len(cells), n_units, replace=False)
    units = [tuple(int(v) for v in cells[i]) for i in pick]
    division = divide_area(~GRID.blocked, units, CELL_M)
    for unit in range(n_units):
        zone = division.labels == unit
        # One repair round must do: each unseen cell gets a waypoint within r, and the
        # out-and-back detours keep all the old legs (coverage only grows).
        loop = coverage_path(GRID, zone, radius_m, repair_rounds=1)
        assert loop.uncovered_cells == 0
        assert np.allclose(loop.path_xy[0], loop.path_xy[-1])  # closed: it loops
        distance = _distance_to_path_m(loop.path_xy)
        # Oracle error: samples every CELL_M / 10 and a raster of CELL_M / 5 put each
        # distance within CELL_M / 5 (diagonal of a fine cell, rounded up) of the truth.
        assert np.all(distance[zone] <= radius_m + CELL_M / 5)
        # The loop stays in free space of the planning map (cells it crosses).
        pts = _samples(loop.path_xy, CELL_M / 4)
        r = np.floor(pts[:, 1] / CELL_M).astype(int)
        c = np.floor(pts[:, 0] / CELL_M).astype(int)
        assert not GRID.inflated[r, c].any()
        # And mostly in its zone (legs between separated parts of a zone may cross others).
        assert np.mean(zone[r, c]) > 0.9


def test_a_bigger_footprint_needs_a_shorter_loop() -> None:
    zone = np.zeros((SPEC.rows, SPEC.cols), dtype=bool)
    zone[:80, :80] = True  # the lower-left 20 m x 20 m
    lengths = [coverage_path(GRID, zone, r).length_m for r in (1.0, 2.0, 4.0)]
    assert lengths[0] > lengths[1] > lengths[2]
    # Lower bound: a disc of radius r swept along a loop of length L sees at most 2 r L + pi r^2
    # of area, so seeing the zone's free area A needs L >= (A - pi r^2) / (2 r).
    free_area = (zone & ~GRID.blocked).sum() * CELL_M**2
    for r, length in zip((1.0, 2.0, 4.0), lengths, strict=True):
        assert length >= (free_area - math.pi * r**2) / (2 * r)
