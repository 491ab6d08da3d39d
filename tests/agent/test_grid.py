"""Tests of grid geometry, box rasterization and obstacle inflation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agent.planning.grid import GridSpec, OccupancyGrid, inflate_obstacles, rasterize_boxes

SPEC = GridSpec(origin_x_m=-1.0, origin_y_m=2.0, cell_m=0.1, rows=20, cols=30)


def _brute_force_inflation(blocked: np.ndarray, radius_cells: float, border: bool) -> np.ndarray:
    """Blocked where some blocked (or, with border, outside) cell centre is within the radius."""
    rows, cols = blocked.shape
    sources = [(float(r), float(c)) for r, c in zip(*np.nonzero(blocked), strict=True)]
    if border:
        sources += [(-1.0, float(c)) for c in range(-1, cols + 1)]
        sources += [(float(rows), float(c)) for c in range(-1, cols + 1)]
        sources += [(float(r), -1.0) for r in range(rows)]
        sources += [(float(r), float(cols)) for r in range(rows)]
    result = np.zeros_like(blocked)
    for r in range(rows):
        for c in range(cols):
            result[r, c] = any(
                math.hypot(r - sr, c - sc) <= radius_cells + 1e-9 for sr, sc in sources
            )
    return result


def test_world_cell_round_trip() -> None:
    rng = np.random.default_rng(1)
    for row, col in rng.integers(0, [SPEC.rows, SPEC.cols], size=(50, 2)):
        x_m, y_m = SPEC.cell_to_world(int(row), int(col))
        assert SPEC.world_to_cell(x_m, y_m) == (row, col)
    for x_m, y_m in rng.uniform([-1.0, 2.0], [2.0, 4.0], size=(200, 2)):
        row, col = SPEC.world_to_cell(x_m, y_m)
        centre_x, centre_y = SPEC.cell_to_world(row, col)
        assert abs(x_m - centre_x) <= 0.05 + 1e-12
        assert abs(y_m - centre_y) <= 0.05 + 1e-12


def test_cell_axes_and_bounds() -> None:
    assert SPEC.world_to_cell(-1.0, 2.0) == (0, 0)  # lower-left corner is cell (0, 0)
    assert SPEC.world_to_cell(-0.95, 2.25) == (2, 0)  # rows follow +y, columns +x
    assert SPEC.world_to_cell(-1.01, 1.99) == (-1, -1)  # floor, not truncation
    assert SPEC.cell_to_world(0, 0) == pytest.approx((-0.95, 2.05))
    assert SPEC.in_bounds(19, 29)
    assert not SPEC.in_bounds(20, 0)
    assert not SPEC.in_bounds(0, -1)


def test_covering_rounds_up() -> None:
    assert GridSpec.covering(1.1, 0.25, 0.1) == GridSpec(0.0, 0.0, 0.1, 3, 11)
    assert GridSpec.covering(3.0, 2.0, 0.5, origin_x_m=1.0, origin_y_m=-1.0) == GridSpec(
        1.0, -1.0, 0.5, 4, 6
    )
    with pytest.raises(ValueError, match="cell_m"):
        GridSpec(0.0, 0.0, 0.0, 1, 1)


def test_rasterize_boxes_uses_centres_inclusively() -> None:
    spec = GridSpec(0.0, 0.0, 1.0, rows=4, cols=5)
    # Centres are at 0.5, 1.5, ...: this box touches the centres of columns 1..2, rows 0..1.
    blocked = rasterize_boxes(spec, [(1.5, 0.5, 2.5, 1.5), (4.9, 3.9, 4.2, 3.2)])
    expected = np.zeros((4, 5), dtype=bool)
    expected[0:2, 1:3] = True
    expected[3, 4] = True  # centre (4.5, 3.5) is inside the second box, given swapped
    np.testing.assert_array_equal(blocked, expected)
    assert not rasterize_boxes(spec, [(1.6, 0.6, 2.4, 1.4)]).any()


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("border", [True, False])
def test_inflation_matches_brute_force(seed: int, border: bool) -> None:
    rng = np.random.default_rng(seed)
    blocked = rng.random((12, 15)) < 0.04
    cell_m = 0.05
    radius_m = float(rng.choice([0.0, 0.05, 0.0707, 0.1, 0.12, 0.2]))
    inflated = inflate_obstacles(blocked, radius_m, cell_m, border_blocked=border)
    expected = _brute_force_inflation(blocked, radius_m / cell_m, border)
    np.testing.assert_array_equal(inflated, expected)


@pytest.mark.parametrize(
    ("radius_m", "cell_m", "cells"),
    [(0.2, 0.1, 13), (0.15, 0.05, 29), (0.0, 0.1, 1), (0.099, 0.1, 1), (0.1, 0.1, 5)],
)
def test_inflation_radius_is_inclusive_and_exact(
    radius_m: float, cell_m: float, cells: int
) -> None:
    # 0.15 / 0.05 = 2.9999999999999996 in floating point: still a 3-cell radius.
    blocked = np.zeros((11, 11), dtype=bool)
    blocked[5, 5] = True
    inflated = inflate_obstacles(blocked, radius_m, cell_m, border_blocked=False)
    radius_cells = round(radius_m / cell_m, 6)
    d_row, d_col = np.mgrid[-5:6, -5:6]
    np.testing.assert_array_equal(inflated, d_row**2 + d_col**2 <= radius_cells**2)
    assert int(inflated.sum()) == cells


def test_border_blocks_the_edge_band() -> None:
    free = np.zeros((6, 8), dtype=bool)
    inflated = inflate_obstacles(free, 0.1, 0.1, border_blocked=True)
    expected = np.ones((6, 8), dtype=bool)
    expected[1:-1, 1:-1] = False
    np.testing.assert_array_equal(inflated, expected)
    assert not inflate_obstacles(free, 0.1, 0.1, border_blocked=False).any()


def test_add_obstacle_points_matches_full_inflation() -> None:
    rng = np.random.default_rng(7)
    grid = OccupancyGrid.from_boxes(SPEC, [(0.0, 2.5, 0.3, 3.0)], inflation_radius_m=0.15)
    points = [tuple(p) for p in rng.uniform([-1.0, 2.0], [2.0, 4.0], size=(15, 2))]
    assert grid.add_obstacle_points(points, inflation_radius_m=0.15).size > 0
    np.testing.assert_array_equal(grid.inflated, inflate_obstacles(grid.blocked, 0.15, 0.1))
    for x_m, y_m in points:
        assert grid.blocked[SPEC.world_to_cell(x_m, y_m)]
    before = grid.inflated.copy()
    # Known cells and points off the map change nothing.
    assert grid.add_obstacle_points(points[:3] + [(50.0, 50.0)], inflation_radius_m=0.15).size == 0
    np.testing.assert_array_equal(grid.inflated, before)
