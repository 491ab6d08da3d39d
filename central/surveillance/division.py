"""Division of the free area among the idle units (paper section II.C.4), by path distance.

Method: a geodesic Voronoi partition with additive weights. Cell c goes to the zone i that
minimises d_i(c) - w_i, where d_i is the shortest path length (m) from zone i's seed on the
8-connected grid of free cells (no corner cutting, as the planner; scipy.sparse.csgraph
.dijkstra from each seed) and w_i a weight (m).

1. Seeds: first the units' cells; then ``relocations`` geodesic Lloyd steps move each seed to
   its zone's centre (the zone's cell nearest its centroid; the zones of a Lloyd step are the
   plain geodesic Voronoi cells, by one multi-source Dijkstra), so that units bunched
   together do not leave one of them a sliver that no weight can widen.
2. Weights: from 0 (the plain geodesic Voronoi partition), iterated to balance the areas::

       w_i <- w_i + r (A_target - A_i) / L_i * cell_m

   with areas A in cells, A_target = (free cells reached) / n, L_i the length (cells) of zone
   i's border with the others (moving w_i alone moves that border by w_i / 2, so changes A_i
   by about L_i w_i / 2) and r = 1 (half that single-zone step: all weights move at once).
   Each zone's step is capped, at most 0.1 s_0 (s_0 the side, m, of a square of area
   A_target), so a small zone with a short border cannot leap over its neighbours; the cap
   halves when the zone's deficit changes sign and regrows by 20 % otherwise (Rprop).
   Iteration stops at the first partition whose largest-over-smallest area ratio is <=
   balance_tolerance, else after max_iterations, returning the best partition seen.
3. Zones to units: the assignment of least total unit-to-seed path length (Hungarian), so a
   unit may start a little outside its zone.

Every zone is connected, whatever the weights. If c is in zone i, every cell c' on a shortest
path from seed i to c is too: d_i(c') = d_i(c) - d(c', c) and, for any j, d_j(c') >= d_j(c) -
d(c', c), so d_i(c') - w_i <= d_j(c') - w_j; ties go to the lowest index and the set of tied
zones can only shrink along the path, so the lowest stays the winner. Each weight iteration is
an argmin over (n, cells); re-dividing when a unit leaves or joins is one more call,
deterministic (no randomness; ties to the lowest index). Time for 8 units on a 400 x 400
grid: about 0.5 s on the shared 2-core machine (tests/bench/bench_surveillance.py), mostly
the 8 Dijkstra runs; build grid_graph once per map and pass it in.

Cells are (row, col) of a grid as in agent/planning/grid.py; ``free`` is True where a unit can
go. Labels: index into unit_cells, -1 for blocked cells and free cells no unit can reach.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment
from scipy.sparse import coo_matrix, csr_matrix
from scipy.sparse.csgraph import dijkstra

# Relaxation of the weight update (a full step overshoots: all weights move together).
_RELAXATION = 1.0
# Largest weight step, as a fraction of a balanced zone's side.
_CAP_FRACTION = 0.1


@dataclass(frozen=True)
class Division:
    """labels (rows, cols) int: zone index per cell, -1 if blocked or unreached;
    weights_m (n,): additive weights; areas_cells (n,); balance_ratio: largest over smallest
    zone area (inf if a zone is empty); iterations: weight updates done; seed_cells: the
    seed (row, col) of each unit's zone (a cell of c goes to the unit minimising
    d(seed, c) - w)."""

    labels: np.ndarray
    weights_m: np.ndarray
    areas_cells: np.ndarray
    balance_ratio: float
    iterations: int
    seed_cells: tuple[tuple[int, int], ...]


def grid_graph(free: np.ndarray, cell_m: float) -> csr_matrix:
    """Undirected graph of the free cells (node = row * cols + col), edge weights in metres:
    cell_m orthogonally, sqrt(2) cell_m diagonally when both cells it passes between are free."""
    free = np.asarray(free, dtype=bool)
    rows, cols = free.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    heads, tails, lengths = [], [], []
    for d_row, d_col in ((0, 1), (1, 0), (1, 1), (1, -1)):
        r0, r1 = 0, rows - d_row
        c0, c1 = max(0, -d_col), cols - max(0, d_col)
        a = free[r0:r1, c0:c1]
        b = free[r0 + d_row : r1 + d_row, c0 + d_col : c1 + d_col]
        ok = a & b
        if d_row and d_col:
            ok &= free[r0 + d_row : r1 + d_row, c0:c1] & free[r0:r1, c0 + d_col : c1 + d_col]
        heads.append(index[r0:r1, c0:c1][ok])
        tails.append(index[r0 + d_row : r1 + d_row, c0 + d_col : c1 + d_col][ok])
        lengths.append(np.full(int(ok.sum()), math.hypot(d_row, d_col) * cell_m))
    head, tail, length = np.concatenate(heads), np.concatenate(tails), np.concatenate(lengths)
    n = rows * cols
    # Both directions stored: dijkstra on a directed graph is faster than directed=False.
    both_head, both_tail = np.concatenate([head, tail]), np.concatenate([tail, head])
    both_length = np.concatenate([length, length])
    return coo_matrix((both_length, (both_head, both_tail)), shape=(n, n)).tocsr()


def geodesic_distances_m(
    graph: csr_matrix, shape: tuple[int, int], sources: Sequence[tuple[int, int]]
) -> np.ndarray:
    """Shortest path length (m) from each source cell to every cell: (n, rows, cols), inf where
    unreachable (blocked cells included)."""
    nodes = [row * shape[1] + col for row, col in sources]
    distances = dijkstra(graph, directed=True, indices=nodes)
    return np.asarray(distances, dtype=float).reshape(len(nodes), *shape)


def _boundary_cells(labels: np.ndarray, n: int) -> np.ndarray:
    """Per zone, the number of 4-neighbour cell pairs it shares with another zone."""
    counts = np.zeros(n)
    for a, b in ((labels[:, :-1], labels[:, 1:]), (labels[:-1, :], labels[1:, :])):
        edge = (a != b) & (a >= 0) & (b >= 0)
        counts += np.bincount(a[edge], minlength=n) + np.bincount(b[edge], minlength=n)
    return counts


def _ratio(areas: np.ndarray) -> float:
    return math.inf if areas.min() == 0 else float(areas.max() / areas.min())


def _distinct_free_cells(
    free: np.ndarray, unit_cells: Sequence[tuple[int, int]]
) -> list[tuple[int, int]]:
    """Each unit's cell, or when it is blocked or already taken by an earlier unit, the
    nearest free cell not taken (Euclidean in cells, first in row-major order on ties)."""
    if not free.any() or len(unit_cells) > int(free.sum()):
        raise ValueError("fewer free cells than units")
    taken: set[tuple[int, int]] = set()
    out = []
    free_cells = np.argwhere(free)
    for row, col in unit_cells:
        cell = (int(row), int(col))
        inside = 0 <= cell[0] < free.shape[0] and 0 <= cell[1] < free.shape[1]
        if not (inside and free[cell]) or cell in taken:
            order = np.argsort(((free_cells - np.array(cell)) ** 2).sum(axis=1), kind="stable")
            cell = next(
                (int(r), int(c)) for r, c in free_cells[order] if (int(r), int(c)) not in taken
            )
        taken.add(cell)
        out.append(cell)
    return out


def _nearest_seed_labels(
    graph: csr_matrix, shape: tuple[int, int], seeds: Sequence[tuple[int, int]]
) -> np.ndarray:
    """Plain geodesic Voronoi labels (index into seeds, -1 unreached) by one multi-source
    Dijkstra: what a Lloyd step needs, several times cheaper than a Dijkstra per seed."""
    nodes = [row * shape[1] + col for row, col in seeds]
    _, _, sources = dijkstra(
        graph, directed=True, indices=nodes, min_only=True, return_predecessors=True
    )
    seed_index = np.full(shape[0] * shape[1], -1, dtype=np.intp)
    seed_index[nodes] = np.arange(len(nodes))
    return np.where(sources >= 0, seed_index[np.maximum(sources, 0)], -1).reshape(shape)


def _relocated_seeds(labels: np.ndarray, n: int) -> list[tuple[int, int]]:
    """Per zone, its cell nearest (Euclidean, in cells) to the zone's centroid."""
    seeds = []
    for i in range(n):
        cells = np.argwhere(labels == i)
        centroid = cells.mean(axis=0)
        nearest = cells[int(np.argmin(((cells - centroid) ** 2).sum(axis=1)))]
        seeds.append((int(nearest[0]), int(nearest[1])))
    return seeds


def _balance(
    distances: np.ndarray, cell_m: float, tolerance: float, max_iterations: int
) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, int]:
    """The weight iteration: (ratio, labels, areas, weights_m, iterations) of the best."""
    n = distances.shape[0]
    reached = np.isfinite(distances).any(axis=0)
    flat = distances[:, reached]  # (n, cells reached)
    target = reached.sum() / n
    labels = np.full(distances.shape[1:], -1, dtype=np.intp)
    weights = np.zeros(n)
    # No step beyond a tenth of a balanced zone's side: a small zone has a short border, and
    # an uncapped step would make it swallow its neighbours.
    cap0_m = _CAP_FRACTION * math.sqrt(target) * cell_m
    caps = np.full(n, cap0_m)
    last_deficit = np.zeros(n)
    best: tuple[float, np.ndarray, np.ndarray, np.ndarray, int] | None = None
    for k in range(max_iterations + 1):
        labels[reached] = np.argmin(flat - weights[:, None], axis=0)
        areas = np.bincount(labels[reached], minlength=n)
        if best is None or _ratio(areas) < best[0]:
            best = (_ratio(areas), labels.copy(), areas, weights.copy(), k)
        if best[0] <= tolerance or k == max_iterations:
            break
        # Moving w_i alone shifts zone i's border by ~w_i / 2, so its area by about
        # border * dw / 2; all weights move at once, hence the half step (relaxation).
        border = np.maximum(_boundary_cells(labels, n), 1.0)
        deficit = target - areas
        # Per zone, the cap halves when its deficit changes sign (it overshot) and grows
        # back by a fifth otherwise, up to cap0_m (the Rprop rule).
        flipped = np.sign(deficit) * np.sign(last_deficit) < 0
        caps = np.where(flipped, 0.5 * caps, np.minimum(1.2 * caps, cap0_m))
        last_deficit = deficit
        step_m = _RELAXATION * deficit / border * cell_m
        weights = weights + np.clip(step_m, -caps, caps)
    assert best is not None
    return best


def divide_area(
    free: np.ndarray,
    unit_cells: Sequence[tuple[int, int]],
    cell_m: float,
    graph: csr_matrix | None = None,
    balance_tolerance: float = 1.05,
    max_iterations: int = 200,
    relocations: int = 4,
) -> Division:
    """Zones of the free cells for the units at unit_cells (row, col). A unit on a blocked
    cell (noise), or on the cell of an earlier unit, starts from the nearest free cell not
    taken, so that no two seeds coincide (two coinciding seeds could not be balanced).

    graph: grid_graph(free, cell_m), passed in to reuse it across calls on the same map.
    relocations: geodesic Lloyd steps on the seeds before balancing (0: the units are the
    seeds); max_iterations 0 with relocations 0 gives the plain geodesic Voronoi partition.
    """
    free = np.asarray(free, dtype=bool)
    if not unit_cells:
        raise ValueError("need at least one unit")
    graph = grid_graph(free, cell_m) if graph is None else graph
    n = len(unit_cells)
    starts = _distinct_free_cells(free, unit_cells)
    seeds = list(starts)
    for _ in range(relocations):
        labels = _nearest_seed_labels(graph, free.shape, seeds)
        if len(np.unique(labels[labels >= 0])) < n:
            break
        moved = _relocated_seeds(labels, n)
        if moved == seeds:
            break
        seeds = moved
    distances = geodesic_distances_m(graph, free.shape, seeds)
    ratio, labels, areas, weights, iterations = _balance(
        distances, cell_m, balance_tolerance, max_iterations
    )
    # Zones to units: the assignment of least total path length from unit to seed.
    cost = np.array([[distances[j][cell] for j in range(n)] for cell in starts])
    cost = np.where(np.isfinite(cost), cost, 1e12)
    units, zones = linear_sum_assignment(cost)
    unit_of_zone = np.empty(n, dtype=np.intp)
    unit_of_zone[zones] = units
    relabelled = np.where(labels >= 0, unit_of_zone[np.maximum(labels, 0)], -1)
    order = np.argsort(unit_of_zone)  # zone index of each unit
    seed_of_unit = tuple(seeds[int(j)] for j in order)
    return Division(relabelled, weights[order], areas[order], ratio, iterations, seed_of_unit)
