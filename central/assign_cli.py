"""`swarm assign PROBLEM.json`: allocate targets to units offline, with central's allocators.

PROBLEM.json: {"units": [[x, y], ...], "targets": [[x, y], ...], "objective": "minsum" |
"minmax"} and optionally "map" (a MovingAI .map file, whose x is the column and y the row as
in .scen files, or a scenario .toml whose known obstacles are inflated for its vehicles),
"cell_m" (metres per MovingAI cell, default 1: cell (col, row) covers [col, col+1) x
[row, row+1) metres), "closed" (tours back to each unit's start, default false),
"max_route_m" (each unit's range in metres, the way home included for closed tours: one number
for all or a list, one per unit; default none) and "min_targets_per_unit" (1: every unit must
take a target, the mTSPLib MinSum rule; default 0: a unit may stay at base). Without a map,
costs are straight-line distances. Positions are metres. A unit or a target off the map or
inside an (inflated) obstacle is refused, exit code 2; targets left out are listed in
"unassigned" with the reason in "unassigned_reasons", and those no unit can reach at all in
"unreachable" (and said on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from functools import partial
from pathlib import Path
from typing import Annotated, Any, Literal

import msgspec
import numpy as np

from agent.config import agent_config
from agent.planning.grid import GridSpec, OccupancyGrid, scenario_grid
from agent.planning.movingai import MapFormatError, load_map
from central.allocate import RouteOptions, allocate
from central.assignment.routes import Objective, RoutingProblem, cost, route_lengths
from central.costs import PlannerCosts
from messages.argtypes import positive_float, seed
from messages.scenario import ScenarioError, load_scenario

Method = Literal["auto", "closest", "auction", "ga", "multi-auction"]
XY = Annotated[list[float], msgspec.Meta(min_length=2, max_length=2)]


class Problem(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    units: Annotated[list[XY], msgspec.Meta(min_length=1)]
    targets: list[XY]
    objective: Literal["minsum", "minmax"] = "minsum"
    map: str | None = None
    cell_m: Annotated[float, msgspec.Meta(gt=0)] = 1.0
    closed: bool = False
    max_route_m: Annotated[float, msgspec.Meta(gt=0)] | list[float] | None = None
    min_targets_per_unit: Annotated[int, msgspec.Meta(ge=0, le=1)] = 0


class ProblemError(ValueError):
    """A problem file that cannot be used; the message says which field and why."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm assign",
        description="Allocate targets to units offline with central's allocators; prints one "
        "JSON object: routes (target indices per unit, in unit order), route_lengths, total, "
        "longest, solve_s.",
        epilog=__doc__.split("\n\n", 1)[1] if __doc__ else None,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("problem", type=Path, help="PROBLEM.json")
    parser.add_argument(
        "--method",
        choices=("auto", "closest", "auction", "ga", "multi-auction"),
        default="auto",
        help="auto: closest for one target, auction while "
        "targets <= units, the improved auction (routes) beyond (default)",
    )
    parser.add_argument(
        "--objective", choices=("minsum", "minmax"), help="override the problem's objective"
    )
    parser.add_argument(
        "--time-limit",
        type=positive_float,
        default=5.0,
        metavar="S",
        help="time budget of the genetic algorithm (s, > 0; default 5)",
    )
    parser.add_argument(
        "--seed", type=seed, default=0, help="the genetic algorithm's seed (0 or more)"
    )
    return parser


def read_problem(path: Path) -> Problem:
    try:
        problem = msgspec.json.decode(path.read_bytes(), type=Problem)
    except OSError as err:
        raise ProblemError(f"cannot read {path}: {err.strerror}") from None
    except (msgspec.ValidationError, msgspec.DecodeError) as err:
        raise ProblemError(f"{path}: {err}") from None
    ranges = problem.max_route_m
    if isinstance(ranges, list) and (
        len(ranges) != len(problem.units) or any(r <= 0 for r in ranges)
    ):
        raise ProblemError(f"{path}: max_route_m must have one positive range per unit")
    return problem


def unit_ranges(problem: Problem) -> dict[int, float]:
    """Unit index -> its range (m); empty without ranges."""
    ranges = problem.max_route_m
    if ranges is None:
        return {}
    if isinstance(ranges, list):
        return dict(enumerate(float(r) for r in ranges))
    return dict.fromkeys(range(len(problem.units)), float(ranges))


def cost_model(problem: Problem, base: Path) -> PlannerCosts:
    """The path-length model: straight lines, or paths on the problem's map."""
    if problem.map is None:
        return PlannerCosts(None)
    map_path = (base / problem.map) if not Path(problem.map).is_absolute() else Path(problem.map)
    if map_path.suffix == ".toml":
        scenario, _ = load_scenario(map_path)
        inflation_m = scenario.vehicle.body_radius_m + agent_config(scenario).inflation_margin_m
        return PlannerCosts(scenario_grid(scenario.map, inflation_m))
    blocked = load_map(map_path)
    rows, cols = blocked.shape
    spec = GridSpec(0.0, 0.0, problem.cell_m, rows, cols)
    return PlannerCosts(OccupancyGrid(spec, blocked, blocked.copy()))


def check_positions(problem: Problem, costs: PlannerCosts) -> None:
    """Refuse a unit or a target that is not finite, off the map or inside an inflated
    obstacle: no path starts or ends there (ProblemError naming it by its index)."""
    for kind, points in (("units", problem.units), ("targets", problem.targets)):
        for index, (x_m, y_m) in enumerate(points):
            if not (math.isfinite(x_m) and math.isfinite(y_m)):
                raise ProblemError(f"{kind}[{index}] = [{x_m}, {y_m}] is not a finite position")
            if not costs.is_free(x_m, y_m):
                raise ProblemError(
                    f"{kind}[{index}] = [{x_m:g}, {y_m:g}] is off the map or inside an "
                    "obstacle (inflated for the vehicles): no path can "
                    + ("start" if kind == "units" else "reach it")
                )


def solve(
    problem: Problem,
    method: Method,
    objective: Objective,
    time_limit_s: float,
    seed: int,
    costs: PlannerCosts,
) -> dict[str, Any]:
    """Allocate; returns the JSON-ready result (routes as target indices per unit)."""
    units = [(float(x), float(y)) for x, y in problem.units]
    targets = [(float(x), float(y)) for x, y in problem.targets]
    began = time.perf_counter()
    start = costs.from_to(units, targets)
    ranges = unit_ranges(problem)
    routing = RoutingProblem(
        start,
        costs.between(targets),
        start.copy() if problem.closed else None,  # path lengths are symmetric
        np.array([ranges.get(u, math.inf) for u in range(len(units))]) if ranges else None,
        problem.min_targets_per_unit,
    )
    solved = time.perf_counter()
    reasons: dict[str, str] = {}
    if method == "ga":
        routes, chosen = _genetic(routing, objective, time_limit_s, seed), "ga"
    else:
        routes, chosen, reasons = _allocated(routing, method, objective, seed, targets, ranges)
    solve_s = time.perf_counter() - solved
    lengths = route_lengths(routing, routes)
    served = {t for r in routes for t in r}
    return {
        "method": chosen,
        "objective": objective,
        "routes": routes,
        "route_lengths": [float(v) for v in lengths],
        "total": float(lengths.sum()),
        "longest": float(lengths.max(initial=0.0)),
        "unassigned": [t for t in range(len(targets)) if t not in served],
        "unreachable": [t for t in range(len(targets)) if not np.isfinite(start[:, t]).any()],
        "unassigned_reasons": {t: reasons[t] for t in sorted(reasons, key=int)},
        "cost": cost(routing, routes, objective),
        "costs_s": solved - began,
        "solve_s": solve_s,
    }


def _genetic(
    routing: RoutingProblem, objective: Objective, time_limit_s: float, seed: int
) -> list[list[int]]:
    """The GA for time_limit_s of wall time (it ignores ranges)."""
    from central.assignment.mtsp_ga import solve_ga

    deadline = time.monotonic() + time_limit_s
    return solve_ga(
        routing,
        objective,
        np.random.default_rng(seed),
        generations=10**9,
        should_stop=lambda: time.monotonic() >= deadline,
    )


def _allocated(
    routing: RoutingProblem,
    method: Method,
    objective: Objective,
    seed: int,
    targets: list[tuple[float, float]],
    ranges: dict[int, float],
) -> tuple[list[list[int]], str, dict[str, str]]:
    """Central's allocator (as `central.allocate`): routes, the method it chose, and the
    reasons of the targets it left."""
    ids = [str(i) for i in range(len(targets))]
    back = routing.return_costs
    options = RouteOptions(
        return_costs=None if back is None else dict(enumerate(back.tolist())),
        max_route_m=ranges,
        min_targets_per_unit=routing.min_targets_per_unit,
        seed=seed,
    )
    index = {xy: i for i, xy in reversed(list(enumerate(targets)))}
    allocation = allocate(
        "routes" if method == "multi-auction" else method,
        objective,
        ids,
        targets,
        dict(enumerate(routing.start_costs.tolist())),
        partial(among, routing.target_costs, index),
        options,
    )
    routes = [[int(t) for t in allocation.plans.get(u, ())] for u in range(routing.units)]
    chosen = "multi-auction" if allocation.method == "routes" else allocation.method
    return routes, chosen, allocation.unassigned


def among(between: np.ndarray, index: dict[tuple[float, float], int], points: Sequence) -> Any:
    """The rows and columns of `between` for these target points (the allocator asks for the
    targets it routes, a subset when some are out of range)."""
    rows = [index[(float(x), float(y))] for x, y in points]
    return between[np.ix_(rows, rows)]


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        problem = read_problem(args.problem)
        costs = cost_model(problem, args.problem.parent)
        check_positions(problem, costs)
    except (ProblemError, ScenarioError, MapFormatError, OSError) as err:
        print(f"swarm assign: {err}", file=sys.stderr)
        return 2
    objective = args.objective or problem.objective
    result = solve(problem, args.method, objective, args.time_limit, args.seed, costs)
    if any(math.isinf(v) for v in result["route_lengths"]):
        print("swarm assign: some targets cannot be reached from any unit", file=sys.stderr)
    if result["unreachable"]:
        print(
            f"swarm assign: targets {result['unreachable']} cannot be reached from any unit: "
            "left unassigned",
            file=sys.stderr,
        )
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
