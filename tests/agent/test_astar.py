"""Tests of grid A* against Dijkstra, and of world-frame planning."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from agent.planning.astar import PlanStatus, astar_grid, plan_path
from agent.planning.grid import GridSpec, OccupancyGrid

SQRT2 = math.sqrt(2.0)
MOVES = [(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if (dr, dc) != (0, 0)]


def _legal_step(blocked: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> float | None:
    """Cost of the move a -> b under the 8-connected no-corner-cutting rule, None if illegal."""
    rows, cols = blocked.shape
    d_row, d_col = b[0] - a[0], b[1] - a[1]
    if (d_row, d_col) not in MOVES or not (0 <= b[0] < rows and 0 <= b[1] < cols):
        return None
    if blocked[a] or blocked[b]:
        return None
    if d_row and d_col:
        if blocked[a[0] + d_row, a[1]] or blocked[a[0], a[1] + d_col]:
            return None
        return SQRT2
    return 1.0


def _dijkstra_length(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> float:
    rows, cols = blocked.shape
    sources, targets, costs = [], [], []
    for r in range(rows):
        for c in range(cols):
            for d_row, d_col in MOVES:
                cost = _legal_step(blocked, (r, c), (r + d_row, c + d_col))
                if cost is not None:
                    sources.append(r * cols + c)
                    targets.append((r + d_row) * cols + c + d_col)
                    costs.append(cost)
    graph = csr_matrix((costs, (sources, targets)), shape=(rows * cols, rows * cols))
    distances = dijkstra(graph, indices=start[0] * cols + start[1])
    return float(distances[goal[0] * cols + goal[1]])


def _random_case(seed: int) -> tuple[np.ndarray, tuple[int, int], tuple[int, int]]:
    rng = np.random.default_rng(seed)
    rows, cols = (int(n) for n in rng.integers(10, 41, size=2))
    blocked = rng.random((rows, cols)) < rng.uniform(0.1, 0.4)
    free = np.argwhere(~blocked)
    first, second = rng.choice(len(free), 2, replace=False)
    start = (int(free[first, 0]), int(free[first, 1]))
    goal = (int(free[second, 0]), int(free[second, 1]))
    return blocked, start, goal


@pytest.mark.parametrize("seed", range(50))
def test_astar_matches_dijkstra(seed: int) -> None:
    blocked, start, goal = _random_case(seed)
    expected = _dijkstra_length(blocked, start, goal)
    path = astar_grid(blocked, start, goal)
    if math.isinf(expected):
        assert path.status is PlanStatus.UNREACHABLE
        assert path.cells == [] and math.isinf(path.length_cells)
        return
    assert path.status is PlanStatus.OK
    assert path.length_cells == pytest.approx(expected, rel=1e-9)
    assert path.cells[0] == start and path.cells[-1] == goal
    steps = zip(path.cells, path.cells[1:], strict=False)
    step_costs = [_legal_step(blocked, a, b) for a, b in steps]
    assert None not in step_costs
    assert math.fsum(c for c in step_costs if c is not None) == pytest.approx(
        path.length_cells, rel=1e-9
    )
    assert 0 < path.expanded <= int((~blocked).sum())


def test_random_cases_include_unreachable_goals() -> None:
    # Guards the comparison above: both outcomes must be exercised by the seeds.
    lengths = [_dijkstra_length(*_random_case(seed)) for seed in range(50)]
    assert any(math.isinf(v) for v in lengths) and not all(math.isinf(v) for v in lengths)


def test_no_corner_cutting_between_touching_obstacles() -> None:
    blocked = np.zeros((3, 3), dtype=bool)
    blocked[0, 1] = blocked[1, 0] = True
    path = astar_grid(blocked, (0, 0), (1, 1))
    assert path.status is PlanStatus.UNREACHABLE
    blocked[1, 0] = False
    path = astar_grid(blocked, (0, 0), (1, 1))
    assert path.cells == [(0, 0), (1, 0), (1, 1)] and path.length_cells == 2.0


def test_statuses() -> None:
    blocked = np.zeros((5, 5), dtype=bool)
    blocked[2, :] = True
    assert astar_grid(blocked, (0, 0), (4, 4)).status is PlanStatus.UNREACHABLE
    assert astar_grid(blocked, (2, 0), (4, 4)).status is PlanStatus.START_BLOCKED
    assert astar_grid(blocked, (0, 0), (2, 3)).status is PlanStatus.GOAL_BLOCKED
    assert astar_grid(blocked, (0, 0), (5, 0)).status is PlanStatus.OUT_OF_BOUNDS
    assert astar_grid(blocked, (-1, 0), (0, 0)).status is PlanStatus.OUT_OF_BOUNDS
    same = astar_grid(blocked, (1, 1), (1, 1))
    assert same.status is PlanStatus.OK and same.cells == [(1, 1)] and same.length_cells == 0.0


def test_open_grid_expands_only_along_the_diagonal() -> None:
    # Tie-breaking toward larger g keeps an open 200 x 200 query cheap.
    path = astar_grid(np.zeros((200, 200), dtype=bool), (0, 0), (199, 199))
    assert path.length_cells == pytest.approx(199 * SQRT2)
    assert path.expanded == 200


SPEC = GridSpec(0.0, 0.0, 0.05, rows=40, cols=60)
WALL = (1.0, 0.0, 1.2, 1.4)  # a wall from the bottom edge, leaving a gap above y = 1.4


def _world_grid() -> OccupancyGrid:
    return OccupancyGrid.from_boxes(SPEC, [WALL], inflation_radius_m=0.15)


def _assert_clear_polyline(grid: OccupancyGrid, points: np.ndarray) -> None:
    """Densely sampled, the polyline's interior stays on cells free of raw obstacles."""
    for a, b in zip(points[:-1], points[1:], strict=True):
        for t in np.linspace(0.0, 1.0, 50):
            x_m, y_m = a + t * (b - a)
            assert not grid.blocked[SPEC.world_to_cell(x_m, y_m)]


def test_plan_path_world_polyline() -> None:
    grid = _world_grid()
    start, goal = (0.4, 0.33), (2.51, 0.42)
    path = plan_path(grid, start, goal)
    assert path.status is PlanStatus.OK
    assert tuple(path.points_xy[0]) == start and tuple(path.points_xy[-1]) == goal
    segments = np.diff(path.points_xy, axis=0)
    assert path.length_m == pytest.approx(float(np.hypot(*segments.T).sum()))
    # Collinear interior points are removed: consecutive segments change direction.
    for u, v in zip(segments[:-1], segments[1:], strict=True):
        assert abs(u[0] * v[1] - u[1] * v[0]) > 1e-12 or float(u @ v) < 0.0
    for x_m, y_m in path.points_xy[1:-1]:
        row, col = SPEC.world_to_cell(x_m, y_m)
        assert (x_m, y_m) == pytest.approx(SPEC.cell_to_world(row, col))
        assert not grid.inflated[row, col]
    assert path.points_xy[:, 1].max() > 1.4 + 0.15  # it goes over the wall, with clearance
    _assert_clear_polyline(grid, path.points_xy)


def test_plan_path_straight_line_has_two_points() -> None:
    path = plan_path(_world_grid(), (0.31, 0.52), (0.79, 0.52))
    assert path.status is PlanStatus.OK
    np.testing.assert_allclose(path.points_xy, [[0.31, 0.52], [0.79, 0.52]])
    assert path.length_m == pytest.approx(0.48)


def test_plan_path_snaps_a_start_in_the_margin() -> None:
    grid = _world_grid()
    start = (0.92, 0.5)  # 8 cm from the wall: inside the 15 cm margin, outside the wall
    assert grid.inflated[SPEC.world_to_cell(*start)]
    path = plan_path(grid, start, (0.3, 0.5))
    assert path.status is PlanStatus.OK
    assert tuple(path.points_xy[0]) == start
    # The second vertex is the free cell nearest the start (centre x 0.825, outside the margin).
    assert path.points_xy[1, 0] == pytest.approx(0.825)
    too_far = plan_path(grid, start, (0.3, 0.5), snap_radius_m=0.05)
    assert too_far.status is PlanStatus.START_BLOCKED


def test_plan_path_failures() -> None:
    grid = _world_grid()
    inside_wall = (1.1, 0.5)
    assert plan_path(grid, inside_wall, (0.3, 0.5), snap_radius_m=0.1).status is (
        PlanStatus.START_BLOCKED
    )
    assert plan_path(grid, (0.3, 0.5), (1.25, 0.5)).status is PlanStatus.GOAL_BLOCKED
    assert plan_path(grid, (0.3, 0.5), (3.5, 0.5)).status is PlanStatus.OUT_OF_BOUNDS
    closed = OccupancyGrid.from_boxes(SPEC, [(1.0, 0.0, 1.2, 2.0)], inflation_radius_m=0.15)
    unreachable = plan_path(closed, (0.3, 0.5), (2.5, 0.5))
    assert unreachable.status is PlanStatus.UNREACHABLE
    assert unreachable.points_xy.shape == (0, 2) and math.isinf(unreachable.length_m)
