"""From bids to plans: which unit serves which fixed targets, in which order.

Pure: the bids (each unit's own path lengths to the targets) and the target-to-target lengths
come in; a plan per unit comes out. The method follows the paper: the closest unit for one
target (Fig. 2); an auction while there are no more targets than units, so that every new
target re-runs the allocation of all known ones and keeps it coherent (II.C.2); routes of many
targets per unit beyond that, by the improved auction that replaced the genetic algorithm for
real time, with a min-sum or a min-max objective (Fig. 4, IV.B).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from central.assignment.auction import InfeasibleAssignment, auction_assign
from central.assignment.closest import closest_unit
from central.assignment.multi_auction import solve_multi_auction
from central.assignment.routes import Objective, RoutingProblem, distances, route_lengths

Point = tuple[float, float]
BIG_M = 1e9  # cost of a dummy unit: a target it gets is left for later


@dataclass(frozen=True)
class Allocation:
    """plans: unit -> target ids in visiting order (units given nothing are absent).
    route_lengths_m: unit -> its plan's length from the bids and target-to-target lengths."""

    method: str
    plans: dict[int, tuple[str, ...]]
    route_lengths_m: dict[int, float]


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
) -> Allocation:
    """start_costs: unit -> its path length to each target (inf: unreachable), in target order.
    between(points): the (n, n) path lengths between target positions."""
    units = sorted(start_costs)
    method = choose_method(mode, len(target_ids), len(units))
    if not units or not target_ids:
        return Allocation(method, {}, {})
    costs = np.array([start_costs[u] for u in units], dtype=float).reshape(len(units), -1)
    if method == "closest":
        plans = _closest(units, costs, target_ids)
    elif method == "auction":
        plans = _auction(units, costs, target_ids)
    else:
        plans = _routes(units, costs, target_ids, target_xy, between, objective)
    lengths = _lengths(plans, units, costs, target_ids, target_xy, between)
    return Allocation(method, plans, lengths)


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
    costs: np.ndarray,
    target_ids: Sequence[str],
    target_xy: Sequence[Point],
    between: Callable[[Sequence[Point]], np.ndarray],
    objective: Objective,
) -> dict:
    reachable = [c for c in range(len(target_ids)) if np.isfinite(costs[:, c]).any()]
    if not reachable:
        return {}
    problem = RoutingProblem(
        costs[:, reachable], np.asarray(between([target_xy[c] for c in reachable]))
    )
    routes = solve_multi_auction(problem, objective)
    return {
        units[u]: tuple(target_ids[reachable[t]] for t in route)
        for u, route in enumerate(routes)
        if route
    }


def _lengths(
    plans: dict[int, tuple[str, ...]],
    units: list[int],
    costs: np.ndarray,
    target_ids: Sequence[str],
    target_xy: Sequence[Point],
    between: Callable[[Sequence[Point]], np.ndarray],
) -> dict[int, float]:
    index = {t: i for i, t in enumerate(target_ids)}
    multi = any(len(plan) > 1 for plan in plans.values())
    matrix = np.asarray(between(list(target_xy))) if multi else np.zeros((len(target_ids),) * 2)
    problem = RoutingProblem(costs, matrix)
    rows = {u: r for r, u in enumerate(units)}
    routes: list[list[int]] = [[] for _ in units]
    for unit, plan in plans.items():
        routes[rows[unit]] = [index[t] for t in plan]
    lengths = route_lengths(problem, routes)
    return {u: float(lengths[rows[u]]) for u in plans if math.isfinite(lengths[rows[u]])}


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
