"""Benchmark: closed tours (multiple depots, each unit back to its own start, units may stay at
base, min-sum) by the improved auction, against LKH-3's best known values and OR-Tools.

Run: `python tests/bench/bench_mdmtsp.py [--sets Barreto Prodhon] [--seeds 0 1 2]
[--ortools-s 5] [--random-ortools-s 10] [--no-ortools] [--no-random]`.
Needs OR-Tools in the venv (the `bench` extra) unless --no-ortools.

1. The MDMTSP sets as published (tests/bench/mdmtsp_data.py: the .dat files, the results
   tables, the distance convention of each set settled from the published tours): ours with
   each seed (the Generator of the escape phase), its gap to the best known value, its solve
   time, the vehicles used; OR-Tools GLS with --ortools-s seconds on the same model (costs
   x1000 rounded, lengths recomputed in float). Goal for the Barreto instances with a best
   known value: mean gap at most 1 %, worst at most 3 %, each under 1 s.
2. Seeded random instances, 6 units and 80 targets in a 100 m square, closed min-sum: ours
   against OR-Tools with --random-ortools-s seconds. Goal: at most 1 % worse, under 1 s.
Data: $ZENSWARM_DATA or ../shared/data (part 1 is skipped, with a reason, if absent). Nothing
here asserts. Solve times: wall clock and the solver's CPU time (single-threaded), on a
shared machine (the load average is printed); the goals are judged on both.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from central.assignment.multi_auction import solve_multi_auction  # noqa: E402
from central.assignment.routes import RoutingProblem, check_routes, route_lengths  # noqa: E402
from tests.bench.bench_routing import ortools_routes  # noqa: E402
from tests.bench.mdmtsp_data import best_known, instances, routing_problem  # noqa: E402
from tests.oracles import data_dir  # noqa: E402


def ours(problem: RoutingProblem, seed: int) -> tuple[float, int, float, float]:
    """(total, vehicles used, wall s, CPU s) of the improved auction, min-sum. The solver is
    single-threaded: its CPU time is its cost on a shared machine, where wall time also counts
    the waits for a core."""
    began, began_cpu = time.perf_counter(), time.process_time()
    routes = solve_multi_auction(problem, "minsum", np.random.default_rng(seed))
    seconds, cpu_s = time.perf_counter() - began, time.process_time() - began_cpu
    check_routes(problem, routes)
    total = float(route_lengths(problem, routes).sum())
    return total, sum(1 for r in routes if r), seconds, cpu_s


def theirs(problem: RoutingProblem, seconds: int) -> tuple[float, int]:
    routes = ortools_routes(problem, "minsum", seconds)
    check_routes(problem, routes)
    return float(route_lengths(problem, routes).sum()), sum(1 for r in routes if r)


def set_table(folder: Path, set_name: str, seeds: list[int], ortools_s: int | None) -> None:
    known = best_known(folder, set_name)
    print(
        f"\n{set_name}: {'instance':<16}{'best':>10}{'ours':>10}{'gap %':>8}{'used':>6}"
        f"{'s':>7}{'cpu s':>7}{'worst seed gap %':>18}{'OR-Tools':>10}{'gap %':>8}{'used':>6}"
    )
    gaps, worst, slowest, slowest_cpu = [], [], 0.0, 0.0
    for instance in instances(folder, set_name):
        problem = routing_problem(instance)
        runs = [ours(problem, seed) for seed in seeds]
        total, used, seconds, cpu_s = runs[0]
        slowest = max([slowest] + [r[2] for r in runs])
        slowest_cpu = max([slowest_cpu] + [r[3] for r in runs])
        best = known.get(instance.name)
        gap = 100.0 * (total / best - 1.0) if best else float("nan")
        seed_gaps = [100.0 * (r[0] / best - 1.0) for r in runs] if best else [float("nan")]
        if best:
            gaps.append(float(np.mean(seed_gaps)))
            worst.append(max(seed_gaps))
        line = (
            f"{'':<{len(set_name) + 2}}{instance.name:<16}{best or float('nan'):>10.1f}"
            f"{total:>10.1f}{gap:>+8.2f}{used:>6}{seconds:>7.3f}{cpu_s:>7.3f}{max(seed_gaps):>+18.2f}"
        )
        if ortools_s:
            peer, peer_used = theirs(problem, ortools_s)
            peer_gap = 100.0 * (peer / best - 1.0) if best else float("nan")
            line += f"{peer:>10.1f}{peer_gap:>+8.2f}{peer_used:>6}"
        print(line + ("" if best else "  (no best known value)"), flush=True)
    print(
        f"{set_name} ({len(gaps)} with a best known value, seeds {seeds}): mean gap "
        f"{np.mean(gaps):+.2f} %, worst {max(worst):+.2f} %, slowest solve {slowest:.3f} s wall, "
        f"{slowest_cpu:.3f} s CPU"
        + (
            " -> GOAL (mean <= 1 %, worst <= 3 %, each < 1 s) "
            + ("met" if np.mean(gaps) <= 1 and max(worst) <= 3 else "NOT met")
            + f" on the gaps; time {'met' if slowest < 1 else 'NOT met'} (wall), "
            + f"{'met' if slowest_cpu < 1 else 'NOT met'} (CPU)"
            if set_name == "Barreto"
            else ""
        )
    )


def random_problem(seed: int, units: int = 6, targets: int = 80) -> RoutingProblem:
    rng = np.random.default_rng(seed)
    units_xy, targets_xy = rng.uniform(0, 100, (units, 2)), rng.uniform(0, 100, (targets, 2))
    return RoutingProblem.euclidean(units_xy.tolist(), targets_xy.tolist(), closed=True)


def random_table(seeds: list[int], ortools_s: int) -> None:
    print(f"\nrandom closed min-sum, 6 units x 80 targets; OR-Tools GLS {ortools_s} s")
    print(
        f"{'seed':<6}{'ours':>10}{'used':>6}{'s':>7}{'cpu s':>7}{'OR-Tools':>10}{'used':>6}"
        f"{'gap %':>8}"
    )
    gaps, slowest, slowest_cpu = [], 0.0, 0.0
    for seed in seeds:
        problem = random_problem(seed)
        total, used, seconds, cpu_s = ours(problem, seed)
        peer, peer_used = theirs(problem, ortools_s)
        gaps.append(100.0 * (total / peer - 1.0))
        slowest, slowest_cpu = max(slowest, seconds), max(slowest_cpu, cpu_s)
        print(
            f"{seed:<6}{total:>10.2f}{used:>6}{seconds:>7.3f}{cpu_s:>7.3f}{peer:>10.2f}{peer_used:>6}"
            f"{gaps[-1]:>+8.2f}",
            flush=True,
        )
    print(
        f"GOAL (at most 1 % worse than OR-Tools {ortools_s} s, under 1 s): gaps "
        f"{min(gaps):+.2f} .. {max(gaps):+.2f} %, slowest {slowest:.3f} s wall, "
        f"{slowest_cpu:.3f} s CPU -> "
        + ("met" if max(gaps) <= 1.0 and slowest < 1.0 else "NOT met")
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sets", nargs="+", default=["Barreto", "Prodhon"])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--ortools-s", type=int, default=5)
    parser.add_argument("--random-ortools-s", type=int, default=10)
    parser.add_argument("--no-ortools", action="store_true")
    parser.add_argument("--no-random", action="store_true")
    args = parser.parse_args()
    began = time.perf_counter()
    ours(random_problem(0, 3, 12), 0)  # compile or load numba's cache
    print(f"numba kernels compiled or loaded from cache in {time.perf_counter() - began:.2f} s")
    print("load average (1, 5, 15 min) at start: " + ", ".join(f"{x:.2f}" for x in os.getloadavg()))
    root = data_dir()
    folder = None if root is None else root / "mtsp" / "mdmtsp"
    if folder is None or not (folder / "DAT").is_dir():
        print("MDMTSP sets skipped: no data folder ($ZENSWARM_DATA or ../shared/data)/mtsp/mdmtsp")
    else:
        for set_name in args.sets:
            set_table(folder, set_name, args.seeds, None if args.no_ortools else args.ortools_s)
    if not args.no_random:
        random_table(args.seeds + [s + 10 for s in args.seeds], args.random_ortools_s)


if __name__ == "__main__":
    main()
