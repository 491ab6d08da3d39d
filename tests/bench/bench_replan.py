"""Replanning after a wall appears across the path: incremental repair vs fresh searches.

Run: `.venv/bin/python tests/bench/bench_replan.py [--repeats N]` from the project root.
Prints figures only; it asserts nothing about time. Every length is checked against scipy's
Dijkstra on the new map and a mismatch ends the run with exit status 1.

Scenario per repetition: plan from start to goal; a wall segment of WALL_CELLS cells appears
across the path about 1/3 of the way along (centre and angle jittered by the repetition's
seed) while the vehicle has moved 1/4 of the way; then replan from the vehicle by
(1) the same IncrementalPlanner (add_obstacles + plan), (2) a fresh IncrementalPlanner on the
new map, (3) the pure-Python reference `astar_grid`, (4) a JumpPointPlanner built on the new
map (build time and query time reported apart). Maps: a seeded 512 x 512 map of random
rectangles, and MovingAI Boston_0_512 when the data is present ($ZENSWARM_DATA/movingai, else
../shared/data/movingai beside the project).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # run as a script: find `tests`

from agent.planning.astar import GridPath, PlanStatus, astar_grid  # noqa: E402
from agent.planning.incremental import IncrementalPlanner  # noqa: E402
from agent.planning.jps import JumpPointPlanner  # noqa: E402
from agent.planning.movingai import load_map, load_scen  # noqa: E402
from tests.oracles import data_dir, dijkstra_lengths  # noqa: E402

Cell = tuple[int, int]
WALL_CELLS = 30
MAP_SEED = 2024


def rectangles_map(size: int, density: float, seed: int) -> np.ndarray:
    """Random axis-aligned rectangles (sides 3..24 cells) until `density` of cells is blocked."""
    rng = np.random.default_rng(seed)
    blocked = np.zeros((size, size), dtype=bool)
    while blocked.mean() < density:
        height, width = (int(v) for v in rng.integers(3, 25, size=2))
        row, col = (int(v) for v in rng.integers(0, size, size=2))
        blocked[row : row + height, col : col + width] = True
    return blocked


def wall_across(path: GridPath, shape: tuple[int, int], rng: np.random.Generator) -> list[Cell]:
    """WALL_CELLS cells in a line across the path near 1/3 of its length, roughly perpendicular
    to it. A rasterised line has no diagonal gap a path could use (no corner cutting)."""
    cells = path.cells
    n = len(cells)
    centre = n // 3 + int(rng.integers(-n // 20, n // 20 + 1))
    (r0, c0), (r1, c1) = cells[max(0, centre - 5)], cells[min(n - 1, centre + 5)]
    angle = math.atan2(r1 - r0, c1 - c0) + math.pi / 2 + rng.uniform(-0.4, 0.4)
    row, col = cells[centre]
    wall = set()
    for t in np.linspace(-WALL_CELLS / 2, WALL_CELLS / 2, 4 * WALL_CELLS):
        r, c = round(row + t * math.sin(angle)), round(col + t * math.cos(angle))
        if 0 <= r < shape[0] and 0 <= c < shape[1]:
            wall.add((r, c))
    return sorted(wall)


def timed(call: Callable[[], Any]) -> tuple[Any, float]:
    """(result, wall-clock milliseconds) of call()."""
    begin = time.perf_counter_ns()
    result = call()
    return result, (time.perf_counter_ns() - begin) / 1e6


def one_repetition(blocked: np.ndarray, start: Cell, goal: Cell, seed: int) -> dict[str, Any]:
    """Times (ms), expansions and lengths of every replanner for one wall; see module doc."""
    rng = np.random.default_rng(seed)
    planner = IncrementalPlanner(blocked, goal)
    first, first_ms = timed(lambda: planner.plan(start))
    if first.status is not PlanStatus.OK:
        raise SystemExit(f"no path from {start} to {goal} to put a wall on: {first.status}")
    vehicle = first.cells[len(first.cells) // 4]
    wall = [cell for cell in wall_across(first, blocked.shape, rng) if cell not in (vehicle, goal)]
    new_map = blocked.copy()
    new_map[tuple(np.array(wall).T)] = True

    def repair() -> GridPath:
        planner.add_obstacles(wall)
        return planner.plan(vehicle)

    replan, replan_ms = timed(repair)
    fresh_planner, fresh_build_ms = timed(lambda: IncrementalPlanner(new_map, goal))
    fresh, fresh_plan_ms = timed(lambda: fresh_planner.plan(vehicle))
    reference, reference_ms = timed(lambda: astar_grid(new_map, vehicle, goal))
    jps, jps_build_ms = timed(lambda: JumpPointPlanner(new_map))
    jump, jps_query_ms = timed(lambda: jps.search(vehicle, goal))
    return {
        "first_ms": first_ms,
        "first_expanded": first.expanded,
        "replan_ms": replan_ms,
        "replan_expanded": replan.expanded,
        "cut": planner.last_cut,
        "fresh_ms": fresh_build_ms + fresh_plan_ms,
        "fresh_build_ms": fresh_build_ms,
        "fresh_plan_ms": fresh_plan_ms,
        "fresh_expanded": fresh.expanded,
        "astar_ms": reference_ms,
        "astar_expanded": reference.expanded,
        "jps_build_ms": jps_build_ms,
        "jps_query_ms": jps_query_ms,
        "jps_ms": jps_build_ms + jps_query_ms,
        "jps_expanded": jump.expanded,
        "lengths": (
            replan.length_cells,
            fresh.length_cells,
            reference.length_cells,
            jump.length_cells,
        ),
        "oracle": float(dijkstra_lengths(new_map, goal)[vehicle]),
        "old_length": first.length_cells,
        "reachable": replan.status is PlanStatus.OK,
    }


def lengths_agree(run: dict[str, Any]) -> bool:
    expected = run["oracle"]
    if math.isinf(expected):
        return all(math.isinf(v) for v in run["lengths"])
    return all(abs(v - expected) <= 1e-9 * expected for v in run["lengths"])


def report(title: str, blocked: np.ndarray, start: Cell, goal: Cell, repeats: int) -> bool:
    """Run `repeats` walls on one map, print medians; returns whether all lengths agreed."""
    runs = [one_repetition(blocked, start, goal, seed) for seed in range(repeats)]
    bad = [seed for seed, run in enumerate(runs) if not lengths_agree(run)]

    def median(key: str) -> float:
        return statistics.median(run[key] for run in runs)

    print(
        f"\n== {title}: {blocked.shape[0]} x {blocked.shape[1]}, "
        f"{100 * blocked.mean():.1f}% blocked, start {start}, goal {goal}"
    )
    print(
        f"   {repeats} walls of {WALL_CELLS} cells; length start-goal {median('old_length'):.1f}"
        f" cells, vehicle-goal after the wall {median('oracle'):.1f} (median); "
        f"{sum(not run['reachable'] for run in runs)} walls cut the goal off"
    )
    print(
        f"   first plan (from scratch): {median('first_ms'):8.2f} ms, "
        f"{median('first_expanded'):8.0f} expanded"
    )
    print(f"   {'replanner':38s} {'median ms':>10s} {'x repair':>9s} {'expanded':>9s}")
    base = median("replan_ms")
    rows = [
        ("incremental repair (add + plan)", "replan_ms", "replan_expanded"),
        ("fresh IncrementalPlanner (build+plan)", "fresh_ms", "fresh_expanded"),
        ("  of which build", "fresh_build_ms", None),
        ("  of which plan", "fresh_plan_ms", None),
        ("astar_grid, pure Python", "astar_ms", "astar_expanded"),
        ("JPS+ build + query", "jps_ms", "jps_expanded"),
        ("  of which build (precompute)", "jps_build_ms", None),
        ("  of which query", "jps_query_ms", None),
    ]
    for label, time_key, count_key in rows:
        count = f"{median(count_key):9.0f}" if count_key else ""
        line = f"   {label:38s} {median(time_key):10.3f} {median(time_key) / base:9.1f} {count}"
        print(line.rstrip())
    ratio = statistics.median(run["replan_expanded"] / run["fresh_expanded"] for run in runs)
    print(
        f"   expanded, repair / fresh search: median {ratio:.3f}; "
        f"nodes cut from the tree: median {median('cut'):.0f}"
    )
    print(
        f"   lengths vs scipy Dijkstra (rel 1e-9): "
        f"{'all equal' if not bad else f'MISMATCH in repetitions {bad}'}"
    )
    return not bad


def warm_up() -> None:
    """Compile (or load from numba's cache) every kernel before anything is timed."""
    blocked = np.zeros((8, 8), dtype=bool)
    planner = IncrementalPlanner(blocked, (7, 7))
    planner.plan((0, 0))
    planner.add_obstacles([(4, 4)])
    planner.plan((1, 1))
    JumpPointPlanner(blocked).search((0, 0), (7, 7))


def longest_query(map_path: Path) -> tuple[Cell, Cell] | None:
    scen = map_path.with_name(map_path.name + ".scen")
    if not scen.exists():
        return None
    query = max(load_scen(scen), key=lambda q: q.optimal_length)
    return query.start, query.goal


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=20, help="walls per map (default 20)")
    args = parser.parse_args()
    warm_up()
    ok = True
    blocked = rectangles_map(512, 0.15, MAP_SEED)
    start, goal = (6, 6), (505, 505)
    blocked[0:12, 0:12] = blocked[500:512, 500:512] = False
    ok &= report(f"random rectangles (seed {MAP_SEED})", blocked, start, goal, args.repeats)

    folder = data_dir()
    boston = folder / "movingai" / "Boston_0_512.map" if folder else None
    if boston is None or not boston.exists():
        print(
            f"\n== Boston_0_512 skipped: {boston or 'the data folder'} not found "
            "(set ZENSWARM_DATA to the folder holding movingai/)"
        )
    else:
        blocked = load_map(boston)
        query = longest_query(boston)
        if query is None:
            print(f"\n== Boston_0_512 skipped: {boston}.scen not found (start/goal come from it)")
        else:
            ok &= report(
                "MovingAI Boston_0_512 (longest .scen query)", blocked, *query, args.repeats
            )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
