"""The leg matrix the kernels work on: every cost of a routing problem as one square array.

Costs are any non-negative matrices (asymmetric allowed); +inf (unreachable) is replaced by a
penalty larger than any finite solution, so routes avoid unreachable legs whenever they can.
"""

from __future__ import annotations

import numpy as np

from central.assignment.routes import RoutingProblem


def finite_costs(problem: RoutingProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(start, between, back) as float arrays with +inf replaced by a penalty larger than any
    finite solution; back is zeros for open paths. Raises ValueError on NaN or negatives."""
    back = problem.return_costs
    arrays = [
        np.asarray(problem.start_costs, dtype=float),
        np.asarray(problem.target_costs, dtype=float),
        np.zeros(np.shape(problem.start_costs)) if back is None else np.asarray(back, float),
    ]
    if any(np.isnan(a).any() or (a < 0).any() for a in arrays):
        raise ValueError("costs must be non-negative numbers or +inf")
    finite = [a[np.isfinite(a)] for a in arrays]
    largest = max((float(f.max()) for f in finite if f.size), default=0.0)
    penalty = (problem.targets + 2) * (largest + 1.0) * 10.0
    start, between, back_out = (np.where(np.isfinite(a), a, penalty) for a in arrays)
    return start, between, back_out


def leg_matrix(problem: RoutingProblem) -> np.ndarray:
    """Leg lengths between all nodes, shape (T + 2U)^2: targets 0..T-1, unit u's start T+u and
    its end T+U+u. start -> target is the start cost, target -> end the return cost (0 for
    open paths), a unit's start -> its own end is 0 (the empty route), or, when every unit
    must take a target, a penalty larger than any finite solution (so every move that empties
    a route pays it, and every move that fills one gains it)."""
    start, between, back = finite_costs(problem)
    units, targets = start.shape
    legs = np.zeros((targets + 2 * units, targets + 2 * units))
    legs[:targets, :targets] = between
    legs[targets : targets + units, :targets] = start
    legs[:targets, targets + units :] = back.T
    if problem.min_targets_per_unit:
        finite = legs[np.isfinite(legs)]
        penalty = (targets + 2) * (float(finite.max(initial=0.0)) + 1.0) * 10.0
        legs[targets + np.arange(units), targets + units + np.arange(units)] = penalty
    return legs


def range_limits(problem: RoutingProblem) -> np.ndarray:
    """Each unit's range (m) as a float array, +inf where it has none."""
    if problem.max_route_m is None:
        return np.full(problem.units, np.inf)
    return np.asarray(problem.max_route_m, dtype=float).reshape(problem.units)


# Kernels. Route u is the row routes[u, : sizes[u] + 2]: its start node, its targets at
# positions 1..sizes[u], its end node. With the start and end as nodes every leg is a plain
# look-up in the leg matrix M, which keeps the inner loops free of branches.
