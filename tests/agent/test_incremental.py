"""The incremental planner stays optimal (against scipy Dijkstra) while obstacles appear and the
start moves along its path, and repairs cost far fewer expansions than fresh searches."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from agent.planning.astar import GridPath, PlanStatus
from agent.planning.incremental import IncrementalPlanner
from tests.oracles import dijkstra_lengths

Cell = tuple[int, int]
ROUNDS = 6


def _random_cell(rng: np.random.Generator, blocked: np.ndarray) -> Cell:
    free = np.argwhere(~blocked)
    row, col = free[rng.integers(len(free))]
    return int(row), int(col)


def _random_world(seed: int) -> tuple[np.random.Generator, np.ndarray, Cell, Cell]:
    rng = np.random.default_rng(seed)
    rows, cols = (int(v) for v in rng.integers(15, 61, size=2))
    blocked = rng.random((rows, cols)) < rng.uniform(0.1, 0.3)
    blocked[0, 0] = False  # at least one free cell
    return rng, blocked, _random_cell(rng, blocked), _random_cell(rng, blocked)


def _assert_valid(blocked: np.ndarray, path: GridPath, start: Cell, goal: Cell) -> None:
    """Legal steps on free cells, start to goal, whose costs add up to the length."""
    cells = path.cells
    assert cells[0] == start and cells[-1] == goal
    assert not any(blocked[cell] for cell in cells)
    total = 0.0
    for (r0, c0), (r1, c1) in zip(cells, cells[1:], strict=False):
        dr, dc = r1 - r0, c1 - c0
        assert max(abs(dr), abs(dc)) == 1
        if dr and dc:
            assert not blocked[r0, c1] and not blocked[r1, c0], "cut a corner"
        total += math.sqrt(2.0) if dr and dc else 1.0
    assert total == pytest.approx(path.length_cells, rel=1e-12, abs=1e-12)


def _assert_optimal(blocked: np.ndarray, path: GridPath, start: Cell, goal: Cell) -> None:
    expected = dijkstra_lengths(blocked, goal)[start]
    if math.isinf(expected):
        assert path.status is PlanStatus.UNREACHABLE
        assert path.cells == [] and math.isinf(path.length_cells)
        return
    assert path.status is PlanStatus.OK
    assert path.length_cells == pytest.approx(expected, rel=1e-9)
    _assert_valid(blocked, path, start, goal)


def _new_obstacles(
    rng: np.random.Generator, blocked: np.ndarray, path: GridPath, keep: tuple[Cell, Cell]
) -> list[Cell]:
    """A sensor's batch: a few cells on the current path, the rest anywhere."""
    on_path = path.cells[1:-1]
    picks = [on_path[int(i)] for i in rng.integers(len(on_path), size=3)] if on_path else []
    picks += [(int(r), int(c)) for r, c in rng.integers(blocked.shape, size=(12, 2))]
    return [cell for cell in picks if cell not in keep]


def _run_rounds(seed: int) -> list[PlanStatus]:
    """Plan, then ROUNDS times: move along the path, add obstacles, replan; check each plan."""
    rng, blocked, start, goal = _random_world(seed)
    planner = IncrementalPlanner(blocked, goal)
    statuses = []
    for _ in range(ROUNDS + 1):
        path = planner.plan(start)
        np.testing.assert_array_equal(planner.blocked, blocked)
        _assert_optimal(blocked, path, start, goal)
        statuses.append(path.status)
        if path.status is PlanStatus.OK and len(path.cells) > 2:
            start = path.cells[int(rng.integers(1, max(2, len(path.cells) // 3)))]
        obstacles = _new_obstacles(rng, blocked, path, keep=(start, goal))
        planner.add_obstacles(obstacles)
        for cell in obstacles:
            blocked[cell] = True
    return statuses


@pytest.mark.parametrize("seed", range(40))
def test_every_replan_equals_dijkstra_on_the_new_map(seed: int) -> None:
    _run_rounds(seed)


def test_the_rounds_see_both_outcomes() -> None:
    # Guards the test above: replans must both succeed and lose the goal.
    statuses = [status for seed in range(40) for status in _run_rounds(seed)]
    assert statuses.count(PlanStatus.OK) > 100
    assert statuses.count(PlanStatus.UNREACHABLE) > 5


@settings(max_examples=150, derandomize=True, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(4, 14), st.integers(4, 14))
def test_small_maps_with_any_obstacle_sequence(seed: int, rows: int, cols: int) -> None:
    rng = np.random.default_rng(seed)
    blocked = rng.random((rows, cols)) < 0.15
    start, goal = (int(rng.integers(rows)), int(rng.integers(cols))), (0, 0)
    blocked[goal] = blocked[start] = False
    planner = IncrementalPlanner(blocked, goal)
    for _ in range(8):
        path = planner.plan(start)
        _assert_optimal(blocked, path, start, goal)
        if path.status is PlanStatus.OK and len(path.cells) > 1:
            start = path.cells[1]
        cells = [(int(r), int(c)) for r, c in rng.integers((rows, cols), size=(3, 2))]
        cells = [cell for cell in cells if cell not in (start, goal)]
        planner.add_obstacles(cells)
        for cell in cells:
            blocked[cell] = True


def test_an_obstacle_beside_a_diagonal_step_reroutes_it() -> None:
    blocked = np.zeros((3, 3), dtype=bool)
    planner = IncrementalPlanner(blocked, (2, 2))
    assert planner.plan((0, 0)).cells == [(0, 0), (1, 1), (2, 2)]
    planner.add_obstacles([(1, 2)])  # beside the step (1, 1) -> (2, 2), not on the path
    blocked[1, 2] = True
    path = planner.plan((0, 0))
    _assert_optimal(blocked, path, (0, 0), (2, 2))
    assert path.length_cells == pytest.approx(2.0 + math.sqrt(2.0))


def test_moving_along_the_path_costs_no_expansion() -> None:
    rng, blocked, _, _ = _random_world(3)
    blocked[:] = rng.random(blocked.shape) < 0.2
    blocked[0, 0] = blocked[-1, -1] = False
    planner = IncrementalPlanner(blocked, (blocked.shape[0] - 1, blocked.shape[1] - 1))
    first = planner.plan((0, 0))
    assert first.status is PlanStatus.OK and first.expanded > 0
    for cell in first.cells[1::5]:
        again = planner.plan(cell)
        assert again.expanded == 0
        assert again.cells == first.cells[first.cells.index(cell) :]


def _far_from(path: GridPath, shape: tuple[int, int], cells: np.ndarray) -> np.ndarray:
    """The cells (N, 2) at Chebyshev distance >= 2 from every cell of the path."""
    on = np.array(path.cells)
    near = np.zeros(shape, dtype=bool)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            rows = np.clip(on[:, 0] + dr, 0, shape[0] - 1)
            cols = np.clip(on[:, 1] + dc, 0, shape[1] - 1)
            near[rows, cols] = True
    return cells[~near[cells[:, 0], cells[:, 1]]]


@pytest.mark.parametrize("seed", range(10))
def test_obstacles_off_the_path_cost_far_less_than_a_fresh_search(seed: int) -> None:
    rng = np.random.default_rng(seed)
    start, goal = (0, 0), (59, 59)
    path = GridPath(PlanStatus.UNREACHABLE, [], math.inf, 0)
    while path.status is not PlanStatus.OK:  # draw maps until one joins start and goal
        blocked = rng.random((60, 60)) < 0.2
        blocked[start] = blocked[goal] = False
        planner = IncrementalPlanner(blocked, goal)
        path = planner.plan(start)
    batch = _far_from(path, blocked.shape, rng.integers(60, size=(40, 2)))
    planner.add_obstacles([(int(r), int(c)) for r, c in batch])
    blocked[batch[:, 0], batch[:, 1]] = True
    start = path.cells[len(path.cells) // 4]
    replan = planner.plan(start)
    fresh = IncrementalPlanner(blocked, goal).plan(start)
    _assert_optimal(blocked, replan, start, goal)
    assert replan.length_cells == pytest.approx(fresh.length_cells, rel=1e-12)
    assert fresh.expanded > 50
    assert replan.expanded <= fresh.expanded // 20


def test_a_wall_across_the_path_is_repaired_for_less_than_a_fresh_search() -> None:
    rng = np.random.default_rng(11)
    replans, fresh_searches = [], []
    for _ in range(10):
        blocked = rng.random((80, 80)) < 0.15
        start, goal = (40, 0), (40, 79)
        blocked[start] = blocked[goal] = False
        planner = IncrementalPlanner(blocked, goal)
        path = planner.plan(start)
        if path.status is not PlanStatus.OK:
            continue
        row, col = path.cells[len(path.cells) // 3]
        wall = [(r, col) for r in range(max(0, row - 8), min(80, row + 9))]
        planner.add_obstacles(wall)
        for cell in wall:
            blocked[cell] = True
        start = path.cells[len(path.cells) // 4]
        replan = planner.plan(start)
        fresh = IncrementalPlanner(blocked, goal).plan(start)
        _assert_optimal(blocked, replan, start, goal)
        replans.append(replan.expanded)
        fresh_searches.append(fresh.expanded)
    assert len(replans) >= 5
    # A small map: the wall shadows much of the search; on 512 x 512 the share is far smaller.
    assert sum(replans) < 0.7 * sum(fresh_searches)
    assert all(r < f for r, f in zip(replans, fresh_searches, strict=True))


@pytest.mark.parametrize(
    ("start", "goal", "status"),
    [
        ((0, 0), (9, 99), PlanStatus.OUT_OF_BOUNDS),
        ((-1, 0), (1, 1), PlanStatus.OUT_OF_BOUNDS),
        ((5, 5), (1, 1), PlanStatus.START_BLOCKED),
        ((1, 1), (5, 5), PlanStatus.GOAL_BLOCKED),
        ((1, 1), (8, 8), PlanStatus.UNREACHABLE),
        ((1, 1), (1, 1), PlanStatus.OK),
    ],
)
def test_statuses(start: Cell, goal: Cell, status: PlanStatus) -> None:
    blocked = np.zeros((10, 10), dtype=bool)
    blocked[5, 5] = True
    blocked[7, :] = True  # a wall: row 8 and below are cut off
    path = IncrementalPlanner(blocked, goal).plan(start)
    assert path.status is status
    if status is PlanStatus.OK:
        assert path.cells == [start] and path.length_cells == 0.0
    else:
        assert path.cells == [] and math.isinf(path.length_cells)


def test_statuses_after_obstacles_appear() -> None:
    blocked = np.zeros((10, 10), dtype=bool)
    planner = IncrementalPlanner(blocked, (9, 9))
    assert planner.plan((0, 0)).status is PlanStatus.OK
    planner.add_obstacles([(r, 4) for r in range(10)])
    lost = planner.plan((0, 0))
    assert lost.status is PlanStatus.UNREACHABLE and lost.expanded > 0
    assert planner.plan((1, 1)).expanded == 0  # the goal's side is already exhausted
    assert planner.plan((9, 8)).status is PlanStatus.OK
    planner.add_obstacles([(9, 8)])
    assert planner.plan((9, 8)).status is PlanStatus.START_BLOCKED
    planner.add_obstacles([(9, 9)])
    assert planner.plan((8, 8)).status is PlanStatus.GOAL_BLOCKED


def test_obstacles_out_of_bounds_are_refused_and_change_nothing() -> None:
    planner = IncrementalPlanner(np.zeros((5, 5), dtype=bool), (4, 4))
    with pytest.raises(ValueError, match=r"\(5, 0\)"):
        planner.add_obstacles([(1, 1), (5, 0)])
    assert not planner.blocked.any()
    planner.add_obstacles([])
    assert planner.plan((0, 0)).length_cells == pytest.approx(4 * math.sqrt(2.0))
