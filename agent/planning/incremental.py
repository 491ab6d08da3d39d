"""Incremental replanning toward a fixed goal while obstacles appear (paper section II.B).

The graph and costs are those of `astar.astar_grid` (8-connected, orthogonal 1, diagonal
sqrt(2), a diagonal step only when both orthogonal cells it passes between are free: the
MovingAI rule). The search runs backward, from the goal toward the vehicle, and its tree is
kept between queries (the repair of D* Extra Lite, Przybylski and Putz-Leszczynska 2017):

- Every node reached holds g, its exact-or-upper-bound distance to the goal, and a parent one
  step nearer the goal. Closed nodes hold exact distances; open nodes form the frontier.
- Obstacles are only ever added, so distances only grow. A node whose parent chain avoids the
  changed cells and edges keeps a path of the same length, hence keeps its exact distance.
  Only the subtrees hanging below a newly blocked cell, or below a diagonal edge that now cuts
  a corner, are cut: their nodes are forgotten, and those next to the surviving closed region
  are reopened from their best closed neighbour, which restores the frontier.
- The heuristic is the octile distance to the current start. When the start moves, the open
  list is re-keyed for it (cost: its size, not the map's), and the search resumes until the
  start is closed. A consistent heuristic and a complete frontier make that distance optimal
  whatever the heuristic used when the other nodes were closed. A start already closed (the
  vehicle moved along its path and nothing cut it) costs no expansion at all.

The inner loops are compiled by numba (cached on disk after the first call) over flat arrays
of a grid padded by a blocked ring, as in `jps.py`; no allocation per query.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from agent.planning.astar import GridPath, PlanStatus
from agent.planning.heap import sift_down, sift_up
from agent.planning.jps import _octile

SQRT2 = math.sqrt(2.0)

# Node states.
UNSEEN, OPEN, CLOSED, CUT = 0, 1, 2, 3

# The 8 moves as (row step, column step); straight ones first.
MOVES = ((-1, 0), (0, 1), (1, 0), (0, -1), (-1, -1), (-1, 1), (1, -1), (1, 1))


@njit(cache=True)
def _steps(width: int) -> tuple:
    """Flat offsets of the 8 moves, and of the row and column cells a diagonal passes between.

    Kernels index these arrays: indexing the MOVES tuple with a loop variable is much slower."""
    offset = np.empty(8, dtype=np.int64)
    side_row = np.empty(8, dtype=np.int64)
    side_col = np.empty(8, dtype=np.int64)
    for k in range(8):
        d_row, d_col = MOVES[k]
        offset[k], side_row[k], side_col[k] = d_row * width + d_col, d_row * width, d_col
    return offset, side_row, side_col


@njit(cache=True)
def _search(
    free: np.ndarray,
    width: int,
    state: np.ndarray,
    g: np.ndarray,
    parent: np.ndarray,
    keys: np.ndarray,
    tie: np.ndarray,
    nodes: np.ndarray,
    pos: np.ndarray,
    size: int,
    start: int,
) -> tuple:
    """Resume the backward A* until `start` is closed or the open list is empty.

    The heap must be keyed for `start`. Returns (new heap size, nodes expanded)."""
    offset, side_row, side_col = _steps(width)
    expanded = 0
    while size > 0 and state[start] != CLOSED:
        node = nodes[0]
        pos[node] = -1
        size -= 1
        if size > 0:
            keys[0], tie[0], nodes[0] = keys[size], tie[size], nodes[size]
            sift_down(keys, tie, nodes, pos, size, 0)
        state[node] = CLOSED
        expanded += 1
        g_node = g[node]
        for k in range(8):
            neighbour = node + offset[k]
            if not free[neighbour] or state[neighbour] == CLOSED:
                continue
            if k >= 4:  # diagonal
                if not (free[node + side_row[k]] and free[node + side_col[k]]):
                    continue  # would cut a corner
                g_new = g_node + SQRT2
            else:
                g_new = g_node + 1.0
            if g_new < g[neighbour]:
                g[neighbour], parent[neighbour], state[neighbour] = g_new, node, OPEN
                i = pos[neighbour]
                if i < 0:
                    i = size
                    size += 1
                keys[i] = g_new + _octile(neighbour, start, width)
                tie[i], nodes[i] = g_new, neighbour
                sift_up(keys, tie, nodes, pos, i)
    return size, expanded


@njit(cache=True)
def _cut_subtrees(
    width: int, state: np.ndarray, parent: np.ndarray, new_blocked: np.ndarray, cut: np.ndarray
) -> int:
    """Mark CUT every reached node whose parent chain uses a newly blocked cell or a diagonal
    edge that now cuts a corner; cut[:count] lists them. Returns count."""
    offset = _steps(width)[0]  # straight ones first, clockwise: consecutive are perpendicular
    count = 0
    for i in range(new_blocked.shape[0]):
        cell = new_blocked[i]
        if state[cell] == OPEN or state[cell] == CLOSED:
            state[cell] = CUT
            cut[count] = cell
            count += 1
        for k in range(8):
            # a diagonal tree edge between two orthogonal neighbours passes beside the cell
            child = cell + offset[k // 2]
            node = cell + offset[(k // 2 + (1 if k % 2 == 0 else 3)) % 4]
            reached = state[child] == OPEN or state[child] == CLOSED
            if reached and parent[child] == node:
                state[child] = CUT
                cut[count] = child
                count += 1
    head = 0
    while head < count:  # the tree below each root: children point to their parent
        node = cut[head]
        head += 1
        for k in range(8):
            child = node + offset[k]
            reached = state[child] == OPEN or state[child] == CLOSED
            if reached and parent[child] == node:
                state[child] = CUT
                cut[count] = child
                count += 1
    return count


@njit(cache=True)
def _reopen(
    free: np.ndarray,
    width: int,
    state: np.ndarray,
    g: np.ndarray,
    parent: np.ndarray,
    nodes: np.ndarray,
    pos: np.ndarray,
    size: int,
    cut: np.ndarray,
    count: int,
) -> int:
    """Forget the cut nodes, then open those beside the closed region from their best closed
    neighbour. New entries are appended unordered: re-key before searching. Returns the size."""
    offset, side_row, side_col = _steps(width)
    for i in range(count):
        node = cut[i]
        state[node], g[node], parent[node] = UNSEEN, np.inf, -1
    for i in range(count):
        node = cut[i]
        if not free[node]:
            continue
        best, best_parent = np.inf, -1
        for k in range(8):
            neighbour = node + offset[k]
            if state[neighbour] != CLOSED:
                continue
            if k >= 4:  # diagonal
                if not (free[node + side_row[k]] and free[node + side_col[k]]):
                    continue
                candidate = g[neighbour] + SQRT2
            else:
                candidate = g[neighbour] + 1.0
            if candidate < best:
                best, best_parent = candidate, neighbour
        if best_parent >= 0:
            state[node], g[node], parent[node] = OPEN, best, best_parent
            if pos[node] < 0:
                nodes[size], pos[node] = node, size
                size += 1
    return size


@njit(cache=True)
def _rekey(
    width: int,
    state: np.ndarray,
    g: np.ndarray,
    keys: np.ndarray,
    tie: np.ndarray,
    nodes: np.ndarray,
    pos: np.ndarray,
    size: int,
    start: int,
) -> int:
    """Drop entries that are no longer open, key the rest for `start`, heapify. Returns size."""
    kept = 0
    for i in range(size):
        node = nodes[i]
        if state[node] == OPEN:
            nodes[kept], tie[kept] = node, g[node]
            keys[kept] = g[node] + _octile(node, start, width)
            pos[node] = kept
            kept += 1
        else:
            pos[node] = -1
    for i in range((kept >> 1) - 1, -1, -1):
        sift_down(keys, tie, nodes, pos, kept, i)
    return kept


@njit(cache=True)
def _trace(parent: np.ndarray, start: int, out: np.ndarray) -> int:
    """The parent chain from start to the goal into out; returns its number of cells."""
    count = 0
    node = start
    while node >= 0:
        out[count] = node
        count += 1
        node = parent[node]
    return count


class IncrementalPlanner:
    """Optimal paths to one fixed goal, repaired (not recomputed) as obstacles are added.

    blocked: bool (rows, cols), True = not traversable; copied. goal: (row, col). A goal out
    of bounds or blocked is not an error here: plan() reports it, as `astar.astar_grid` does.
    """

    def __init__(self, blocked: np.ndarray, goal: tuple[int, int]) -> None:
        grid = np.asarray(blocked, dtype=bool)
        if grid.ndim != 2:
            raise ValueError(f"blocked must be a 2-D array, got shape {grid.shape}")
        self._rows, self._cols = grid.shape
        self._width = self._cols + 2
        padded = np.zeros((self._rows + 2, self._width), dtype=np.uint8)
        padded[1:-1, 1:-1] = ~grid
        self._free = padded.ravel()
        size = self._free.size
        self._state = np.zeros(size, dtype=np.uint8)
        self._g = np.full(size, np.inf)
        self._parent = np.full(size, -1, dtype=np.int64)
        # Indexed binary heap: every node at most once, so `size` entries always suffice.
        self._keys = np.zeros(size)
        self._tie = np.zeros(size)
        self._nodes = np.zeros(size, dtype=np.int64)
        self._pos = np.full(size, -1, dtype=np.int64)
        self._heap_size = 0
        self._scratch = np.zeros(size, dtype=np.int64)  # cut nodes, then the traced path
        self._pending: list[np.ndarray] = []
        self._keyed_for = -1  # the start the heap keys were computed for
        self._goal = (int(goal[0]), int(goal[1]))
        self._goal_index = -1
        self.last_cut = 0  # nodes cut from the tree by the last plan()'s repair
        if self._in_bounds(self._goal):
            self._goal_index = self._index(self._goal)
            if self._free[self._goal_index]:
                t = self._goal_index
                self._g[t], self._state[t] = 0.0, OPEN
                self._nodes[0], self._pos[t] = t, 0
                self._heap_size = 1

    @property
    def goal(self) -> tuple[int, int]:
        return self._goal

    @property
    def blocked(self) -> np.ndarray:
        """The planner's current map: bool (rows, cols), True = blocked (a copy)."""
        return self._free.reshape(self._rows + 2, self._width)[1:-1, 1:-1] == 0

    def _in_bounds(self, cell: tuple[int, int]) -> bool:
        return 0 <= cell[0] < self._rows and 0 <= cell[1] < self._cols

    def _index(self, cell: tuple[int, int]) -> int:
        return (cell[0] + 1) * self._width + cell[1] + 1

    def add_obstacles(self, cells: Sequence[tuple[int, int]]) -> None:
        """Mark cells (row, col) blocked; the next plan() repairs. Cells already blocked are
        ignored; a cell out of bounds raises ValueError and leaves the map unchanged."""
        array = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        outside = (array[:, 0] < 0) | (array[:, 0] >= self._rows)
        outside |= (array[:, 1] < 0) | (array[:, 1] >= self._cols)
        if outside.any():
            row, col = (int(v) for v in array[np.argmax(outside)])
            raise ValueError(
                f"obstacle cell {(row, col)} is outside the {self._rows} x {self._cols} map"
            )
        indices = np.unique((array[:, 0] + 1) * self._width + array[:, 1] + 1)
        newly = indices[self._free[indices] != 0]
        if newly.size:
            self._free[newly] = 0
            self._pending.append(newly)

    def plan(self, start: tuple[int, int]) -> GridPath:
        """Shortest path of cells from start to the goal on the current map; statuses as
        `astar.astar_grid`. `expanded` counts the nodes this call closed (0 when the start is
        already closed and its path untouched)."""
        start = (int(start[0]), int(start[1]))
        if not (self._in_bounds(start) and self._goal_index >= 0):
            return GridPath(PlanStatus.OUT_OF_BOUNDS, [], math.inf, 0)
        s = self._index(start)
        if not self._free[s]:
            return GridPath(PlanStatus.START_BLOCKED, [], math.inf, 0)
        if not self._free[self._goal_index]:
            return GridPath(PlanStatus.GOAL_BLOCKED, [], math.inf, 0)
        self.last_cut = 0
        if self._pending:
            self._repair(np.concatenate(self._pending))
        expanded = 0 if self._state[s] == CLOSED else self._resume(s)
        if self._state[s] != CLOSED:
            return GridPath(PlanStatus.UNREACHABLE, [], math.inf, expanded)
        count = _trace(self._parent, s, self._scratch)
        chain = self._scratch[:count]
        rows, cols = (chain // self._width - 1).tolist(), (chain % self._width - 1).tolist()
        cells = list(zip(rows, cols, strict=True))
        return GridPath(PlanStatus.OK, cells, float(self._g[s]), expanded)

    def _resume(self, s: int) -> int:
        """Re-key the open list for start index s if needed, then search until s is closed or
        the open list is empty; returns the nodes expanded."""
        if self._keyed_for != s:
            self._heap_size = _rekey(
                self._width,
                self._state,
                self._g,
                self._keys,
                self._tie,
                self._nodes,
                self._pos,
                self._heap_size,
                s,
            )
            self._keyed_for = s
        self._heap_size, expanded = _search(
            self._free,
            self._width,
            self._state,
            self._g,
            self._parent,
            self._keys,
            self._tie,
            self._nodes,
            self._pos,
            self._heap_size,
            s,
        )
        return int(expanded)

    def _repair(self, new_blocked: np.ndarray) -> None:
        """Cut the tree below the new obstacles and restore the frontier (heap left unkeyed)."""
        self._pending.clear()
        count = _cut_subtrees(self._width, self._state, self._parent, new_blocked, self._scratch)
        self._heap_size = _reopen(
            self._free,
            self._width,
            self._state,
            self._g,
            self._parent,
            self._nodes,
            self._pos,
            self._heap_size,
            self._scratch,
            count,
        )
        self._keyed_for = -1
        self.last_cut = int(count)
