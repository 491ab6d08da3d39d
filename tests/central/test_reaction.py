"""Reactions to a new target: (a) the follower is the idle unit closest by path (checked with
scipy's Dijkstra on a graph built here, not the module's), and the rest re-divide; (b) the
zone owner follows and hands over at each zone crossing of a target on a line."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from agent.planning.grid import GridSpec, rasterize_boxes
from central.surveillance.division import divide_area, grid_graph
from central.surveillance.reaction import closest_idle_unit, zone_reaction

CELL_M = 0.4
SPEC = GridSpec.covering(40.0, 40.0, CELL_M)
CITY = [(3 + 10 * i, 3 + 10 * j, 10 + 10 * i, 10 + 10 * j) for i in range(4) for j in range(4)]
FREE = ~rasterize_boxes(SPEC, CITY)


def _oracle_graph(free: np.ndarray):
    """8-connected, no corner cutting, both directions listed explicitly, built per cell."""
    rows, cols = free.shape
    head, tail, weight = [], [], []
    for r, c in np.argwhere(free):
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rr, cc = r + dr, c + dc
                if (dr, dc) == (0, 0) or not (0 <= rr < rows and 0 <= cc < cols):
                    continue
                if not free[rr, cc] or (dr and dc and not (free[rr, c] and free[r, cc])):
                    continue
                head.append(r * cols + c)
                tail.append(rr * cols + cc)
                weight.append(math.hypot(dr, dc) * CELL_M)
    n = rows * cols
    return coo_matrix((weight, (head, tail)), shape=(n, n)).tocsr()


ORACLE = _oracle_graph(FREE)


@pytest.mark.parametrize("seed", range(6))
def test_closest_idle_unit_by_path(seed: int) -> None:
    rng = np.random.default_rng(seed)
    cells = np.argwhere(FREE)
    picks = rng.choice(len(cells), 7, replace=False)
    units = {10 + k: SPEC.cell_to_world(*cells[p]) for k, p in enumerate(picks[:6])}
    target = SPEC.cell_to_world(*cells[picks[6]])
    idle = [u for u in units if u != 12]  # unit 12 is busy
    reaction = closest_idle_unit(grid_graph(FREE, CELL_M), SPEC, units, idle, target)
    # Oracle: Dijkstra from each idle unit to the target.
    t_row, t_col = SPEC.world_to_cell(*target)
    lengths = {}
    for u in idle:
        r, c = SPEC.world_to_cell(*units[u])
        d = dijkstra(ORACLE, indices=r * SPEC.cols + c)
        lengths[u] = d[t_row * SPEC.cols + t_col]
    best = min(lengths.values())
    assert reaction.follower_id in {u for u, d in lengths.items() if d == pytest.approx(best)}
    assert reaction.path_m == pytest.approx(best)
    assert set(reaction.redivide_ids) == set(idle) - {reaction.follower_id}
    # The remaining units re-divide the whole free area.
    rest = [SPEC.world_to_cell(*units[u]) for u in reaction.redivide_ids]
    division = divide_area(FREE, rest, CELL_M)
    assert np.all(division.labels[FREE] >= 0)


def test_path_not_straight_line_decides() -> None:
    # The block [3, 10] x [3, 10] lies between unit 1 and the target on the street x = 11.5 m.
    target = (11.5, 5.0)
    units = {1: (2.0, 5.0), 2: (11.5, 16.0)}
    # Straight lines: 1 is 9.5 m away, 2 is 11 m. By path 1 must go round the block's corner
    # (2 + 8 + 2.5 = 12.5 m at least), 2 drives 11 m down its street.
    reaction = closest_idle_unit(grid_graph(FREE, CELL_M), SPEC, units, [1, 2], target)
    assert reaction.follower_id == 2
    assert reaction.path_m == pytest.approx(11.0, abs=2 * CELL_M)


def test_zone_owner_follows_and_hands_over_at_each_crossing() -> None:
    units = [
        SPEC.world_to_cell(x, y) for x, y in ((1.5, 1.5), (31.5, 1.5), (1.5, 31.5), (31.5, 31.5))
    ]
    ids = [5, 6, 7, 8]
    division = divide_area(FREE, units, CELL_M)
    follower = None
    handovers = []
    owners = []
    # The target drives along the street y = 1.5 m, then up the street x = 11.5 m.
    path = [(x, 1.5) for x in np.arange(0.5, 32.5, 0.1)] + [
        (11.5, y) for y in np.arange(1.5, 32.5, 0.1)
    ]
    for xy in path:
        reaction = zone_reaction(division.labels, ids, SPEC, follower, xy)
        if reaction.handed_over_from is not None:
            assert reaction.handed_over_from == follower
            assert reaction.returning_to_patrol == (follower,)
            handovers.append((follower, reaction.follower_id))
        follower = reaction.follower_id
        owners.append(ids[division.labels[SPEC.world_to_cell(*xy)]])
        assert follower == owners[-1]
    # Independent count: changes of the owning zone along the path.
    changes = sum(1 for a, b in zip(owners, owners[1:], strict=False) if a != b)
    assert len(handovers) == changes >= 2
