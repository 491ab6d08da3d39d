"""Tests of 26-connected voxel A* against scipy's Dijkstra, and of world-frame 3D planning."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from agent.planning.astar import PlanStatus
from agent.planning.astar3d import VoxelPlanner, astar_3d, octile_3d, plan_path_3d
from agent.planning.voxel import VoxelGrid, VoxelSpec

STEPS = [d for d in itertools.product((-1, 0, 1), repeat=3) if d != (0, 0, 0)]
Cell = tuple[int, int, int]


def _unit_box(step: Cell) -> list[Cell]:
    """Offsets of the voxels a step spans besides its start: the non-zero masked sub-steps."""
    masks = itertools.product((0, 1), repeat=3)
    return sorted(
        {tuple(m * s for m, s in zip(mask, step, strict=True)) for mask in masks} - {(0, 0, 0)}
    )


def voxel_graph(blocked: np.ndarray) -> coo_matrix:
    """Oracle graph: 26 neighbours, a step legal iff its whole unit box is free, cost sqrt(k)."""
    shape = np.array(blocked.shape)
    free = ~blocked
    index = np.arange(blocked.size).reshape(blocked.shape)
    sources, targets, weights = [], [], []
    for step in STEPS:
        d = np.array(step)
        lo, hi = np.maximum(0, -d), shape - np.maximum(0, d)  # starts whose target is inside
        here = tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))
        legal = free[here].copy()
        for sub in _unit_box(step):
            legal &= free[tuple(slice(a + e, b + e) for a, b, e in zip(lo, hi, sub, strict=True))]
        there = tuple(slice(a + e, b + e) for a, b, e in zip(lo, hi, d, strict=True))
        sources.append(index[here][legal])
        targets.append(index[there][legal])
        weights.append(np.full(int(legal.sum()), math.sqrt(float(np.abs(d).sum()))))
    n = blocked.size
    return coo_matrix(
        (np.concatenate(weights), (np.concatenate(sources), np.concatenate(targets))),
        shape=(n, n),
    )


def dijkstra_lengths(blocked: np.ndarray, start: Cell) -> np.ndarray:
    """Length in voxels from start to every voxel (inf where unreachable), shape of blocked."""
    flat_start = int(np.ravel_multi_index(start, blocked.shape))
    distances = dijkstra(voxel_graph(blocked).tocsr(), indices=flat_start)
    return np.asarray(distances).reshape(blocked.shape)


def _step_cost(blocked: np.ndarray, a: Cell, b: Cell) -> float | None:
    """Cost of a -> b by the rule checked voxel by voxel (independent of voxel_graph)."""
    step = tuple(j - i for i, j in zip(a, b, strict=True))
    if step not in STEPS:
        return None
    for offset in [(0, 0, 0), *_unit_box(step)]:
        cell = tuple(i + e for i, e in zip(a, offset, strict=True))
        if not all(0 <= i < n for i, n in zip(cell, blocked.shape, strict=True)) or blocked[cell]:
            return None
    return math.sqrt(sum(map(abs, step)))


def _assert_valid(blocked: np.ndarray, cells: list[Cell], start: Cell, goal: Cell) -> float:
    assert cells[0] == start and cells[-1] == goal
    total = 0.0
    for a, b in zip(cells, cells[1:], strict=False):
        cost = _step_cost(blocked, a, b)
        assert cost is not None, f"illegal step {a} -> {b}"
        total += cost
    return total


def _random_case(seed: int) -> tuple[np.ndarray, Cell, Cell]:
    rng = np.random.default_rng(seed)
    shape = tuple(int(n) for n in rng.integers(4, 15, size=3))
    blocked = rng.random(shape) < rng.uniform(0.1, 0.4)
    free = np.argwhere(~blocked)
    first, second = rng.choice(len(free), 2, replace=False)
    return blocked, tuple(int(i) for i in free[first]), tuple(int(i) for i in free[second])


@pytest.mark.parametrize("seed", range(40))
def test_matches_dijkstra_on_random_volumes(seed: int) -> None:
    blocked, start, goal = _random_case(seed)
    expected = float(dijkstra_lengths(blocked, start)[goal])
    path = astar_3d(blocked, start, goal)
    if math.isinf(expected):
        assert path.status is PlanStatus.UNREACHABLE and path.cells == []
        assert math.isinf(path.length_cells) and path.expanded > 0
        return
    assert path.status is PlanStatus.OK
    assert path.length_cells == pytest.approx(expected, rel=1e-9)
    cost = _assert_valid(blocked, path.cells, start, goal)
    assert cost == pytest.approx(path.length_cells, rel=1e-9)


@pytest.mark.parametrize("seed", range(5))
def test_a_reused_planner_answers_every_query_like_dijkstra(seed: int) -> None:
    blocked, start, _ = _random_case(100 + seed)
    lengths = dijkstra_lengths(blocked, start)
    planner = VoxelPlanner(blocked)
    rng = np.random.default_rng(seed)
    free = np.argwhere(~blocked)
    for row in rng.choice(len(free), 15):
        goal = tuple(int(i) for i in free[row])
        path = planner.search(start, goal)
        if math.isinf(lengths[goal]):
            assert path.status is PlanStatus.UNREACHABLE
        else:
            assert path.length_cells == pytest.approx(lengths[goal], rel=1e-9)
            _assert_valid(blocked, path.cells, start, goal)


def test_free_volume_lengths_are_octile_distances_and_little_is_expanded() -> None:
    blocked = np.zeros((5, 7, 9), dtype=bool)
    planner = VoxelPlanner(blocked)
    for goal in itertools.product(range(5), range(7), range(9)):
        path = planner.search((0, 0, 0), goal)
        assert path.length_cells == pytest.approx(octile_3d(*goal), rel=1e-12)
        # An exact heuristic and ties toward larger g: mostly the path itself; a few more
        # voxels only where equal f values differ by rounding.
        assert path.expanded < 2 * len(path.cells)


@pytest.mark.parametrize(
    ("wall", "step"),
    [
        ([(0, 1, 0), (0, 0, 1)], (0, 1, 1)),  # two voxels meeting at an edge
        ([(0, 1, 0)], (0, 1, 1)),  # one voxel beside an edge step
        ([(1, 1, 0)], (1, 1, 1)),  # one voxel of the unit box of a corner step
        ([(1, 0, 0)], (1, 1, 1)),
    ],
)
def test_no_cutting_through_edges_or_corners(wall: list[Cell], step: Cell) -> None:
    blocked = np.zeros((2, 2, 2), dtype=bool)
    for cell in wall:
        blocked[cell] = True
    path = astar_3d(blocked, (0, 0, 0), step)
    assert path.status is PlanStatus.OK
    assert len(path.cells) > 2  # not the single step
    _assert_valid(blocked, path.cells, (0, 0, 0), step)


def test_statuses() -> None:
    blocked = np.zeros((3, 4, 5), dtype=bool)
    blocked[0, 0, 1] = True
    blocked[:, 2, :] = True  # a wall across y
    for start, goal in [((-1, 0, 0), (0, 0, 0)), ((0, 0, 0), (0, 0, 5)), ((3, 0, 0), (0, 0, 0))]:
        assert astar_3d(blocked, start, goal).status is PlanStatus.OUT_OF_BOUNDS
    assert astar_3d(blocked, (0, 0, 1), (0, 0, 0)).status is PlanStatus.START_BLOCKED
    assert astar_3d(blocked, (0, 0, 0), (0, 0, 1)).status is PlanStatus.GOAL_BLOCKED
    unreachable = astar_3d(blocked, (0, 0, 0), (2, 3, 4))
    assert unreachable.status is PlanStatus.UNREACHABLE and unreachable.expanded == 2 * 3 * 5 - 1
    same = astar_3d(blocked, (1, 1, 1), (1, 1, 1))
    assert same.status is PlanStatus.OK and same.cells == [(1, 1, 1)]
    assert same.length_cells == 0.0 and same.expanded == 1
    with pytest.raises(ValueError, match="3D"):
        VoxelPlanner(np.zeros((4, 4), dtype=bool))


def test_update_replaces_the_map() -> None:
    blocked = np.zeros((3, 3, 3), dtype=bool)
    planner = VoxelPlanner(blocked)
    assert planner.search((0, 0, 0), (2, 2, 2)).length_cells == pytest.approx(2 * math.sqrt(3))
    blocked[1] = True  # a floor between the layers; the planner holds a copy
    assert planner.search((0, 0, 0), (2, 2, 2)).status is PlanStatus.OK
    planner.update(blocked)
    assert planner.search((0, 0, 0), (2, 2, 2)).status is PlanStatus.UNREACHABLE


def test_large_volume_is_optimal_and_focused() -> None:
    """60 x 60 x 20 voxels, 20 % blocked: A* lengths equal Dijkstra's, and A* closes a small
    part of the voxels Dijkstra settles before reaching the goal (those nearer than it)."""
    rng = np.random.default_rng(60)
    blocked = rng.random((20, 60, 60)) < 0.2
    free = np.argwhere(~blocked)
    pairs = [
        tuple(tuple(int(i) for i in free[j]) for j in rng.choice(len(free), 2)) for _ in "1234"
    ]
    starts = [int(np.ravel_multi_index(start, blocked.shape)) for start, _ in pairs]
    lengths = dijkstra(voxel_graph(blocked).tocsr(), indices=starts).reshape(-1, *blocked.shape)
    planner = VoxelPlanner(blocked)
    expanded, settled = 0, 0
    for (start, goal), to_every in zip(pairs, lengths, strict=True):
        path = planner.search(start, goal)
        assert path.status is PlanStatus.OK
        assert path.length_cells == pytest.approx(to_every[goal], rel=1e-9)
        _assert_valid(blocked, path.cells, start, goal)
        expanded += path.expanded
        settled += int((to_every <= path.length_cells).sum())
    assert expanded < settled // 10


def _world() -> VoxelGrid:
    """10 x 6 x 5 m at 0.5 m: floor 0.5 m, ceiling 4.5 m, a box 2 m deep across the middle."""
    spec = VoxelSpec.covering(10.0, 6.0, 5.0, 0.5)
    box = (4.0, -1.0, -1.0, 6.0, 7.0, 2.5)  # full width in y, up to 2.5 m
    return VoxelGrid.from_boxes(spec, [box], 0.5, floor_m=0.5, ceiling_m=4.5)


def _voxels_along(grid: VoxelGrid, points_xyz: np.ndarray) -> list[Cell]:
    """The voxels of densely sampled points on the polyline."""
    cells = []
    for a, b in zip(points_xyz, points_xyz[1:], strict=False):
        for t in np.linspace(0.0, 1.0, 200):
            cells.append(grid.spec.world_to_voxel(*(a + t * (b - a))))
    return cells


def test_plan_path_3d_goes_over_the_box_never_through_the_margin() -> None:
    grid = _world()
    start, goal = grid.spec.voxel_to_world(3, 6, 2), grid.spec.voxel_to_world(3, 6, 17)
    path = plan_path_3d(grid, start, goal)
    assert path.status is PlanStatus.OK
    assert tuple(path.points_xyz[0]) == start and tuple(path.points_xyz[-1]) == goal
    assert all(not grid.inflated[cell] for cell in _voxels_along(grid, path.points_xyz))
    assert path.points_xyz[:, 2].max() > 2.5  # over the box
    segments = np.linalg.norm(np.diff(path.points_xyz, axis=0), axis=1)
    assert path.length_m == pytest.approx(float(segments.sum()))
    cells = astar_3d(grid.inflated, (3, 6, 2), (3, 6, 17))
    assert path.length_m == pytest.approx(cells.length_cells * grid.spec.cell_m)
    assert len(path.points_xyz) < len(cells.cells)  # collinear voxels dropped
    assert path.expanded == cells.expanded


def test_plan_path_3d_snaps_a_start_in_the_margin_and_reports_failures() -> None:
    grid = _world()
    planner = VoxelPlanner(grid.inflated)
    start = (1.25, 3.25, 0.8)  # above the floor but inside its 0.5 m margin
    assert grid.inflated[grid.spec.world_to_voxel(*start)]
    path = plan_path_3d(grid, start, (9.0, 3.0, 2.0), planner=planner)
    assert path.status is PlanStatus.OK
    assert tuple(path.points_xyz[0]) == start
    snapped = grid.spec.world_to_voxel(*path.points_xyz[1])
    assert not grid.inflated[snapped]
    assert np.allclose(path.points_xyz[1], grid.spec.voxel_to_world(*snapped))
    assert plan_path_3d(grid, (1.0, 3.0, 0.1), (9.0, 3.0, 2.0), 0.3).status is (
        PlanStatus.START_BLOCKED
    )
    assert plan_path_3d(grid, (1.0, 3.0, 2.0), (5.0, 3.0, 1.0)).status is PlanStatus.GOAL_BLOCKED
    for bad in [(11.0, 3.0, 2.0), (1.0, 3.0, math.nan), (1.0, -0.1, 2.0)]:
        assert plan_path_3d(grid, bad, (9.0, 3.0, 2.0)).status is PlanStatus.OUT_OF_BOUNDS
    short = plan_path_3d(grid, (1.1, 3.1, 2.1), (1.2, 3.2, 2.2))
    assert short.status is PlanStatus.OK and len(short.points_xyz) == 2
    assert short.length_m == pytest.approx(math.sqrt(3 * 0.1**2))
    with pytest.raises(ValueError, match="planner"):
        plan_path_3d(grid, start, (9.0, 3.0, 2.0), planner=VoxelPlanner(np.zeros((2, 2, 2), bool)))
