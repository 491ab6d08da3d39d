"""Independent oracles for tests: shortest paths by scipy's Dijkstra on the same grid rule."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from agent.pipeline.plan import build_grid
from messages.scenario import Scenario

SQRT2 = math.sqrt(2.0)


def grid_graph(blocked: np.ndarray) -> coo_matrix:
    """8-connected graph of the free cells; a diagonal needs both orthogonal neighbours free."""
    rows, cols = blocked.shape
    free = ~blocked
    index = np.arange(rows * cols).reshape(rows, cols)
    sources, targets, weights = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = max(0, -dr), rows - max(0, dr)
        c0, c1 = max(0, -dc), cols - max(0, dc)
        a = free[r0:r1, c0:c1] & free[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
        if dr and dc:
            a &= free[r0 + dr : r1 + dr, c0:c1] & free[r0:r1, c0 + dc : c1 + dc]
        src = index[r0:r1, c0:c1][a]
        dst = index[r0 + dr : r1 + dr, c0 + dc : c1 + dc][a]
        cost = SQRT2 if dr and dc else 1.0
        sources += [src, dst]
        targets += [dst, src]
        weights += [np.full(src.size, cost)] * 2
    n = rows * cols
    return coo_matrix(
        (np.concatenate(weights), (np.concatenate(sources), np.concatenate(targets))),
        shape=(n, n),
    )


def dijkstra_lengths(blocked: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """Path length in cells from `start` to every cell (inf where unreachable), shape of blocked."""
    graph = grid_graph(blocked).tocsr()
    distances = dijkstra(graph, indices=start[0] * blocked.shape[1] + start[1])
    return np.asarray(distances).reshape(blocked.shape)


def nearest_free(blocked: np.ndarray, cell: tuple[int, int]) -> tuple[int, int]:
    free = np.argwhere(~blocked)
    best = free[np.argmin(np.hypot(free[:, 0] - cell[0], free[:, 1] - cell[1]))]
    return int(best[0]), int(best[1])


def closest_unit_by_dijkstra(
    scenario: Scenario,
    inflation_m: float,
    units_xy: dict[int, tuple[float, float]],
    target_xy: tuple[float, float],
) -> list[tuple[float, int]]:
    """(length m, unit) sorted: each unit's shortest grid path to the target, by Dijkstra."""
    grid = build_grid(scenario, inflation_m)
    goal = grid.spec.world_to_cell(*target_xy)
    lengths = dijkstra_lengths(grid.inflated, nearest_free(grid.inflated, goal))
    ranked = []
    for unit, (x, y) in units_xy.items():
        cell = nearest_free(grid.inflated, grid.spec.world_to_cell(x, y))
        ranked.append((float(lengths[cell]) * grid.spec.cell_m, unit))
    return sorted(ranked)


def data_dir() -> Path | None:
    """The benchmark data folder: $ZENSWARM_DATA, else ../shared/data beside the project."""
    env = os.environ.get("ZENSWARM_DATA")
    candidate = Path(env) if env else Path(__file__).resolve().parents[2] / "shared" / "data"
    return candidate if candidate.is_dir() else None
