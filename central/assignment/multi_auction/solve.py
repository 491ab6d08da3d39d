"""The improved auction's entry point: construction, then the metaheuristic."""

from __future__ import annotations

import numpy as np

from central.assignment.multi_auction.construction import auction
from central.assignment.multi_auction.legs import leg_matrix, range_limits
from central.assignment.multi_auction.search import improve_routes
from central.assignment.routes import OBJECTIVES, Objective, Routes, RoutingProblem

CLOSE_TARGETS = 10  # routes are paired for moves when a target's 10 nearest reach across


def solve_multi_auction(
    problem: RoutingProblem,
    objective: Objective,
    rng: np.random.Generator,
    improve: bool = True,
    max_passes: int = 1000,
    rounds: int = 400,
) -> Routes:
    """Routes (one list of target indices per unit, in visiting order) by auction, then,
    with improve, local search (at most max_passes sweeps each time) and `rounds` rounds of
    ruin-and-recreate drawing from rng. The same rng state gives the same routes. Units may
    get an empty route unless problem.min_targets_per_unit. Routes longer than their unit's
    max_route_m pay RANGE_PENALTY per metre over, so they are avoided whenever the search
    finds a way; they are not forbidden (`central.allocate` drops what is still over)."""
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}")
    units, targets = problem.units, problem.targets
    if units == 0:
        if targets:
            raise ValueError("targets but no units")
        return []
    legs = leg_matrix(problem)
    routes = np.zeros((units, targets + 2), dtype=np.int64)
    routes[:, 0] = targets + np.arange(units)
    routes[:, 1] = targets + units + np.arange(units)
    sizes = np.zeros(units, dtype=np.int64)
    lengths = legs[targets + np.arange(units), targets + units + np.arange(units)].copy()
    limits = range_limits(problem)
    minmax = objective == "minmax"
    everyone = np.ones(targets, dtype=np.bool_)
    auction(legs, routes, sizes, lengths, limits, everyone, minmax, 0.0, rng, -1)  # no draws
    if improve and targets:
        near = np.minimum(legs[:targets, :targets], legs[:targets, :targets].T)
        np.fill_diagonal(near, -1.0)  # each target is its own nearest neighbour
        neighbours = np.argsort(near, axis=1, kind="stable").astype(np.int64)
        from_start = np.argsort(legs[targets : targets + units, :targets], axis=1, kind="stable")
        k = max(1, min(CLOSE_TARGETS, targets - 1))
        others = neighbours[:, 1 : k + 1] if targets > 1 else neighbours
        close = np.concatenate((others, from_start[:, :k]), axis=0)
        improve_routes(
            legs, routes, sizes, lengths, limits, minmax, max_passes, rounds, neighbours, close, rng
        )
    return [routes[u, 1 : sizes[u] + 1].tolist() for u in range(units)]
