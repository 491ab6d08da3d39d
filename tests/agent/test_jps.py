"""Jump point search (JPS+) gives the same optimal lengths as Dijkstra and the reference A*."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agent.planning.astar import PlanStatus, astar_grid
from agent.planning.jps import JumpPointPlanner, jps_grid
from agent.planning.movingai import load_map, load_scen
from tests.oracles import data_dir, dijkstra_lengths

SAMPLES_PER_MAP = 25


def _random_case(rng: np.random.Generator) -> tuple[np.ndarray, tuple[int, int], tuple[int, int]]:
    rows, cols = (int(v) for v in rng.integers(3, 45, size=2))
    blocked = rng.random((rows, cols)) < rng.uniform(0.0, 0.45)
    free = np.argwhere(~blocked)
    if len(free) < 2:
        blocked[0, 0] = blocked[-1, -1] = False
        free = np.argwhere(~blocked)
    start, goal = (tuple(int(v) for v in free[rng.integers(len(free))]) for _ in range(2))
    return blocked, start, goal  # type: ignore[return-value]


def _assert_valid(blocked: np.ndarray, cells: list[tuple[int, int]], length: float) -> None:
    total = 0.0
    for (r0, c0), (r1, c1) in zip(cells, cells[1:], strict=False):
        dr, dc = r1 - r0, c1 - c0
        assert max(abs(dr), abs(dc)) == 1 and not blocked[r1, c1]
        if dr and dc:
            assert not blocked[r0, c1] and not blocked[r1, c0], "cut a corner"
        total += math.sqrt(2.0) if dr and dc else 1.0
    assert total == pytest.approx(length, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("seed", range(10))
def test_equals_dijkstra_on_random_grids(seed: int) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(30):
        blocked, start, goal = _random_case(rng)
        expected = dijkstra_lengths(blocked, start)[goal]
        path = jps_grid(blocked, start, goal)
        if math.isinf(expected):
            assert path.status is PlanStatus.UNREACHABLE and path.cells == []
            continue
        assert path.status is PlanStatus.OK
        assert path.length_cells == pytest.approx(expected, rel=1e-9)
        assert path.cells[0] == start and path.cells[-1] == goal
        _assert_valid(blocked, path.cells, path.length_cells)


def test_matches_the_reference_astar_and_expands_less() -> None:
    rng = np.random.default_rng(42)
    blocked = rng.random((120, 160)) < 0.2
    blocked[0, 0] = blocked[-1, -1] = False
    planner = JumpPointPlanner(blocked)
    reference = astar_grid(blocked, (0, 0), (119, 159))
    fast = planner.search((0, 0), (119, 159))
    assert fast.length_cells == pytest.approx(reference.length_cells, rel=1e-12)
    assert fast.expanded < reference.expanded


def test_planner_reuse_gives_the_same_answers_as_fresh_planners() -> None:
    rng = np.random.default_rng(7)
    blocked = rng.random((60, 60)) < 0.3
    planner = JumpPointPlanner(blocked)
    free = np.argwhere(~blocked)
    for _ in range(40):
        start, goal = (tuple(int(v) for v in free[rng.integers(len(free))]) for _ in range(2))
        again = planner.search(start, goal)  # type: ignore[arg-type]
        fresh = jps_grid(blocked, start, goal)  # type: ignore[arg-type]
        assert (again.status, again.length_cells) == (fresh.status, fresh.length_cells)


def test_many_jump_points_stay_optimal() -> None:
    blocked = np.zeros((80, 80), dtype=bool)
    blocked[2::4, 2::4] = True  # isolated posts: every one makes forced neighbours
    path = JumpPointPlanner(blocked).search((0, 0), (79, 79))
    expected = dijkstra_lengths(blocked, (0, 0))[79, 79]
    assert path.length_cells == pytest.approx(expected)
    assert path.expanded > 50  # the posts did make jump points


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
def test_statuses(start: tuple[int, int], goal: tuple[int, int], status: PlanStatus) -> None:
    blocked = np.zeros((10, 10), dtype=bool)
    blocked[5, 5] = True
    blocked[7, :] = True  # a wall: row 8 and below are cut off
    path = jps_grid(blocked, start, goal)
    assert path.status is status
    if status is PlanStatus.OK:
        assert path.cells == [start] and path.length_cells == 0.0


def _movingai_maps() -> list[str]:
    folder = data_dir()
    if folder is None:
        return []
    return sorted(p.name for p in (folder / "movingai").glob("*.map"))


@pytest.mark.skipif(
    data_dir() is None,
    reason="benchmark data not found: set ZENSWARM_DATA or put the shared data at ../shared/data",
)
@pytest.mark.parametrize("map_name", _movingai_maps() or ["(none)"])
def test_movingai_sample_is_optimal(map_name: str) -> None:
    folder = data_dir()
    assert folder is not None
    blocked = load_map(folder / "movingai" / map_name)
    queries = load_scen(folder / "movingai" / f"{map_name}.scen")
    picks = np.random.default_rng(len(queries)).choice(len(queries), SAMPLES_PER_MAP, replace=False)
    planner = JumpPointPlanner(blocked)
    hardest = max(queries, key=lambda q: q.bucket)
    for query in [queries[int(i)] for i in picks] + [hardest]:
        path = planner.search(query.start, query.goal)
        assert path.status is PlanStatus.OK
        assert path.length_cells == pytest.approx(query.optimal_length, rel=1e-6)
