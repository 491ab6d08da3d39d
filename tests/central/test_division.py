"""Division of the free area by path distance: a partition of the free cells, connected zones,
the weighted geodesic rule checked against distances from a graph built here, the balance
ratio, determinism, and a wall that makes it differ from a straight-line Voronoi."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage
from scipy.sparse import lil_matrix
from scipy.sparse.csgraph import dijkstra

from agent.planning.grid import GridSpec, rasterize_boxes
from central.surveillance.division import divide_area, grid_graph

CELL_M = 0.4
SPEC = GridSpec.covering(40.0, 40.0, CELL_M)  # 100 x 100 cells
CITY = [(3 + 10 * i, 3 + 10 * j, 10 + 10 * i, 10 + 10 * j) for i in range(4) for j in range(4)]
FREE = ~rasterize_boxes(SPEC, CITY)
EIGHT = np.ones((3, 3), dtype=bool)


def _units(seed: int, n: int) -> list[tuple[int, int]]:
    cells = np.argwhere(FREE)
    pick = np.random.default_rng(seed).choice(len(cells), n, replace=False)
    return [(int(cells[i][0]), int(cells[i][1])) for i in pick]


def _oracle_distances(free: np.ndarray, sources: list[tuple[int, int]]) -> np.ndarray:
    """Dijkstra on a graph built cell by cell here (8 moves, no corner cutting)."""
    rows, cols = free.shape
    graph = lil_matrix((rows * cols, rows * cols))
    for r in range(rows):
        for c in range(cols):
            if not free[r, c]:
                continue
            for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1), (0, -1), (-1, 0), (-1, -1), (-1, 1)):
                rr, cc = r + dr, c + dc
                if not (0 <= rr < rows and 0 <= cc < cols and free[rr, cc]):
                    continue
                if dr and dc and not (free[r + dr, c] and free[r, c + dc]):
                    continue
                graph[r * cols + c, rr * cols + cc] = math.hypot(dr, dc) * CELL_M
    d = dijkstra(graph.tocsr(), indices=[r * cols + c for r, c in sources])
    return d.reshape(len(sources), rows, cols)


@pytest.mark.parametrize(("seed", "n"), [(0, 4), (1, 8), (2, 8), (3, 2)])
def test_partition_connected_balanced_and_by_the_weighted_rule(seed: int, n: int) -> None:
    units = _units(seed, n)
    division = divide_area(FREE, units, CELL_M)
    labels = division.labels
    # Every free cell in exactly one zone (one label per cell, none unlabelled); blocked -1.
    assert np.all(labels[FREE] >= 0) and np.all(labels[FREE] < n)
    assert np.all(labels[~FREE] == -1)
    assert division.areas_cells.sum() == FREE.sum()
    for i in range(n):
        _, components = ndimage.label(labels == i, structure=EIGHT)
        assert components == 1
    # Requirement: the largest zone at most 10 % bigger than the smallest.
    areas = np.bincount(labels[FREE], minlength=n)
    assert areas.max() / areas.min() <= 1.10
    assert division.balance_ratio == pytest.approx(areas.max() / areas.min())
    # The rule: each cell's zone minimises d(seed, c) - w, to rounding.
    d = _oracle_distances(FREE, list(division.seed_cells))
    score = d - division.weights_m[:, None, None]
    chosen = np.take_along_axis(score, np.maximum(labels, 0)[None], axis=0)[0]
    assert np.all(chosen[FREE] <= score.min(axis=0)[FREE] + 1e-9)


def test_deterministic_and_redivision_when_a_unit_leaves() -> None:
    units = _units(5, 4)
    a, b = divide_area(FREE, units, CELL_M), divide_area(FREE, units, CELL_M)
    assert np.array_equal(a.labels, b.labels)
    graph = grid_graph(FREE, CELL_M)
    left = divide_area(FREE, units[:3], CELL_M, graph=graph)
    assert np.all(left.labels[FREE] >= 0) and left.labels.max() == 2
    assert left.balance_ratio <= 1.10


def test_a_wall_makes_it_differ_from_a_straight_line_voronoi() -> None:
    spec = GridSpec.covering(20.0, 20.0, CELL_M)
    wall = [(10.0, 0.0, 10.8, 17.0)]  # a gap above y = 17 m
    free = ~rasterize_boxes(spec, wall)
    a, b = spec.world_to_cell(3.0, 2.0), spec.world_to_cell(12.0, 2.0)  # B just right of it
    plain = divide_area(free, [a, b], CELL_M, max_iterations=0, relocations=0)
    ys, xs = np.mgrid[0 : spec.rows, 0 : spec.cols] * CELL_M + CELL_M / 2
    left_of_wall = free & (xs < 10.0)
    # Straight lines: the bisector x = 7.5 m gives B the strip 7.5 < x < 10 m behind the wall.
    ax, ay = spec.cell_to_world(*a)
    bx, by = spec.cell_to_world(*b)
    euclid_b = np.hypot(xs - bx, ys - by) < np.hypot(xs - ax, ys - ay)
    assert (euclid_b & left_of_wall & (ys < 15.0)).sum() > 100
    # By path, B must go around the wall's top: below 15 m no cell left of the wall is B's.
    assert not np.any((plain.labels == 1) & left_of_wall & (ys < 15.0))
    # Where paths match straight lines (right of the wall and low), both give B.
    assert np.all(plain.labels[free & (xs > 10.8) & (ys < 10.0)] == 1)


def test_units_on_one_cell_or_in_a_block_still_get_balanced_zones() -> None:
    inside_block = SPEC.world_to_cell(5.0, 5.0)  # in the block [3, 10] x [3, 10]
    corner = SPEC.world_to_cell(1.0, 1.0)
    division = divide_area(FREE, [corner, corner, inside_block], CELL_M)
    assert np.all(division.labels[FREE] >= 0)
    assert division.balance_ratio <= 1.10
    assert len(set(division.seed_cells)) == 3
