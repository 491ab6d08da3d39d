"""DRCA against ORCA (RVO2, PyPI pyrvo) on the point-mass scenarios of issue 8.

Run: `.venv/bin/python tests/bench/bench_avoidance.py [--seed S] [--repeats N] [--rings N ...]`
from the project root. Prints figures only; it asserts nothing about time. Exit status 1 when ORCA's
peer library (pyrvo) is missing.

Runs: circle N=16, circle N=64 (the RVO2 Circle density, see agent/avoidance/bench_cli.py)
and a crossing of N=32 on an 8 m square (seeded), both methods on the same scenario, then the
cost of one vehicle's avoidance step with 32 neighbours in range and on collision courses.
Each figure is defined in agent/avoidance/bench_cli.py; the goal of the issue: DRCA with no
deadlock, no overlap (min_separation_m >= 0) and completion_ratio <= 1.3 on all three.
--rings N ...: also DRCA alone on circles of those sizes (at the same density), to see whether
the circle figure holds beside N = 64 (it is sensitive to small changes of the scenario).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # run as a script

from agent.avoidance.bench.run import (  # noqa: E402
    METHODS,
    PeerMissing,
    cost_with_neighbours,
    run,
)
from agent.avoidance.bench_cli import make_scenario, table  # noqa: E402
from agent.avoidance.pointmass import SimSettings  # noqa: E402
from agent.avoidance.types import AvoidanceParams  # noqa: E402

RUNS = (("circle", 16), ("circle", 64), ("crossing", 32))
NEIGHBOURS = 32


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0, help="crossing placement seed")
    parser.add_argument("--repeats", type=int, default=300, help="steps timed with 32 neighbours")
    parser.add_argument("--rings", type=int, nargs="*", default=[], help="DRCA-only circle sizes")
    args = parser.parse_args()
    rows = []
    try:
        for name, n in RUNS:
            scenario = make_scenario(name, n, args.seed)
            for method in METHODS:
                rows.append(run(method, scenario, AvoidanceParams(), SimSettings()))
                print(f"done: {method} {name} N={n}", file=sys.stderr, flush=True)
        for n in args.rings:
            ring = make_scenario("circle", n, 0)
            rows.append(run("drca", ring, AvoidanceParams(), SimSettings()))
            print(f"done: drca circle N={n}", file=sys.stderr, flush=True)
        print(table(rows))
        print()
        print(f"cost of one vehicle's step with {NEIGHBOURS} neighbours (us):")
        for method in METHODS:
            cost = cost_with_neighbours(method, NEIGHBOURS, args.repeats, seed=args.seed)
            print(f"  {method}: {cost:.1f}")
    except PeerMissing as error:
        print(f"bench_avoidance: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
