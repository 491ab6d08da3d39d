"""`swarm plan`: run the scenarios of a MovingAI benchmark through the onboard planner.

Checks every length against the file's optimum and times every query, so that a user can see
what the planner does on their own maps before flying it.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from agent.planning.astar import GridPath, PlanStatus, astar_grid
from agent.planning.jps import JumpPointPlanner
from agent.planning.movingai import MapFormatError, Query, load_map, load_scen
from messages.argtypes import number, positive_int

RELATIVE_TOLERANCE = 1e-6


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm plan",
        description="Plan every query of a MovingAI .scen file on its .map with the onboard "
        "planner; report optimality (against the file's lengths, 1e-6 relative) and time. "
        "Exit code 0 when every length is optimal.",
    )
    parser.add_argument("--map", required=True, type=Path, help="MovingAI .map file")
    parser.add_argument("--scen", type=Path, help="MovingAI .scen file (default: MAP.scen)")
    parser.add_argument(
        "--limit", type=positive_int, metavar="N", help="plan only the first N queries (N >= 1)"
    )
    parser.add_argument(
        "--bucket",
        type=number(int, -1),
        action="append",
        metavar="B",
        help="only this bucket (repeatable); -1 means the hardest bucket",
    )
    parser.add_argument(
        "--planner",
        choices=("jps", "astar"),
        default="jps",
        help="jps: the compiled jump point search the agents use (default); "
        "astar: the pure-Python reference",
    )
    parser.add_argument(
        "--json", action="store_true", help="one JSON object per query, then a summary line"
    )
    return parser


class SelectionError(ValueError):
    """A --bucket that the .scen file does not have."""


def select(queries: list[Query], buckets: list[int] | None, limit: int | None) -> list[Query]:
    """The queries of the wanted buckets (all without), the first `limit` of them; a bucket
    the file does not have is a SelectionError naming the ones it has."""
    if buckets:
        present = sorted({q.bucket for q in queries})
        missing = [b for b in buckets if b != -1 and b not in present]
        if missing:
            have = f"{present[0]}..{present[-1]}" if present else "none"
            raise SelectionError(f"no bucket {missing} in the .scen file (its buckets: {have})")
        hardest = max((q.bucket for q in queries), default=0)
        wanted = {hardest if b == -1 else b for b in buckets}
        queries = [q for q in queries if q.bucket in wanted]
    return queries[:limit] if limit is not None else queries


def run_query(search: Any, query: Query) -> dict[str, Any]:
    began = time.perf_counter()
    path: GridPath = search(query.start, query.goal)
    elapsed = time.perf_counter() - began
    optimal = path.status is PlanStatus.OK and abs(path.length_cells - query.optimal_length) <= (
        RELATIVE_TOLERANCE * max(1.0, query.optimal_length)
    )
    return {
        "bucket": query.bucket,
        "start": [query.start[1], query.start[0]],  # x, y as in the file
        "goal": [query.goal[1], query.goal[0]],
        "optimal": optimal,
        "optimal_length": query.optimal_length,
        "length": path.length_cells if path.status is PlanStatus.OK else None,
        "status": path.status.value,
        "time_s": elapsed,
        "expanded": path.expanded,
    }


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    scen_path = args.scen or Path(f"{args.map}.scen")
    try:
        blocked = load_map(args.map)
        queries = select(load_scen(scen_path), args.bucket, args.limit)
    except (OSError, MapFormatError, SelectionError) as err:
        print(f"swarm plan: {err}", file=sys.stderr)
        return 2
    began = time.perf_counter()
    if args.planner == "jps":
        search = JumpPointPlanner(blocked).search
    else:

        def search(start: tuple[int, int], goal: tuple[int, int]) -> GridPath:
            return astar_grid(blocked, start, goal)

    preprocess_s = time.perf_counter() - began
    results = _run_all(search, queries, args.json)
    summary = {
        "map": str(args.map),
        "planner": args.planner,
        "queries": len(results),
        "optimal": sum(r["optimal"] for r in results),
        "median_time_s": statistics.median(r["time_s"] for r in results) if results else None,
        "max_time_s": max((r["time_s"] for r in results), default=None),
        "preprocess_s": preprocess_s,
    }
    if args.json:
        print(json.dumps({"summary": summary}))
    else:
        _print_tables(results, summary)
    return 0 if summary["optimal"] == summary["queries"] else 1


def _run_all(search: Any, queries: list[Query], as_json: bool) -> list[dict[str, Any]]:
    results = []
    if as_json:
        for query in queries:
            result = run_query(search, query)
            print(json.dumps(result))
            results.append(result)
        return results
    with Progress(console=Console(stderr=True), transient=True) as progress:
        task = progress.add_task("planning", total=len(queries))
        for query in queries:
            results.append(run_query(search, query))
            progress.advance(task)
    return results


def _print_tables(results: list[dict[str, Any]], summary: dict[str, Any]) -> None:
    table = Table(title=f"{summary['map']} ({summary['planner']})")
    for column in ("bucket", "queries", "optimal", "median ms", "max ms", "median expanded"):
        table.add_column(column, justify="right")
    for bucket in sorted({r["bucket"] for r in results}):
        rows = [r for r in results if r["bucket"] == bucket]
        table.add_row(
            str(bucket),
            str(len(rows)),
            str(sum(r["optimal"] for r in rows)),
            f"{1000 * statistics.median(r['time_s'] for r in rows):.3f}",
            f"{1000 * max(r['time_s'] for r in rows):.3f}",
            str(int(statistics.median(r["expanded"] for r in rows))),
        )
    console = Console()
    console.print(table)
    median = summary["median_time_s"]
    console.print(
        f"{summary['optimal']}/{summary['queries']} optimal; median "
        f"{1000 * median if median is not None else 0:.3f} ms per query; "
        f"preprocessing {1000 * summary['preprocess_s']:.1f} ms"
    )


if __name__ == "__main__":
    sys.exit(main())
