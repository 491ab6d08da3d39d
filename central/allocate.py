"""From bids to plans: which unit serves which fixed targets, in which order.

Pure: the bids (each unit's own path lengths to the targets) and the target-to-target lengths
come in; a plan per unit comes out. The method follows the paper: the closest unit for one
target (Fig. 2); an auction while there are no more targets than units, so that every new
target re-runs the allocation of all known ones and keeps it coherent (II.C.2); routes of many
targets per unit beyond that, by the improved auction that replaced the genetic algorithm for
real time, with a min-sum or a min-max objective (Fig. 4, IV.B).

Options (`RouteOptions`): closed tours (each unit's path lengths from the targets back to its
home; a route's length then includes the way home), a range per unit (the longest route it
may fly, m), and whether every unit must take a target. A target no unit can reach within its
range, alone on its route, is left unassigned with the reason; so is a target dropped from a
route the solver could not fit within range (the longest such routes shed the targets that
shorten them most). Every plan returned is within its unit's range.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from central.assignment.auction import InfeasibleAssignment, auction_assign
from central.assignment.closest import closest_unit
from central.assignment.multi_auction import solve_multi_auction
from central.assignment.routes import (
    Objective,
    Routes,
    RoutingProblem,
    distances,
    route_length,
    route_lengths,
)

Point = tuple[float, float]
BIG_M = 1e9  # cost of a dummy unit: a target it gets is left for later
UNREACHABLE = "no unit can reach it"
OUT_OF_RANGE = "beyond every unit's range"
NO_ROOM = "no route within range could take it"


@dataclass(frozen=True)
class RouteOptions:
    """return_costs: unit -> its path length (m) from each target back home, in target
    order, for closed tours (None: open paths). max_route_m: unit -> the longest route it may
    fly (m; absent: no limit). min_targets_per_unit: 1 if every unit must take a target (for
    routes). seed: of the Generator the route search draws from."""

    return_costs: Mapping[int, Sequence[float]] | None = None
    max_route_m: Mapping[int, float] = field(default_factory=dict)
    min_targets_per_unit: int = 0
    seed: int = 0


@dataclass(frozen=True)
class Allocation:
    """plans: unit -> target ids in visiting order (units given nothing are absent).
    route_lengths_m: unit -> its plan's length from the bids and target-to-target lengths
    (with the way home for closed tours). unassigned: target id -> why no unit was given it
    (range or reachability; targets merely waiting for a free unit are not listed)."""

    method: str
    plans: dict[int, tuple[str, ...]]
    route_lengths_m: dict[int, float]
    unassigned: dict[str, str] = field(default_factory=dict)


def choose_method(mode: str, targets: int, units: int) -> str:
    """The allocator for a mode; "auto" picks by the counts, as the paper does."""
    if mode != "auto":
        return mode
    if targets == 1:
        return "closest"
    return "auction" if targets <= units else "routes"


def allocate(
    mode: str,
    objective: Objective,
    target_ids: Sequence[str],
    target_xy: Sequence[Point],
    start_costs: Mapping[int, Sequence[float]],
    between: Callable[[Sequence[Point]], np.ndarray],
    options: RouteOptions = RouteOptions(),
) -> Allocation:
    """start_costs: unit -> its path length to each target (inf: unreachable), in target order.
    between(points): the (n, n) path lengths between target positions."""
    units = sorted(start_costs)
    method = choose_method(mode, len(target_ids), len(units))
    if not units or not target_ids:
        return Allocation(method, {}, {})
    start = np.array([start_costs[u] for u in units], dtype=float).reshape(len(units), -1)
    back = None
    if options.return_costs is not None:
        back = np.array([options.return_costs[u] for u in units], dtype=float).reshape(start.shape)
    limits = np.array([options.max_route_m.get(u, math.inf) for u in units], dtype=float)
    alone = start + (0.0 if back is None else back)  # a route of this target only
    unassigned = _out_of_reach(target_ids, alone, limits)
    usable = [c for c in range(len(target_ids)) if target_ids[c] not in unassigned]
    single = np.where(alone <= limits[:, None], alone, math.inf)[:, usable]
    ids = [target_ids[c] for c in usable]
    if method in ("closest", "auction"):
        chosen = _closest if method == "closest" else _auction
        plans = chosen(units, single, ids)
        lengths = _single_lengths(plans, units, alone, target_ids)
    else:
        problem = RoutingProblem(
            start[:, usable],
            np.asarray(between([target_xy[c] for c in usable])).reshape(len(usable), -1),
            None if back is None else back[:, usable],
            limits if np.isfinite(limits).any() else None,
            options.min_targets_per_unit,
        )
        plans, lengths, dropped = _routes(units, problem, ids, objective, options.seed)
        unassigned.update(dict.fromkeys(dropped, NO_ROOM))
    return Allocation(method, plans, lengths, unassigned)


def _out_of_reach(
    target_ids: Sequence[str], alone: np.ndarray, limits: np.ndarray
) -> dict[str, str]:
    """Targets no unit can serve even alone: unreachable, or beyond every unit's range."""
    reasons = {}
    for column, target in enumerate(target_ids):
        trips = alone[:, column]
        if not np.isfinite(trips).any():
            reasons[target] = UNREACHABLE
        elif not (trips <= limits).any():
            row = int(np.argmin(trips - limits))
            reasons[target] = (
                f"{OUT_OF_RANGE} (unit's shortest route to it {trips[row]:.1f} m, "
                f"range {limits[row]:.1f} m)"
            )
    return reasons


def _closest(units: list[int], costs: np.ndarray, target_ids: Sequence[str]) -> dict:
    """Each target in turn to the closest unit still free (targets in the order given)."""
    plans: dict[int, tuple[str, ...]] = {}
    for column, target in enumerate(target_ids):
        free = {u: costs[row, column] for row, u in enumerate(units) if u not in plans}
        winner = closest_unit(free)
        if winner is not None:
            plans[winner] = (target,)
    return plans


def _auction(units: list[int], costs: np.ndarray, target_ids: Sequence[str]) -> dict:
    """One target per unit, minimum total; targets beyond the units (or unreachable) wait."""
    n_units, n_targets = costs.shape
    if n_targets == 0:
        return {}
    finite = np.where(np.isfinite(costs), costs, BIG_M)
    padded = finite
    if n_units < n_targets:  # dummy units take the targets left for later
        padded = np.vstack([finite, np.full((n_targets - n_units, n_targets), BIG_M)])
    try:
        result = auction_assign(np.round(padded * 1000.0))  # integer mm: optimal auction
    except InfeasibleAssignment:
        return {}
    return {
        units[row]: (target_ids[column],)
        for row, column in result.assignment.items()
        if row < n_units and np.isfinite(costs[row, column])
    }


def _routes(
    units: list[int],
    problem: RoutingProblem,
    target_ids: Sequence[str],
    objective: Objective,
    seed: int,
) -> tuple[dict[int, tuple[str, ...]], dict[int, float], list[str]]:
    """Plans by the improved auction, their lengths, and the targets dropped to bring routes
    within range."""
    if problem.targets == 0:
        return {}, {}, []
    routes = solve_multi_auction(problem, objective, np.random.default_rng(seed))
    dropped = [target_ids[t] for t in _fit_in_range(problem, routes)]
    found = route_lengths(problem, routes)
    plans = {units[u]: tuple(target_ids[t] for t in r) for u, r in enumerate(routes) if r}
    lengths = {
        units[u]: float(found[u]) for u, r in enumerate(routes) if r and np.isfinite(found[u])
    }
    return plans, lengths, dropped


def _fit_in_range(problem: RoutingProblem, routes: Routes) -> list[int]:
    """Drop targets (in place) from routes over their unit's range, each time the one whose
    removal shortens its route most; returns the targets dropped. Bounded: one a step."""
    if problem.max_route_m is None:
        return []
    dropped = []
    for u, route in enumerate(routes):
        limit = float(problem.max_route_m[u])
        while route and route_length(problem, u, route) > limit:
            saved = [
                route_length(problem, u, route)
                - route_length(problem, u, route[:i] + route[i + 1 :])
                for i in range(len(route))
            ]
            dropped.append(route.pop(int(np.argmax(saved))))
    return dropped


def _single_lengths(
    plans: dict[int, tuple[str, ...]],
    units: list[int],
    alone: np.ndarray,
    target_ids: Sequence[str],
) -> dict[int, float]:
    """Lengths of one-target plans: the unit's path to it (and home, for closed tours)."""
    index = {t: i for i, t in enumerate(target_ids)}
    rows = {u: r for r, u in enumerate(units)}
    return {u: float(alone[rows[u], index[p[0]]]) for u, p in plans.items()}


def warm_up_allocators() -> None:
    """Run the compiled allocators once on a tiny problem (numba compiles on first use)."""
    between = euclidean_matrix
    points = [(0.0, 0.0), (1.0, 0.0), (2.0, 1.0)]
    for mode in ("auction", "routes"):
        allocate(
            mode,
            "minmax",
            ["a", "b", "c"],
            points,
            {1: [1.0, 2.0, 3.0], 2: [2.0, 1.0, 1.0]},
            between,
        )


def euclidean_matrix(points: Sequence[Point]) -> np.ndarray:
    """Straight-line lengths between points (m)."""
    xy = np.asarray(points, dtype=float).reshape(-1, 2)
    return distances(xy, xy)
