"""Surveillance benchmark: time until 95 % of the free area has been seen, by idle units
flying the patrol loops of their zones (division + coverage) against the same units each
flying an independent lawnmower loop over the whole map; and the division's time.

Run: `PYTHONPATH=. .venv/bin/python tests/bench/bench_surveillance.py [--seeds N]` from the
project root. Prints figures only; it asserts nothing about time.

Map: sim/scenarios/city_blocks.toml's six blocks scaled x 40 / 10.8 to a 40 m x 28.1 m city
(streets 4.4 m wide), 0.2 m cells, obstacles inflated by 0.3 m for planning. Units: point
masses at SPEED_MPS along their polylines; each first flies (planned path) to the nearest
vertex of its loop, then loops forever. Sensor: a disc of SENSOR_M around the unit (no
occlusion: a quadrotor looking down). Seen area: free cells whose centre came within
SENSOR_M of a unit, stamped every DT_S. Starts: seeded random free cells, the same for both
methods. Baseline: every unit flies the whole-map coverage loop (same coverage_path, zone =
whole map) from the loop vertex nearest it, in the same direction.

Division timing: 8 units on the same city at 0.1 m (400 x 280 cells) and on a 400 x 400 grid
(40 m square city, 4 x 4 blocks); the peer is the plain (unweighted, unrelocated) geodesic
Voronoi by one multi-source Dijkstra (scipy, min_only), which is fast but unbalanced.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.sparse.csgraph import dijkstra

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from agent.guidance.coverage import coverage_path  # noqa: E402
from agent.planning.astar import PlanStatus, plan_path  # noqa: E402
from agent.planning.grid import GridSpec, OccupancyGrid  # noqa: E402
from central.surveillance.division import divide_area, grid_graph  # noqa: E402

SCALE = 40.0 / 10.8
CITY_BLOCKS = [
    (1.2, 1.2, 3.2, 3.2),
    (4.4, 1.2, 6.4, 3.2),
    (7.6, 1.2, 9.6, 3.2),
    (1.2, 4.4, 3.2, 6.4),
    (4.4, 4.4, 6.4, 6.4),
    (7.6, 4.4, 9.6, 6.4),
]
BOXES = [tuple(v * SCALE for v in b) for b in CITY_BLOCKS]
WIDTH_M, HEIGHT_M = 10.8 * SCALE, 7.6 * SCALE
CELL_M = 0.2
INFLATION_M = 0.3
SENSOR_M = 3.0
SPEED_MPS = 2.0
DT_S = 0.25
T_MAX_S = 3000.0
GOAL_FRACTION = 0.95


def _positions(route_xy: np.ndarray, loop_xy: np.ndarray, steps: int) -> np.ndarray:
    """Positions every DT_S along route then around loop forever: (steps, 2)."""

    def arclength(p: np.ndarray) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))])

    s_route, s_loop = arclength(route_xy), arclength(loop_xy)
    s = SPEED_MPS * DT_S * np.arange(steps)
    on_route = s <= s_route[-1]
    s_in_loop = np.mod(s - s_route[-1], max(s_loop[-1], 1e-9))
    out = np.empty((steps, 2))
    for axis in (0, 1):
        out[on_route, axis] = np.interp(s[on_route], s_route, route_xy[:, axis])
        out[~on_route, axis] = np.interp(s_in_loop[~on_route], s_loop, loop_xy[:, axis])
    return out


def _start_on_loop(grid: OccupancyGrid, start_xy, loop_xy: np.ndarray):
    """(route to the loop's nearest vertex, the loop re-started from that vertex)."""
    k = int(np.argmin(np.hypot(*(loop_xy - start_xy).T)))
    loop = np.vstack([loop_xy[k:-1], loop_xy[: k + 1]])
    route = plan_path(grid, tuple(start_xy), tuple(loop[0]))
    route_xy = route.points_xy if route.status is PlanStatus.OK else np.array([start_xy, loop[0]])
    return route_xy, loop


def _time_to_seen(grid: OccupancyGrid, tracks: list[np.ndarray]) -> float:
    spec = grid.spec
    free = ~grid.blocked
    seen = np.zeros_like(free)
    goal = GOAL_FRACTION * free.sum()
    span = math.ceil(SENSOR_M / CELL_M)
    d_row, d_col = np.mgrid[-span : span + 1, -span : span + 1]
    disc = np.hypot(d_row, d_col) * CELL_M <= SENSOR_M
    for k in range(tracks[0].shape[0]):
        for track in tracks:
            row, col = spec.world_to_cell(*track[k])
            r0, c0 = row - span, col - span
            rs, cs = slice(max(r0, 0), row + span + 1), slice(max(c0, 0), col + span + 1)
            window = disc[rs.start - r0 : rs.stop - r0, cs.start - c0 : cs.stop - c0]
            seen[rs, cs] |= window[: seen[rs, cs].shape[0], : seen[rs, cs].shape[1]]
        if k % 4 == 0 and (seen & free).sum() >= goal:
            return k * DT_S
    return math.inf


def _starts(grid: OccupancyGrid, n: int, seed: int) -> list[tuple[float, float]]:
    cells = np.argwhere(~grid.inflated)
    pick = np.random.default_rng(seed).choice(len(cells), n, replace=False)
    return [grid.spec.cell_to_world(*cells[i]) for i in pick]


def run_coverage(seeds: int) -> None:
    spec = GridSpec.covering(WIDTH_M, HEIGHT_M, CELL_M)
    grid = OccupancyGrid.from_boxes(spec, BOXES, INFLATION_M)
    free = ~grid.blocked
    steps = round(T_MAX_S / DT_S)
    whole = coverage_path(grid, free, SENSOR_M)
    print(f"city {WIDTH_M:.1f} x {HEIGHT_M:.1f} m, {spec.rows} x {spec.cols} cells of {CELL_M} m,")
    print(
        f"sensor radius {SENSOR_M} m, speed {SPEED_MPS} m/s; whole-map loop {whole.length_m:.0f} m"
    )
    print("units  seed  division_s  lawnmower_s  ratio  zones_max/min  loop_max_m")
    for n in (1, 2, 4, 8):
        ours, base = [], []
        for seed in range(seeds):
            starts = _starts(grid, n, seed)
            cells = [spec.world_to_cell(*xy) for xy in starts]
            division = divide_area(free, cells, CELL_M)
            tracks_div, tracks_base, loops = [], [], []
            for i, xy in enumerate(starts):
                loop = coverage_path(grid, division.labels == i, SENSOR_M)
                loops.append(loop.length_m)
                route, looped = _start_on_loop(grid, np.array(xy), loop.path_xy)
                tracks_div.append(_positions(route, looped, steps))
                route, looped = _start_on_loop(grid, np.array(xy), whole.path_xy)
                tracks_base.append(_positions(route, looped, steps))
            t_div, t_base = _time_to_seen(grid, tracks_div), _time_to_seen(grid, tracks_base)
            ours.append(t_div)
            base.append(t_base)
            print(
                f"{n:5d} {seed:5d} {t_div:11.1f} {t_base:12.1f} {t_base / t_div:6.2f}"
                f" {division.balance_ratio:14.3f} {max(loops):11.0f}"
            )
        print(
            f"{n:5d}  median {statistics.median(ours):8.1f} {statistics.median(base):12.1f}"
            f" {statistics.median(base) / statistics.median(ours):6.2f}"
        )


def _grid_city(size_m: float, cell_m: float, boxes) -> np.ndarray:
    spec = GridSpec.covering(size_m[0], size_m[1], cell_m)
    return ~OccupancyGrid.from_boxes(spec, boxes, 0.0).blocked


def run_division_timing(repeats: int) -> None:
    square = [
        (3 + 10 * i, 3 + 10 * j, 10 + 10 * i, 10 + 10 * j) for i in range(4) for j in range(4)
    ]
    maps = {
        "city_blocks x3.7, 0.1 m": _grid_city((WIDTH_M, HEIGHT_M), 0.1, BOXES),
        "40 m square city, 0.1 m": _grid_city((40.0, 40.0), 0.1, square),
    }
    print("\ndivision of 8 units (median of repeats; seeds 0..repeats-1)")
    print("map                         cells      ours_s  ratio   plain_voronoi_s  ratio")
    for name, free in maps.items():
        t_ours, t_plain, r_ours, r_plain = [], [], [], []
        graph = grid_graph(free, 0.1)
        for seed in range(repeats):
            cells = np.argwhere(free)
            pick = np.random.default_rng(seed).choice(len(cells), 8, replace=False)
            units = [tuple(int(v) for v in cells[i]) for i in pick]
            began = time.perf_counter()
            division = divide_area(free, units, 0.1, graph=graph)
            t_ours.append(time.perf_counter() - began)
            r_ours.append(division.balance_ratio)
            began = time.perf_counter()
            nodes = [r * free.shape[1] + c for r, c in units]
            _, _, sources = dijkstra(graph, indices=nodes, min_only=True, return_predecessors=True)
            t_plain.append(time.perf_counter() - began)
            labels = sources[free.ravel()]
            areas = np.bincount(np.searchsorted(sorted(nodes), labels), minlength=8)
            r_plain.append(areas.max() / max(areas.min(), 1))
        print(
            f"{name:26s} {free.size:7d} {statistics.median(t_ours):10.2f}"
            f" {statistics.median(r_ours):6.3f} {statistics.median(t_plain):17.2f}"
            f" {statistics.median(r_plain):6.2f}"
        )
    print("(graph build, once per map, not included)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    run_coverage(args.seeds)
    run_division_timing(args.seeds)


if __name__ == "__main__":
    main()
