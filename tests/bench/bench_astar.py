"""Benchmark: our planner (JPS+, compiled) vs pyastar2d (C++) and pathfinding (pure Python).

Run: `make bench` or `python tests/bench/bench_astar.py [--all] [--pathfinding-queries N]`.
On the hardest bucket of Paris_1_1024 and Boston_0_512 it prints, for each planner, the median
query time, how many lengths are optimal (pyastar2d costs diagonals as 1 and cuts corners, so
its paths are re-costed with the true rule), and the ratios, all measured in the same run.
With --all it also plans every query of every .scen file in the data folder and counts the
optimal ones. Needs the `bench` extra (pip install -e '.[bench]') and the MovingAI data
($ZENSWARM_DATA or ../shared/data).
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from agent.planning.jps import JumpPointPlanner  # noqa: E402
from agent.planning.movingai import Query, load_map, load_scen  # noqa: E402
from tests.oracles import data_dir  # noqa: E402

MAPS = ("Paris_1_1024", "Boston_0_512")


def path_cost(cells: list[tuple[int, int]]) -> float:
    return sum(
        math.hypot(r1 - r0, c1 - c0) for (r0, c0), (r1, c1) in zip(cells, cells[1:], strict=False)
    )


def time_ours(blocked: np.ndarray, queries: list[Query]) -> tuple[list[float], int, float]:
    began = time.perf_counter()
    planner = JumpPointPlanner(blocked)
    build_s = time.perf_counter() - began
    times, optimal = [], 0
    for q in queries:
        began = time.perf_counter()
        path = planner.search(q.start, q.goal)
        times.append(time.perf_counter() - began)
        optimal += abs(path.length_cells - q.optimal_length) <= 1e-6 * q.optimal_length
    return times, optimal, build_s


def time_pyastar2d(blocked: np.ndarray, queries: list[Query]) -> tuple[list[float], int]:
    import pyastar2d

    weights = np.where(blocked, np.inf, 1.0).astype(np.float32)
    times, optimal = [], 0
    for q in queries:
        began = time.perf_counter()
        path = pyastar2d.astar_path(weights, q.start, q.goal, allow_diagonal=True)
        times.append(time.perf_counter() - began)
        cells = [tuple(int(v) for v in p) for p in path] if path is not None else []
        optimal += abs(path_cost(cells) - q.optimal_length) <= 1e-6 * q.optimal_length
    return times, optimal


def time_pathfinding(blocked: np.ndarray, queries: list[Query]) -> tuple[list[float], int]:
    from pathfinding.core.diagonal_movement import DiagonalMovement
    from pathfinding.core.grid import Grid
    from pathfinding.finder.a_star import AStarFinder

    grid = Grid(matrix=(~blocked).astype(int).tolist())
    finder = AStarFinder(diagonal_movement=DiagonalMovement.only_when_no_obstacle)
    times, optimal = [], 0
    for q in queries:
        grid.cleanup()
        began = time.perf_counter()
        path, _ = finder.find_path(
            grid.node(q.start[1], q.start[0]), grid.node(q.goal[1], q.goal[0]), grid
        )
        times.append(time.perf_counter() - began)
        cost = path_cost([(node.y, node.x) for node in path])
        optimal += abs(cost - q.optimal_length) <= 1e-6 * q.optimal_length
    return times, optimal


def hardest_buckets(folder: Path, pathfinding_queries: int) -> None:
    print("hardest bucket, median query time (same run, this machine)")
    print(
        f"{'map':<14} {'queries':>7} {'ours ms':>9} {'pyastar2d ms':>13} {'pathfinding ms':>15}"
        f" {'pyastar2d/ours':>15} {'pathfinding/ours':>17}  optimal: ours, pyastar2d, pathf."
    )
    for name in MAPS:
        blocked = load_map(folder / "movingai" / f"{name}.map")
        queries = load_scen(folder / "movingai" / f"{name}.map.scen")
        bucket = max(q.bucket for q in queries)
        hard = [q for q in queries if q.bucket == bucket]
        ours, ours_ok, build_s = time_ours(blocked, hard)
        peer, peer_ok = time_pyastar2d(blocked, hard)
        slow, slow_ok = time_pathfinding(blocked, hard[:pathfinding_queries])
        m_ours, m_peer, m_slow = (statistics.median(t) * 1000 for t in (ours, peer, slow))
        print(
            f"{name:<14} {len(hard):>7} {m_ours:>9.2f} {m_peer:>13.2f} {m_slow:>15.1f}"
            f" {m_peer / m_ours:>15.1f} {m_slow / m_ours:>17.0f}  {ours_ok}/{len(hard)},"
            f" {peer_ok}/{len(hard)}, {slow_ok}/{len(slow)}"
        )
        print(
            f"{'':<14} (ours: JPS+ preprocessing of the map {build_s * 1000:.0f} ms, once per"
            f" map version; pathfinding on the first {len(slow)} queries only)"
        )


def every_query(folder: Path) -> bool:
    print("\nevery query of every .scen file")
    total = good = 0
    for map_path in sorted((folder / "movingai").glob("*.map")):
        queries = load_scen(Path(f"{map_path}.scen"))
        times, optimal, build_s = time_ours(load_map(map_path), queries)
        total, good = total + len(queries), good + optimal
        print(
            f"{map_path.name:<22} {optimal:>6}/{len(queries):<6} optimal  median "
            f"{statistics.median(times) * 1000:7.3f} ms  max {max(times) * 1000:7.2f} ms  "
            f"preprocessing {build_s * 1000:6.1f} ms"
        )
    print(f"all maps: {good}/{total} optimal")
    return good == total


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--all", action="store_true", help="also plan every query of every map")
    parser.add_argument("--pathfinding-queries", type=int, default=3)
    args = parser.parse_args()
    folder = data_dir()
    if folder is None:
        print("skipped: MovingAI data not found (set ZENSWARM_DATA or put it at ../shared/data)")
        return 0
    JumpPointPlanner(np.zeros((2, 2), dtype=bool))  # load the compiled code before timing
    hardest_buckets(folder, args.pathfinding_queries)
    return 0 if not args.all or every_query(folder) else 1


if __name__ == "__main__":
    sys.exit(main())
