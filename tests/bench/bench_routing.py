"""Benchmark: the many-targets-per-unit allocators (GA, improved auction) vs OR-Tools routing.

Run: `python tests/bench/bench_routing.py [--seeds 0 1 2] [--ga-generations N] [--no-mtsplib]
[--no-random]`.
Needs OR-Tools in the venv (`pip install ortools`; a benchmark peer, not a dependency).

1. Seeded random instances in a 100 x 100 square (5 units x 50 targets, 10 x 100), each unit
   starting at its own random point, open paths. OR-Tools model: every vehicle starts at its
   own node and ends at a dummy node reached at zero cost (open paths); min-sum as arc costs,
   min-max as a distance dimension with a global span cost (coefficient 100, plus the arc
   costs as tie-break); costs x1000 rounded to integers; GUIDED_LOCAL_SEARCH with 1 s and 10 s
   limits. Ours: the auction without and with improvement (default 400 rounds) and the GA
   (default 100,000 generations of 80, a few seconds). All lengths are recomputed in float
   from the routes. Printed for each instance and objective: makespan (longest route), total
   and solve time of each solver, then whether the goal (improved auction within 5 % of
   OR-Tools 10 s on the makespan, in under 0.5 s) is met.
2. mTSPLib (eil51, berlin52, eil76, rat99 with m = 2, 3, 5, 7): single depot (city 1), closed
   tours, real-valued Euclidean lengths, compared with mtsplib_reference_values.csv (min-max
   lower bound 2 x farthest city, OR-Tools 5 s upper bounds). mTSPLib's MinSum requires every
   salesman to visit at least one city: that table solves with min_targets_per_unit = 1.
Data: $ZENSWARM_DATA or ../shared/data (the mTSPLib part is skipped, with a reason, if absent).
Nothing here asserts on time; the figures are printed.
"""

from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from central.assignment.mtsp_ga import solve_ga  # noqa: E402
from central.assignment.multi_auction import solve_multi_auction  # noqa: E402
from central.assignment.routes import (  # noqa: E402
    OBJECTIVES,
    Objective,
    Routes,
    RoutingProblem,
    check_routes,
    route_lengths,
)
from tests.oracles import data_dir  # noqa: E402

SCALE = 1000  # OR-Tools costs are integers: metres x 1000
SIZES = ((5, 50), (10, 100))
MTSPLIB = ("eil51", "berlin52", "eil76", "rat99")
SALESMEN = (2, 3, 5, 7)


def random_instance(units: int, targets: int, seed: int) -> RoutingProblem:
    rng = np.random.default_rng(seed)
    units_xy, targets_xy = rng.uniform(0, 100, (units, 2)), rng.uniform(0, 100, (targets, 2))
    return RoutingProblem.euclidean(units_xy.tolist(), targets_xy.tolist())


def ortools_routes(problem: RoutingProblem, objective: Objective, seconds: int) -> Routes:
    """OR-Tools GLS routes: nodes are the targets, one start node per unit, and a dummy end
    (open paths; arcs into it cost 0) or, for closed tours, each unit's start as its end."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    units, targets = problem.units, problem.targets
    closed = problem.return_costs is not None
    nodes = targets + units + (0 if closed else 1)
    big = 10**9  # start node -> another unit's start node: never used
    legs = np.full((nodes, nodes), big, dtype=np.int64)
    legs[:targets, :targets] = np.rint(problem.target_costs * SCALE)
    legs[targets : targets + units, :targets] = np.rint(problem.start_costs * SCALE)
    if closed:
        assert problem.return_costs is not None
        legs[:targets, targets : targets + units] = np.rint(problem.return_costs.T * SCALE)
        ends = [targets + u for u in range(units)]
    else:
        legs[:, -1] = 0
        ends = [nodes - 1] * units
    legs[np.arange(targets + units), np.arange(targets + units)] = 0
    manager = pywrapcp.RoutingIndexManager(nodes, units, [targets + u for u in range(units)], ends)
    routing = pywrapcp.RoutingModel(manager)
    transit = routing.RegisterTransitMatrix(legs.tolist())
    routing.SetArcCostEvaluatorOfAllVehicles(transit)
    if objective == "minmax":
        routing.AddDimension(transit, 0, big, True, "distance")
        routing.GetDimensionOrDie("distance").SetGlobalSpanCostCoefficient(100)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = (
        routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    )
    params.time_limit.seconds = seconds
    solution = routing.SolveWithParameters(params)
    routes: Routes = []
    for u in range(units):
        index, route = routing.Start(u), []
        while not routing.IsEnd(index):
            node = manager.IndexToNode(index)
            if node < targets:
                route.append(node)
            index = solution.Value(routing.NextVar(index))
        routes.append(route)
    return routes


def timed(solve: Callable[[], Routes], problem: RoutingProblem) -> tuple[np.ndarray, float]:
    began = time.perf_counter()
    routes = solve()
    seconds = time.perf_counter() - began
    check_routes(problem, routes)
    return route_lengths(problem, routes), seconds


def warm_up() -> float:
    """Compile (or load from numba's cache) the kernels of both solvers; returns seconds."""
    began = time.perf_counter()
    problem = random_instance(3, 12, 0)
    for objective in OBJECTIVES:
        solve_multi_auction(problem, objective, np.random.default_rng(0))
        solve_ga(problem, objective, np.random.default_rng(0), 10)
    return time.perf_counter() - began


def solvers(
    problem: RoutingProblem, objective: Objective, seed: int, ga_generations: int
) -> dict[str, Callable[[], Routes]]:
    return {
        "auction (no improve)": partial(
            solve_multi_auction, problem, objective, np.random.default_rng(seed), improve=False
        ),
        "auction (improved)": partial(
            solve_multi_auction, problem, objective, np.random.default_rng(seed)
        ),
        f"GA {ga_generations} gen": partial(
            solve_ga, problem, objective, np.random.default_rng(seed), ga_generations
        ),
        "OR-Tools GLS 1 s": partial(ortools_routes, problem, objective, 1),
        "OR-Tools GLS 10 s": partial(ortools_routes, problem, objective, 10),
    }


def random_table(seeds: list[int], ga_generations: int) -> dict[str, list[float]]:
    """Prints the table; returns, per objective, the improved auction's gap (%) to OR-Tools
    10 s on the makespan (min-max) or the total (min-sum), and its solve times."""
    header = ("instance", "objective", "solver", "makespan", "total", "time s")
    print(
        f"{header[0]:<16}{header[1]:<10}{header[2]:<22}{header[3]:>10}{header[4]:>10}{header[5]:>9}"
    )
    summary: dict[str, list[float]] = {"minsum": [], "minmax": [], "seconds": []}
    for units, targets in SIZES:
        for seed in seeds:
            problem = random_instance(units, targets, seed)
            name = f"{units}x{targets} s{seed}"
            for objective in OBJECTIVES:
                found = {}
                for solver, solve in solvers(problem, objective, seed, ga_generations).items():
                    lengths, seconds = timed(solve, problem)
                    found[solver] = (lengths, seconds)
                    print(
                        f"{name:<16}{objective:<10}{solver:<22}{lengths.max():>10.2f}"
                        f"{lengths.sum():>10.2f}{seconds:>9.3f}"
                    )
                (ours, ours_s), (theirs, _) = (
                    found["auction (improved)"],
                    found["OR-Tools GLS 10 s"],
                )
                if objective == "minmax":
                    gap, what = 100.0 * (ours.max() / theirs.max() - 1.0), "makespan"
                    summary["seconds"].append(ours_s)
                else:
                    gap, what = 100.0 * (ours.sum() / theirs.sum() - 1.0), "total"
                summary[objective].append(gap)
                print(f"{'':<26}improved auction vs OR-Tools 10 s, {what}: {gap:+.2f} %")
            sys.stdout.flush()
    return summary


def read_tsplib(path: Path) -> np.ndarray:
    """Coordinates (n, 2) from a TSPLIB file's NODE_COORD_SECTION (ids in file order)."""
    points, inside = [], False
    for line in path.read_text().splitlines():
        line = line.strip()
        if line.startswith("NODE_COORD_SECTION"):
            inside = True
        elif line == "EOF" or not line:
            inside = inside and line != "EOF"
        elif inside:
            _, x, y = line.split()[:3]
            points.append((float(x), float(y)))
    return np.array(points)


def depot_problem(points: np.ndarray, salesmen: int) -> RoutingProblem:
    """Closed tours from city 1 (the depot) for every salesman."""
    depot, cities = points[0], points[1:]
    from_depot = np.hypot(*(cities - depot).T)
    between = np.hypot(*(cities[:, None, :] - cities[None, :, :]).transpose(2, 0, 1))
    start = np.tile(from_depot, (salesmen, 1))
    return RoutingProblem(start, between, start.copy())


def mtsplib_table() -> None:
    root = data_dir()
    folder = None if root is None else root / "mtsp"
    if folder is None or not (folder / "mtsplib_reference_values.csv").is_file():
        print("mTSPLib skipped: no data folder ($ZENSWARM_DATA or ../shared/data)/mtsp")
        return
    with (folder / "mtsplib_reference_values.csv").open() as f:
        reference = {row["instance"]: row for row in csv.DictReader(f)}
    print(
        f"\n{'instance':<13}{'LB minmax':>10}{'OR 5s':>10}{'ours':>10}{'gap %':>8}{'s':>7}"
        f"{'OR 5s sum':>12}{'ours sum':>10}{'gap %':>8}{'s':>7}"
    )
    gaps: dict[str, list[float]] = {"minmax": [], "minsum": []}
    for name in MTSPLIB:
        points = read_tsplib(folder / "mtsplib_instances" / f"{name}.tsp")
        for m in SALESMEN:
            row = reference[f"{name}-m{m}"]
            problem = depot_problem(points, m)
            lengths, minmax_s = timed(
                partial(solve_multi_auction, problem, "minmax", np.random.default_rng(0)), problem
            )
            makespan = float(lengths.max())
            forced = RoutingProblem(  # mTSPLib's MinSum: every salesman visits a city
                problem.start_costs, problem.target_costs, problem.return_costs, None, 1
            )
            routes_began = time.perf_counter()
            routes = solve_multi_auction(forced, "minsum", np.random.default_rng(0))
            minsum_s = time.perf_counter() - routes_began
            check_routes(problem, routes)
            total = float(route_lengths(problem, routes).sum())
            used = sum(1 for r in routes if r)
            upper_max, upper_sum = (
                float(row["ortools_5s_minmax_upper"]),
                float(row["ortools_5s_minsum_upper"]),
            )
            gaps["minmax"].append(100 * (makespan / upper_max - 1))
            gaps["minsum"].append(100 * (total / upper_sum - 1))
            print(
                f"{name + '-m' + str(m):<13}{float(row['minmax_lower_bound_2maxd']):>10.3f}"
                f"{upper_max:>10.3f}{makespan:>10.3f}{gaps['minmax'][-1]:>+8.2f}{minmax_s:>7.3f}"
                f"{upper_sum:>12.3f}{total:>10.3f}{gaps['minsum'][-1]:>+8.2f}{minsum_s:>7.3f}"
                + ("" if used == m else f"  ({used} of {m} salesmen used)")
            )
    for objective, values in gaps.items():
        print(
            f"{objective}: mean gap to OR-Tools 5 s {np.mean(values):+.2f} %, "
            f"worst {max(values):+.2f} %, better on {sum(v < -1e-9 for v in values)} of 16"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--ga-generations", type=int, default=100_000)
    parser.add_argument("--no-mtsplib", action="store_true")
    parser.add_argument("--no-random", action="store_true")
    args = parser.parse_args()
    print(f"numba kernels compiled or loaded from cache in {warm_up():.2f} s (not counted below)")
    print("load average (1, 5, 15 min) at start: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))
    if not args.no_random:
        summary = random_table(args.seeds, args.ga_generations)
        gaps, seconds = summary["minmax"], summary["seconds"]
        print(
            f"GOAL (improved auction within 5 % of OR-Tools 10 s on the makespan, under 0.5 s): "
            f"makespan gaps {min(gaps):+.2f} .. {max(gaps):+.2f} %, min-max solve "
            f"{min(seconds):.3f} .. {max(seconds):.3f} s -> "
            + ("met" if max(gaps) <= 5.0 and max(seconds) < 0.5 else "NOT met")
        )
    if not args.no_mtsplib:
        mtsplib_table()


if __name__ == "__main__":
    main()
