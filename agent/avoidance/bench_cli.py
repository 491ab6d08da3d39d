"""`swarm bench avoidance`: DRCA against ORCA (RVO2) on point-mass scenarios.

    swarm bench avoidance --scenario circle|crossing --n N [--method drca|orca] [--json] [--seed S]

Scenarios (agent/avoidance/pointmass.py): agents of radius 0.09 m, max speed 0.35 m/s (the
project's robots), dt 0.05 s, carrot 0.3 m ahead. `circle`: N agents evenly on a circle swap
to the antipodes, the circle's radius giving RVO2's Circle density (250 agents of radius 1.5
on radius 200): R = 0.09 * (200 / 1.5) * sqrt(N / 250) m. `crossing`: random starts on the
sides of an 8 m square, goals on the opposite side (seeded).

Figures per run: completion_ratio = time until the last agent arrives / the longest
free-flight time; min_separation_m = smallest centre distance minus the sum of radii over the
run (negative = overlap); deadlocked = some agent not arrived within 3 x the longest
free-flight time + 5 s; step_us = mean avoidance cost per vehicle per step (microseconds).
Exit code 0 when every run completed without overlap, 1 otherwise, 2 on a usage error.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence

import numpy as np

from agent.avoidance.bench.run import METHODS, PeerMissing, Row, run
from agent.avoidance.pointmass import Scenario, SimSettings, circle, crossing
from agent.avoidance.types import AvoidanceParams
from messages.argtypes import seed

BENCHES = ("avoidance",)
COLUMNS = (
    ("method", "{}"),
    ("scenario", "{}"),
    ("n", "{}"),
    ("completion_ratio", "{:.3f}"),
    ("min_separation_m", "{:+.4f}"),
    ("radius_m", "{:.3f}"),
    ("deadlocked", "{}"),
    ("step_us", "{:.1f}"),
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm bench",
        description="Benchmark onboard algorithms against peers. avoidance: DRCA vs ORCA "
        "(pyrvo) on point-mass scenarios.",
    )
    parser.add_argument("bench", choices=BENCHES, help="what to benchmark")
    parser.add_argument("--scenario", choices=("circle", "crossing"), default="circle")
    parser.add_argument("--n", type=int, default=16, help="number of agents (default 16)")
    parser.add_argument(
        "--method", choices=METHODS, action="append", help="repeatable; default: both"
    )
    parser.add_argument("--seed", type=seed, default=0, help="crossing: placement seed (0 or more)")
    parser.add_argument("--json", action="store_true", help="one JSON object per run")
    return parser


def make_scenario(name: str, n: int, seed: int) -> Scenario:
    if name == "circle":
        return circle(n)
    return crossing(n, np.random.default_rng(seed))


def table(rows: Sequence[Row]) -> str:
    header = [name for name, _ in COLUMNS]
    cells = [[fmt.format(getattr(row, name)) for name, fmt in COLUMNS] for row in rows]
    widths = [max(len(h), *(len(c[k]) for c in cells)) for k, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(cell, widths, strict=True)) for cell in cells]
    return "\n".join(lines)


def _json_safe(row: Row) -> dict[str, object]:
    out = row.as_dict()
    # JSON has no infinity: a deadlocked run's ratio is null.
    if not math.isfinite(out["completion_ratio"]):
        out["completion_ratio"] = None
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.n < 2:
        parser.error("--n must be at least 2")
    try:
        scenario = make_scenario(args.scenario, args.n, args.seed)
    except ValueError as error:
        parser.error(str(error))
    rows: list[Row] = []
    for method in args.method or METHODS:
        try:
            row = run(method, scenario, AvoidanceParams(), SimSettings())
        except PeerMissing as error:
            print(f"swarm bench: {error}", file=sys.stderr)
            return 2
        rows.append(row)
        if args.json:
            print(json.dumps(_json_safe(row)), flush=True)
    if not args.json:
        print(table(rows))
    ok = all(not r.deadlocked and r.min_separation_m >= 0 for r in rows)
    return 0 if ok else 1
