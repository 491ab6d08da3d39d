"""Jump point search: optimal 8-connected grid paths, fast enough for a companion computer.

The same graph and costs as `astar.astar_grid` (orthogonal 1, diagonal sqrt(2), a diagonal step
only when both orthogonal cells it passes between are free: the MovingAI rule), so the lengths
are the same, but only "jump points" enter the open list: straight and diagonal runs through
open space are scanned, not expanded. The inner loops are compiled by numba (cached on disk
after the first call); `astar.astar_grid` stays as the pure-Python reference.

Neighbour pruning and forced neighbours are those of JPS for the no-corner-cutting rule: moving
diagonally there are no forced neighbours; moving straight, a side cell is forced when the cell
behind it is blocked (the diagonal that would have reached it is not allowed).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from agent.planning.astar import GridPath, PlanStatus
from agent.planning.heap import pop, sift_up

SQRT2 = math.sqrt(2.0)
_EMPTY = np.zeros(0, dtype=np.int64)


@njit(cache=True, inline="always")
def _octile(a: int, b: int, width: int) -> float:
    dr = abs(a // width - b // width)
    dc = abs(a % width - b % width)
    return max(dr, dc) + (SQRT2 - 1.0) * min(dr, dc)


# The 8 directions as (row step, column step); straight ones first.
DIRECTIONS = ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))


@njit(cache=True)
def _direction_index(d_row: int, d_col: int) -> int:
    for k in range(8):
        if DIRECTIONS[k][0] == d_row and DIRECTIONS[k][1] == d_col:
            return k
    return -1


@njit(cache=True)
def _precompute(free: np.ndarray, width: int, jumps: np.ndarray) -> None:
    """JPS+ distances: jumps[k, n] = j > 0 when the j-th cell from n in direction k is a jump
    point (the ones before it free and plain), or -j <= 0 when j free steps end at a wall or
    at a diagonal step that would cut a corner. The grid is padded by a blocked ring."""
    size = free.shape[0]
    rows = size // width
    for k in range(8):
        d_row, d_col = DIRECTIONS[k]
        step = d_row * width + d_col
        straight = d_row == 0 or d_col == 0
        side = width if d_row == 0 else 1
        k_col = _direction_index(0, d_col)
        k_row = _direction_index(d_row, 0)
        descending = step > 0  # n + step must be computed before n
        for i in range(size):
            n = size - 1 - i if descending else i
            r, c = n // width, n % width
            if r == 0 or r == rows - 1 or c == 0 or c == width - 1 or not free[n]:
                jumps[k, n] = 0
                continue
            m = n + step
            if straight:
                if not free[m]:
                    jumps[k, n] = 0
                    continue
                forced = (free[m + side] and not free[n + side]) or (
                    free[m - side] and not free[n - side]
                )
            else:
                if not (free[m] and free[n + d_row * width] and free[n + d_col]):
                    jumps[k, n] = 0
                    continue
                forced = jumps[k_col, m] > 0 or jumps[k_row, m] > 0
            if forced:
                jumps[k, n] = 1
            elif jumps[k, m] > 0:
                jumps[k, n] = jumps[k, m] + 1
            else:
                jumps[k, n] = jumps[k, m] - 1


@njit(cache=True)
def _successor(jumps: np.ndarray, width: int, node: int, k: int, goal: int) -> int:
    """The jump point (or the goal, or a cell aligned with it) from node in direction k, or -1."""
    d_row, d_col = DIRECTIONS[k]
    distance = jumps[k, node]
    reach = abs(distance)
    r, c = node // width, node % width
    goal_r, goal_c = goal // width, goal % width
    ahead_r, ahead_c = (goal_r - r) * d_row, (goal_c - c) * d_col
    if d_row == 0 or d_col == 0:
        steps = (
            ahead_c if d_row == 0 and goal_r == r else ahead_r if d_col == 0 and goal_c == c else 0
        )
        if 0 < steps <= reach:
            return goal
    elif ahead_r > 0 and ahead_c > 0:
        steps = min(ahead_r, ahead_c)
        if steps <= reach:  # the cell where a straight run can reach the goal
            return node + steps * (d_row * width + d_col)
    if distance > 0:
        return node + distance * (d_row * width + d_col)
    return -1


@njit(cache=True)
def _sign(value: int) -> int:
    return (value > 0) - (value < 0)


@njit(cache=True)
def _search(
    free: np.ndarray,
    jumps: np.ndarray,
    width: int,
    start: int,
    goal: int,
    g: np.ndarray,
    parent: np.ndarray,
    seen: np.ndarray,
    closed: np.ndarray,
    stamp: int,
    keys: np.ndarray,
    tie: np.ndarray,
    nodes: np.ndarray,
    pos: np.ndarray,
) -> tuple:
    """JPS+ from start to goal on a padded grid, with an indexed heap (decrease-key: each node
    in it at most once, so it never outgrows the map). Returns (reached, expanded)."""
    seen[start], g[start], parent[start] = stamp, 0.0, -1
    keys[0], tie[0], nodes[0] = _octile(start, goal, width), 0.0, start
    sift_up(keys, tie, nodes, pos, 0)
    size = 1
    expanded = 0
    directions = np.empty(8, dtype=np.int64)
    while size > 0:
        node, size = pop(keys, tie, nodes, pos, size)
        g_node = g[node]
        closed[node] = stamp
        expanded += 1
        if node == goal:
            return True, expanded
        count = _successor_directions(free, width, node, parent[node], directions)
        for i in range(count):
            jump = _successor(jumps, width, node, directions[i], goal)
            if jump < 0 or closed[jump] == stamp:
                continue
            g_new = g_node + _octile(node, jump, width)
            queued = seen[jump] == stamp
            if queued and g[jump] <= g_new:
                continue
            seen[jump], g[jump], parent[jump] = stamp, g_new, node
            slot = pos[jump] if queued else size
            if not queued:
                size += 1
            keys[slot], tie[slot], nodes[slot] = g_new + _octile(jump, goal, width), g_new, jump
            sift_up(keys, tie, nodes, pos, slot)
    return False, expanded


@njit(cache=True)
def _successor_directions(
    free: np.ndarray, width: int, node: int, parent: int, out: np.ndarray
) -> int:
    """The pruned set of directions (indices into DIRECTIONS) to follow from `node`."""
    count = 0
    if parent < 0:
        for k in range(8):
            out[count] = k
            count += 1
        return count
    d_row = _sign(node // width - parent // width)
    d_col = _sign(node % width - parent % width)
    if d_row != 0 and d_col != 0:
        out[0] = _direction_index(d_row, 0)
        out[1] = _direction_index(0, d_col)
        out[2] = _direction_index(d_row, d_col)
        return 3
    out[count] = _direction_index(d_row, d_col)
    count += 1
    ahead = free[node + d_row * width + d_col]
    for sign in (1, -1):
        # the cells beside the move, and the diagonals past them (when the cell ahead is free)
        side_row, side_col = (sign, 0) if d_row == 0 else (0, sign)
        if free[node + side_row * width + side_col]:
            out[count] = _direction_index(side_row, side_col)
            count += 1
            if ahead:
                out[count] = _direction_index(d_row + side_row, d_col + side_col)
                count += 1
    return count


class JumpPointPlanner:
    """JPS on one grid, with buffers kept between queries (no per-query allocation).

    blocked: bool (rows, cols), True = not traversable; copied, so later edits of the caller's
    array do not show: build a new planner (or call `update`) when the map changes.
    """

    _warm = False

    def __init__(self, blocked: np.ndarray) -> None:
        if not JumpPointPlanner._warm:  # load the compiled code once, outside any timed query
            JumpPointPlanner._warm = True
            JumpPointPlanner(np.zeros((3, 3), dtype=bool)).search((0, 0), (2, 2))
        self.update(blocked)

    def update(self, blocked: np.ndarray) -> None:
        grid = np.asarray(blocked, dtype=bool)
        self.rows, self.cols = grid.shape
        self.width = self.cols + 2
        padded = np.zeros((self.rows + 2, self.width), dtype=np.uint8)
        padded[1:-1, 1:-1] = ~grid
        self.free = padded.ravel()
        size = self.free.size
        self.jumps = np.zeros((8, size), dtype=np.int32)
        _precompute(self.free, self.width, self.jumps)
        if getattr(self, "_size", None) != size:
            self._size = size
            self.g = np.zeros(size)
            self.parent = np.zeros(size, dtype=np.int64)
            self.seen = np.zeros(size, dtype=np.int64)
            self.closed = np.zeros(size, dtype=np.int64)
            self.keys = np.zeros(size)
            self.tie = np.zeros(size)
            self.nodes = np.zeros(size, dtype=np.int64)
            self.pos = np.zeros(size, dtype=np.int64)
            self.stamp = 0

    def _index(self, cell: tuple[int, int]) -> int:
        return (cell[0] + 1) * self.width + cell[1] + 1

    def search(self, start: tuple[int, int], goal: tuple[int, int]) -> GridPath:
        """Shortest path of cells from start to goal; statuses as `astar.astar_grid`."""
        for row, col in (start, goal):
            if not (0 <= row < self.rows and 0 <= col < self.cols):
                return GridPath(PlanStatus.OUT_OF_BOUNDS, [], math.inf, 0)
        s, t = self._index(start), self._index(goal)
        if not self.free[s]:
            return GridPath(PlanStatus.START_BLOCKED, [], math.inf, 0)
        if not self.free[t]:
            return GridPath(PlanStatus.GOAL_BLOCKED, [], math.inf, 0)
        self.stamp += 1
        reached, expanded = _search(
            self.free,
            self.jumps,
            self.width,
            s,
            t,
            self.g,
            self.parent,
            self.seen,
            self.closed,
            self.stamp,
            self.keys,
            self.tie,
            self.nodes,
            self.pos,
        )
        if not reached:
            return GridPath(PlanStatus.UNREACHABLE, [], math.inf, int(expanded))
        return GridPath(PlanStatus.OK, self._cells(t), float(self.g[t]), int(expanded))

    def _cells(self, goal: int) -> list[tuple[int, int]]:
        """Every cell of the path, start to goal: the jump points joined by straight runs."""
        points = []
        node = goal
        while node != -1:
            points.append(node)
            node = int(self.parent[node])
        points.reverse()
        width = self.width
        cells = [(points[0] // width - 1, points[0] % width - 1)]
        for a, b in zip(points, points[1:], strict=False):
            r0, c0, r1, c1 = a // width, a % width, b // width, b % width
            steps = max(abs(r1 - r0), abs(c1 - c0))
            dr, dc = np.sign(r1 - r0), np.sign(c1 - c0)
            cells += [(int(r0 + k * dr - 1), int(c0 + k * dc - 1)) for k in range(1, steps + 1)]
        return cells


def jps_grid(blocked: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> GridPath:
    """One JPS query (builds a planner; keep a JumpPointPlanner for repeated queries)."""
    return JumpPointPlanner(blocked).search(start, goal)
