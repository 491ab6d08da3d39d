"""The live map of `swarm watch` as characters: a pure renderer (no transport, no clock).

From a `Snapshot` (the map, its boxes, the vehicles, targets, planned paths and surveillance
zones) it draws a grid of terminal cells, y up, with the map's aspect kept.

Scaling (MapScale): a terminal cell is about twice as tall as it is wide (CELL_ASPECT = 2),
so a cell stands for s metres of x and 2 s metres of y, with

    s = max(width_m / max_cols, height_m / (CELL_ASPECT * max_rows))

(the largest scale that fits both ways), giving cols = ceil(width_m / s) and rows =
ceil(height_m / (2 s)) cells. The world point (x, y) on the map (0 <= x <= width_m,
0 <= y <= height_m) is in column floor(x / s) and row rows - 1 - floor(y / (2 s)) (row 0 at the
top), the map's far edges (x = width_m, y = height_m) in the last column and the top row. A
point off the map is not drawn. A box covers the columns floor(xmin / s) .. ceil(xmax / s) - 1
and the rows that its y range overlaps likewise: every cell it overlaps with some area.

Layers, each over the one before: zones (a faint background per owner), boxes, planned paths,
targets, free agents where last seen, vehicles.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from messages.vehicle import HealthLevel

CELL_ASPECT = 2.0  # a terminal cell's height over its width
EPS = 1e-9  # cells: what float rounding may add to an exact count (60 / 0.1 * 0.1 = 60.000..1)

# Heading arrows, counter-clockwise from east (yaw 0) in steps of 45 degrees.
ARROWS = ("→", "↗", "↑", "↖", "←", "↙", "↓", "↘")
LOST = "X"  # a vehicle central has lost (liveliness gone, state silent)
BOX, UNKNOWN_BOX, PATH, EMPTY, FREE_AGENT = "█", "▒", "·", " ", "F"
FRESH_S = 2.0  # a free agent seen longer ago than this (sim s) is drawn dim: where it was
TARGET_MARKS = {"pending": "o", "bidding": "?", "assigned": "@", "reached": "+", "removed": "x"}
HEALTH_STYLES = {HealthLevel.OK: "bold green", HealthLevel.DEGRADED: "bold yellow",
                 HealthLevel.CRITICAL: "bold red"}  # fmt: skip
TARGET_STYLES = {"pending": "bold white", "bidding": "bold cyan", "assigned": "bold magenta",
                 "reached": "green", "removed": "dim"}  # fmt: skip
ZONE_BACKGROUNDS = ("on grey15", "on grey19", "on grey23", "on grey27")  # faint, per owner
ZONE_LABEL_EVERY = (2, 4)  # rows, cols: the owner's digit shows on this sparse lattice


@dataclass(frozen=True)
class VehicleView:
    """One vehicle as the watch shows it (world frame, m, rad); stamp_s: the sim time of the
    state it comes from (nan: central's registry only); position_std_m: that state's."""

    vehicle_id: int
    x_m: float
    y_m: float
    yaw_rad: float
    health: HealthLevel = HealthLevel.OK
    mode: str = "idle"
    task_id: str = ""
    alive: bool = True
    faults: tuple[str, ...] = ()
    operator: str = ""
    stamp_s: float = math.nan
    position_std_m: float = math.nan


@dataclass(frozen=True)
class TargetView:
    """One target (world frame, m) with central's status and the unit it went to (0: none)."""

    target_id: str
    x_m: float
    y_m: float
    status: str
    vehicle_id: int = 0


@dataclass(frozen=True)
class FreeAgentView:
    """A free agent (a moving target) where a vehicle's detection sensor last saw it (world
    frame, m), age_s (sim s) before the frame's time."""

    agent_id: str
    x_m: float
    y_m: float
    age_s: float = 0.0


@dataclass(frozen=True)
class ZoneView:
    """A unit's surveillance zone on the map's grid (a Patrol's): rows x cols cells of cell_m
    from the map's origin, row-major with row 0 at y = 0, True inside."""

    vehicle_id: int
    rows: int
    cols: int
    cell_m: float
    cells: tuple[bool, ...]

    def contains(self, x_m: float, y_m: float) -> bool:
        """Whether the world point (m) is in a cell of the zone."""
        row, col = math.floor(y_m / self.cell_m), math.floor(x_m / self.cell_m)
        return 0 <= row < self.rows and 0 <= col < self.cols and self.cells[row * self.cols + col]


@dataclass(frozen=True)
class BoxView:
    """An obstacle box (world frame, m); known: the vehicles' maps have it."""

    xmin_m: float
    ymin_m: float
    xmax_m: float
    ymax_m: float
    known: bool = True


@dataclass(frozen=True)
class Snapshot:
    """Everything one frame shows: the map [0, width_m] x [0, height_m] and what is on it."""

    width_m: float
    height_m: float
    boxes: tuple[BoxView, ...] = ()
    vehicles: tuple[VehicleView, ...] = ()
    targets: tuple[TargetView, ...] = ()
    paths: dict[int, tuple[tuple[float, float], ...]] = field(default_factory=dict)
    zones: tuple[ZoneView, ...] = ()
    free_agents: tuple[FreeAgentView, ...] = ()


@dataclass(frozen=True)
class MapScale:
    """How the map is laid on the terminal's cells (see the module docstring)."""

    width_m: float
    height_m: float
    metres_per_col: float  # s: the x extent of one cell (m); its y extent is CELL_ASPECT * s
    cols: int
    rows: int

    @staticmethod
    def fit(width_m: float, height_m: float, max_cols: int, max_rows: int) -> MapScale:
        """The largest scale at which the map fits max_cols x max_rows cells (both >= 1)."""
        if not (width_m > 0 and height_m > 0 and max_cols >= 1 and max_rows >= 1):
            raise ValueError(
                f"a map of {width_m} x {height_m} m on {max_cols} x {max_rows} cells"
            )
        s = max(width_m / max_cols, height_m / (CELL_ASPECT * max_rows))
        cols = min(max_cols, max(1, math.ceil(width_m / s - EPS)))
        rows = min(max_rows, max(1, math.ceil(height_m / (CELL_ASPECT * s) - EPS)))
        return MapScale(width_m, height_m, s, cols, rows)

    @property
    def metres_per_row(self) -> float:
        return CELL_ASPECT * self.metres_per_col

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int] | None:
        """(row, col) of the world point, row 0 at the top; None off the map."""
        if not (0.0 <= x_m <= self.width_m and 0.0 <= y_m <= self.height_m):
            return None
        col = min(math.floor(x_m / self.metres_per_col), self.cols - 1)
        up = min(math.floor(y_m / self.metres_per_row), self.rows - 1)
        return self.rows - 1 - up, col

    def centre_of(self, row: int, col: int) -> tuple[float, float]:
        """The world point (m) at the centre of cell (row, col)."""
        return (col + 0.5) * self.metres_per_col, (self.rows - 0.5 - row) * self.metres_per_row

    def box_cells(self, box: BoxView) -> tuple[range, range]:
        """(rows, cols) of the cells the box overlaps, clipped to the map."""
        s, t = self.metres_per_col, self.metres_per_row
        first_col, last_col = math.floor(box.xmin_m / s), math.ceil(box.xmax_m / s) - 1
        low, high = math.floor(box.ymin_m / t), math.ceil(box.ymax_m / t) - 1
        cols = range(max(0, first_col), min(self.cols - 1, last_col) + 1)
        rows = range(max(0, self.rows - 1 - high), min(self.rows - 1, self.rows - 1 - low) + 1)
        return rows, cols


def arrow_of(yaw_rad: float) -> str:
    """The arrow of the 45-degree sector nearest to the heading (0: east, counter-clockwise)."""
    return ARROWS[round(yaw_rad / (math.pi / 4)) % 8]


@dataclass
class Grid:
    """A frame's cells: a character and a rich style per cell, row 0 at the top."""

    scale: MapScale
    chars: list[list[str]]
    styles: list[list[str]]

    @staticmethod
    def blank(scale: MapScale) -> Grid:
        return Grid(
            scale,
            [[EMPTY] * scale.cols for _ in range(scale.rows)],
            [[""] * scale.cols for _ in range(scale.rows)],
        )

    def put(self, cell: tuple[int, int] | None, char: str, style: str) -> None:
        if cell is not None:
            row, col = cell
            self.chars[row][col] = char
            self.styles[row][col] = style

    def lines(self) -> list[str]:
        return ["".join(row) for row in self.chars]


def draw(snapshot: Snapshot, max_cols: int, max_rows: int) -> Grid:
    """The map of `snapshot` on at most max_cols x max_rows cells (see the module docstring)."""
    scale = MapScale.fit(snapshot.width_m, snapshot.height_m, max_cols, max_rows)
    grid = Grid.blank(scale)
    _draw_zones(grid, snapshot.zones)
    for box in snapshot.boxes:
        rows, cols = scale.box_cells(box)
        char, style = (BOX, "grey50") if box.known else (UNKNOWN_BOX, "grey35")
        for row in rows:
            for col in cols:
                grid.put((row, col), char, style)
    for points in snapshot.paths.values():
        for cell in path_cells(scale, points):
            grid.put(cell, PATH, "blue")
    for target in snapshot.targets:
        mark = TARGET_MARKS.get(target.status, "o")
        grid.put(scale.cell_of(target.x_m, target.y_m), mark, TARGET_STYLES.get(target.status, ""))
    for agent in snapshot.free_agents:
        style = "bold bright_red" if agent.age_s <= FRESH_S else "dim red"
        grid.put(scale.cell_of(agent.x_m, agent.y_m), FREE_AGENT, style)
    for vehicle in snapshot.vehicles:
        grid.put(scale.cell_of(vehicle.x_m, vehicle.y_m), *vehicle_symbol(vehicle))
    return grid


def vehicle_symbol(vehicle: VehicleView) -> tuple[str, str]:
    """(character, style): its heading's arrow coloured by health, or LOST in dim red."""
    if not vehicle.alive:
        return LOST, "dim red"
    return arrow_of(vehicle.yaw_rad), HEALTH_STYLES[vehicle.health]


def path_cells(scale: MapScale, points: Sequence[tuple[float, float]]) -> list[tuple[int, int]]:
    """The cells a polyline passes through (on the map), sampled at half a cell's width."""
    cells: list[tuple[int, int]] = []
    step = scale.metres_per_col / 2
    for (x0, y0), (x1, y1) in zip(points, points[1:], strict=False):
        n = max(1, math.ceil(math.dist((x0, y0), (x1, y1)) / step))
        for k in range(n + 1):
            cell = scale.cell_of(x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n)
            if cell is not None and (not cells or cells[-1] != cell):
                cells.append(cell)
    if len(points) == 1:
        cell = scale.cell_of(*points[0])
        cells += [cell] if cell is not None else []
    return cells


def _draw_zones(grid: Grid, zones: Iterable[ZoneView]) -> None:
    """Each cell whose centre is in a unit's zone gets that unit's faint background, and the
    owner's last digit on a sparse lattice (so that the zones read without colour too)."""
    scale, (every_row, every_col) = grid.scale, ZONE_LABEL_EVERY
    for k, zone in enumerate(sorted(zones, key=lambda z: z.vehicle_id)):
        style = "dim " + ZONE_BACKGROUNDS[k % len(ZONE_BACKGROUNDS)]
        label = str(zone.vehicle_id % 10)
        # the zone grid's column of each map column's centre, and its row of each map row's
        zone_cols = [math.floor(scale.centre_of(0, c)[0] / zone.cell_m) for c in range(scale.cols)]
        zone_rows = [math.floor(scale.centre_of(r, 0)[1] / zone.cell_m) for r in range(scale.rows)]
        for row, zone_row in enumerate(zone_rows):
            if not 0 <= zone_row < zone.rows:
                continue
            first = zone_row * zone.cols
            for col, zone_col in enumerate(zone_cols):
                if 0 <= zone_col < zone.cols and zone.cells[first + zone_col]:
                    lattice = row % every_row == 0 and col % every_col == 0
                    grid.chars[row][col] = label if lattice else EMPTY
                    grid.styles[row][col] = style
