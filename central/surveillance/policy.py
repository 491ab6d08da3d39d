"""Central's surveillance policy (paper II.C.4): the idle units divide the free area.

The idle pool is the set of units with no task (central's free vehicles, patrolling ones
included). Whenever it changes, and once it has stayed unchanged for settle_s (central's
clock), the free area is divided again among its units by division.divide_area (balanced by
path length on the 8-connected grid of the planning map), from the units' reported positions.

The division runs on the cells a unit can stand on (the planning map: obstacles inflated by
the body and its margin); each other cell that is not an obstacle (a strip along the walls
that a unit sees but never enters) goes to the zone of its nearest divided cell (Euclidean),
so the zones cover all the free area and every free cell is some zone's to watch.

Pure: numbers and arrays in, zones out; no clock, no transport.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from agent.planning.grid import OccupancyGrid
from central.surveillance.division import divide_area, grid_graph

# The states of one tick reach central one after another, and at start-up the vehicles come
# up within a few ticks of each other: a pool that has not changed for this long (s) is
# divided, so a burst of changes costs one division, not one per unit.
SETTLE_S = 0.3


@dataclass(frozen=True)
class Zones:
    """unit_ids: the pool, sorted; labels (rows, cols): index into unit_ids per cell, -1 on
    obstacles and cells no unit can reach; divided_areas_cells: each zone's cells on the
    planning map (what divide_area balanced); balance_ratio: the largest over the smallest
    of those (divide_area's); divided_s: when (central's clock, s)."""

    unit_ids: tuple[int, ...]
    labels: np.ndarray
    divided_areas_cells: np.ndarray
    balance_ratio: float
    divided_s: float

    def zone(self, unit_id: int) -> np.ndarray:
        """The unit's zone: bool (rows, cols)."""
        return np.asarray(self.labels == self.unit_ids.index(unit_id), dtype=bool)


class SurveillancePolicy:
    """grid: central's planning map (scenario_grid with the vehicles' inflation)."""

    def __init__(self, grid: OccupancyGrid, settle_s: float = SETTLE_S) -> None:
        self.grid, self.settle_s = grid, settle_s
        self.standable = ~grid.inflated
        self.graph = grid_graph(self.standable, grid.spec.cell_m)
        # Every obstacle-free cell, and its nearest standable cell (indices): the wall strips.
        self.watched = ~grid.blocked
        _, self._nearest = ndimage.distance_transform_edt(~self.standable, return_indices=True)
        self.zones: Zones | None = None
        self.divisions = 0
        self._pool: tuple[int, ...] = ()
        self._changed_s = 0.0

    def update(self, now_s: float, idle_xy: Mapping[int, tuple[float, float]]) -> Zones | None:
        """The idle units and their positions (world m) now: new zones when the pool has
        changed and then settled, else None (the current zones, if any, stand)."""
        pool = tuple(sorted(idle_xy))
        if pool != self._pool:
            self._pool, self._changed_s = pool, now_s
        current = self.zones.unit_ids if self.zones is not None else ()
        # (a nanosecond's slack: sim times in s are sums of ticks, not exact)
        if pool == current or now_s - self._changed_s < self.settle_s - 1e-9:
            return None
        self.zones = self.divide(now_s, {u: idle_xy[u] for u in pool}) if pool else None
        if self.zones is None:
            self.zones = Zones((), np.full(self.watched.shape, -1), np.zeros(0), 1.0, now_s)
        return self.zones

    def divide(self, now_s: float, unit_xy: Mapping[int, tuple[float, float]]) -> Zones:
        """The zones of these units (sorted by id), from their positions (world m)."""
        ids = tuple(sorted(unit_xy))
        spec = self.grid.spec
        cells = [_clamped(spec.world_to_cell(*unit_xy[u]), spec.rows, spec.cols) for u in ids]
        division = divide_area(self.standable, cells, spec.cell_m, graph=self.graph)
        rows, cols = self._nearest
        labels = np.where(self.watched, division.labels[rows, cols], -1)
        self.divisions += 1
        return Zones(ids, labels, division.areas_cells, division.balance_ratio, now_s)


def _clamped(cell: tuple[int, int], rows: int, cols: int) -> tuple[int, int]:
    """A cell inside the grid (a noisy estimate may fall just off the map)."""
    return min(max(cell[0], 0), rows - 1), min(max(cell[1], 0), cols - 1)
