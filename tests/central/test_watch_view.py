"""`swarm watch`'s renderer (central/watch_view.py, central/watch_frame.py), judged by an
oracle of its own: every expected cell is computed here from the scaling the module documents

    s = max(width_m / max_cols, height_m / (2 max_rows)),  cols = ceil(width_m / s),
    rows = ceil(height_m / (2 s)),  col = floor(x / s),  row = rows - 1 - floor(y / (2 s))

(the far edges in the last column and the top row), never by calling the renderer's helpers.
"""

from __future__ import annotations

import math

import pytest
from rich.console import Console

from central.watch_frame import MAP_FIRST_LINE, FrameInfo, frame
from central.watch_view import (
    BoxView,
    FreeAgentView,
    Snapshot,
    TargetView,
    VehicleView,
    ZoneView,
    draw,
)
from messages.vehicle import HealthLevel

# the arrows the module's docstring promises, counter-clockwise from east, written out here
EXPECTED_ARROWS = ["→", "↗", "↑", "↖", "←", "↙", "↓", "↘"]
W_M, H_M = 12.0, 4.0  # a map like the integration test's
COLS, ROWS = 60, 40  # the width limits: s = max(12 / 60, 4 / 80) = 0.2 m


def oracle(w_m: float, h_m: float, max_cols: int, max_rows: int) -> tuple[float, int, int]:
    s = max(w_m / max_cols, h_m / (2 * max_rows))
    return s, math.ceil(round(w_m / s, 9)), math.ceil(round(h_m / (2 * s), 9))


def cell(x_m: float, y_m: float, s: float, cols: int, rows: int) -> tuple[int, int]:
    return rows - 1 - min(math.floor(y_m / (2 * s)), rows - 1), min(math.floor(x_m / s), cols - 1)


def arrows(lines: list[str]) -> list[tuple[int, int, str]]:
    return [(r, c, ch) for r, line in enumerate(lines) for c, ch in enumerate(line)
            if ch in EXPECTED_ARROWS]  # fmt: skip


@pytest.mark.parametrize(
    ("w_m", "h_m", "max_cols", "max_rows"),
    [(12.0, 4.0, 60, 40), (12.0, 4.0, 200, 5), (5.0, 5.0, 40, 40), (3.0, 30.0, 80, 20)],
)
def test_the_map_fills_the_room_it_is_given_with_its_aspect_kept(
    w_m: float, h_m: float, max_cols: int, max_rows: int
) -> None:
    s, cols, rows = oracle(w_m, h_m, max_cols, max_rows)
    grid = draw(Snapshot(width_m=w_m, height_m=h_m), max_cols, max_rows)
    assert (grid.scale.cols, grid.scale.rows) == (cols, rows)
    assert cols <= max_cols and rows <= max_rows and (cols == max_cols or rows == max_rows)
    assert len(grid.chars) == rows and all(len(line) == cols for line in grid.lines())
    # a square box of a quarter of the map's smaller side: twice as many columns as rows
    side = min(w_m, h_m) / 4
    box = BoxView(0.3 * w_m, 0.3 * h_m, 0.3 * w_m + side, 0.3 * h_m + side)
    lines = draw(Snapshot(width_m=w_m, height_m=h_m, boxes=(box,)), max_cols, max_rows).lines()
    box_cols = max(line.count("█") for line in lines)
    box_rows = sum(1 for line in lines if "█" in line)
    # an extent of n cells' worth overlaps ceil(n) cells, or one more where it straddles
    for count, extent in ((box_cols, side / s), (box_rows, side / (2 * s))):
        assert math.ceil(round(extent, 9)) <= count <= math.ceil(round(extent, 9)) + 1


def test_each_vehicle_is_drawn_in_the_cell_of_its_position_edges_included() -> None:
    s, cols, rows = oracle(W_M, H_M, COLS, ROWS)
    points = [(0.5, 0.5), (11.5, 3.5), (6.1, 2.05), (0.0, 0.0), (W_M, H_M), (W_M, 0.0)]
    vehicles = tuple(VehicleView(k + 1, x, y, 0.0) for k, (x, y) in enumerate(points))
    lines = draw(Snapshot(width_m=W_M, height_m=H_M, vehicles=vehicles), COLS, ROWS).lines()
    assert sorted((r, c) for r, c, _ in arrows(lines)) == sorted(
        cell(x, y, s, cols, rows) for x, y in points
    )
    assert cell(W_M, H_M, s, cols, rows) == (0, cols - 1)  # the corner: top row, last column


@pytest.mark.parametrize("k", range(8))
@pytest.mark.parametrize("offset_deg", [0.0, 20.0, -20.0, 360.0])
def test_the_heading_arrow_of_eight_yaws(k: int, offset_deg: float) -> None:
    yaw = math.radians(45.0 * k + offset_deg)  # within 22.5 degrees of sector k
    vehicle = VehicleView(1, 6.0, 2.0, yaw)
    lines = draw(Snapshot(width_m=W_M, height_m=H_M, vehicles=(vehicle,)), COLS, ROWS).lines()
    assert [ch for _, _, ch in arrows(lines)] == [EXPECTED_ARROWS[k]]


def test_a_box_covers_the_cells_of_its_corners_and_no_cell_beyond() -> None:
    s, cols, rows = oracle(W_M, H_M, COLS, ROWS)  # 0.2 m x 0.4 m cells
    box = BoxView(5.5, 1.5, 6.5, 2.5)
    lines = draw(Snapshot(width_m=W_M, height_m=H_M, boxes=(box,)), COLS, ROWS).lines()
    top, left = cell(5.5, 2.5 - 1e-9, s, cols, rows)[0], cell(5.5, 1.5, s, cols, rows)[1]
    bottom, right = cell(6.5 - 1e-9, 1.5, s, cols, rows)  # the point just inside the corner
    for row, col in [(top, left), (top, right), (bottom, left), (bottom, right)]:
        assert lines[row][col] == "█"
    blocks = {(r, c) for r, line in enumerate(lines) for c, ch in enumerate(line) if ch == "█"}
    assert blocks == {(r, c) for r in range(top, bottom + 1) for c in range(left, right + 1)}


def test_nothing_is_drawn_off_the_map_and_a_box_past_its_edge_is_clipped() -> None:
    s, cols, rows = oracle(W_M, H_M, COLS, ROWS)
    snapshot = Snapshot(
        width_m=W_M,
        height_m=H_M,
        boxes=(BoxView(-1.0, -1.0, 0.5, 0.9), BoxView(11.0, 3.0, 20.0, 9.0)),
        vehicles=(VehicleView(1, -0.1, 2.0, 0.0), VehicleView(2, 6.0, H_M + 0.1, 0.0)),
        targets=(TargetView("A", 13.0, 1.0, "pending"), TargetView("B", 6.0, -2.0, "pending")),
        paths={1: ((6.0, 2.0), (20.0, 2.0))},  # leaves the map on the right
    )
    grid = draw(snapshot, COLS, ROWS)
    lines = grid.lines()
    assert len(lines) == rows and all(len(line) == cols for line in lines)
    assert arrows(lines) == [] and not any("o" in line for line in lines)
    blocks = {(r, c) for r, line in enumerate(lines) for c, ch in enumerate(line) if ch == "█"}
    low_left = {(r, c) for r in range(cell(0, 0.9 - 1e-9, s, cols, rows)[0], rows)
                for c in range(cell(0.5 - 1e-9, 0, s, cols, rows)[1] + 1)}  # fmt: skip
    top_right = {(r, c) for r in range(cell(0, 3.0, s, cols, rows)[0] + 1)
                 for c in range(cell(11.0, 0, s, cols, rows)[1], cols)}  # fmt: skip
    assert blocks == low_left | top_right
    row = cell(6.0, 2.0, s, cols, rows)[0]
    first = cell(6.0, 2.0, s, cols, rows)[1]
    assert lines[row][first:] == "·" * (cols - first)  # the path, up to the edge


def test_targets_have_their_status_marker_and_vehicles_their_health_colour() -> None:
    s, cols, rows = oracle(W_M, H_M, COLS, ROWS)
    marks = {"pending": "o", "bidding": "?", "assigned": "@", "reached": "+", "removed": "x"}
    targets = tuple(
        TargetView(status[:3], 1.0 + 2.0 * k, 3.0, status) for k, status in enumerate(marks)
    )
    vehicles = (
        VehicleView(1, 1.0, 1.0, 0.0, HealthLevel.OK),
        VehicleView(2, 3.0, 1.0, 0.0, HealthLevel.DEGRADED),
        VehicleView(3, 5.0, 1.0, 0.0, HealthLevel.CRITICAL),
        VehicleView(4, 7.0, 1.0, 0.0, alive=False),
    )
    grid = draw(Snapshot(width_m=W_M, height_m=H_M, vehicles=vehicles, targets=targets),
                COLS, ROWS)  # fmt: skip
    for target in targets:
        row, col = cell(target.x_m, target.y_m, s, cols, rows)
        assert grid.chars[row][col] == marks[target.status]
    colours = ["green", "yellow", "red", "red"]
    for vehicle, colour in zip(vehicles, colours, strict=True):
        row, col = cell(vehicle.x_m, vehicle.y_m, s, cols, rows)
        assert colour in grid.styles[row][col]
        assert grid.chars[row][col] == ("→" if vehicle.alive else "X")


def test_a_free_agent_is_an_f_bright_when_fresh_dim_when_old_and_a_vehicle_covers_it() -> None:
    s, cols, rows = oracle(W_M, H_M, COLS, ROWS)
    agents = (FreeAgentView("F1", 2.0, 1.0, 0.5), FreeAgentView("F2", 8.0, 3.0, 9.0),
              FreeAgentView("F3", 5.0, 2.0, 0.0))  # fmt: skip
    vehicle = VehicleView(1, 5.0, 2.0, 0.0)  # on F3
    grid = draw(Snapshot(width_m=W_M, height_m=H_M, vehicles=(vehicle,), free_agents=agents),
                COLS, ROWS)  # fmt: skip
    fresh, old, covered = (cell(a.x_m, a.y_m, s, cols, rows) for a in agents)
    assert grid.chars[fresh[0]][fresh[1]] == "F" and "bright" in grid.styles[fresh[0]][fresh[1]]
    assert grid.chars[old[0]][old[1]] == "F" and "dim" in grid.styles[old[0]][old[1]]
    assert grid.chars[covered[0]][covered[1]] == "→"
    assert sum(line.count("F") for line in grid.lines()) == 2


def test_a_zone_shades_its_cells_only_and_labels_them_with_its_owner() -> None:
    s, cols, rows = oracle(W_M, H_M, COLS, ROWS)
    # the zone grid: 1 m cells, 12 x 4; unit 7 owns x < 4 m
    zone = ZoneView(7, 4, 12, 1.0, tuple(c < 4 for _ in range(4) for c in range(12)))
    grid = draw(Snapshot(width_m=W_M, height_m=H_M, zones=(zone,)), COLS, ROWS)
    boundary = math.floor(4.0 / s)  # the first column whose cells' centres are at x > 4 m
    for row in range(rows):
        assert all(grid.styles[row][c] == "" for c in range(boundary, cols))
        assert all(grid.styles[row][c] != "" for c in range(boundary))
    labels = {ch for line in grid.lines() for ch in line if ch != " "}
    assert labels == {"7"}
    assert all(line[boundary:].strip() == "" for line in grid.lines())


def test_the_frame_puts_map_cell_row_col_at_line_first_plus_row_char_one_plus_col() -> None:
    s, cols, rows = oracle(W_M, H_M, COLS, ROWS)
    vehicle = VehicleView(1, 3.3, 1.1, math.pi / 2)
    snapshot = Snapshot(width_m=W_M, height_m=H_M, vehicles=(vehicle,))
    console = Console(color_system=None, width=COLS + 2, record=True, file=open("/dev/null", "w"))
    console.print(frame(snapshot, FrameInfo(sim_time_s=1.5), COLS + 2, ROWS))
    lines = console.export_text().splitlines()
    row, col = cell(3.3, 1.1, s, cols, rows)
    assert lines[MAP_FIRST_LINE + row][1 + col] == "↑"
    assert lines[MAP_FIRST_LINE - 1].startswith("┌") and lines[MAP_FIRST_LINE + rows][0] == "└"
    assert "sim time 1.50 s" in lines[0]
