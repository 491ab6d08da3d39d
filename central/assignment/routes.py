"""Routing problems for many targets per unit (paper II.C.2, Fig. 4, and IV.B).

Units start at their own positions; each visits an ordered list of targets (its route). Paths
are open (no return, no common end) unless the problem has return costs, which make them
closed tours back to each unit's depot (the mTSPLib variant). Costs are path lengths (metres):
the agents' own A* lengths from their positions, and central's planner between targets.

Objectives: "minsum" (energy: the sum of route lengths) and "minmax" (time: the longest).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

Objective = Literal["minsum", "minmax"]
OBJECTIVES: tuple[Objective, ...] = ("minsum", "minmax")
Routes = list[list[int]]
# min-max ties are broken by the total, with this weight (it never outweighs a real gain)
TIE_WEIGHT = 1e-6


@dataclass(frozen=True)
class RoutingProblem:
    """start_costs: (units, targets), unit u's start to target t. target_costs: (targets,
    targets), target a to target b. return_costs: (units, targets), target t back to unit
    u's depot, for closed tours; None for open paths. Unreachable pairs are +inf.
    max_route_m: (units,) each unit's range (m; +inf for none), None for no ranges.
    min_targets_per_unit: 1 if every unit must take at least one target (mTSPLib's MinSum
    rule), 0 if a unit may stay at base (its empty route costs nothing)."""

    start_costs: np.ndarray
    target_costs: np.ndarray
    return_costs: np.ndarray | None = None
    max_route_m: np.ndarray | None = None
    min_targets_per_unit: int = 0

    def __post_init__(self) -> None:
        units, targets = np.shape(self.start_costs)
        if np.shape(self.target_costs) != (targets, targets):
            raise ValueError(f"target_costs must be ({targets}, {targets})")
        if self.return_costs is not None and np.shape(self.return_costs) != (units, targets):
            raise ValueError(f"return_costs must be ({units}, {targets})")
        if self.max_route_m is not None and np.shape(self.max_route_m) != (units,):
            raise ValueError(f"max_route_m must be ({units},)")
        if self.min_targets_per_unit not in (0, 1):
            raise ValueError("min_targets_per_unit must be 0 or 1")

    @property
    def units(self) -> int:
        return int(np.shape(self.start_costs)[0])

    @property
    def targets(self) -> int:
        return int(np.shape(self.start_costs)[1])

    @staticmethod
    def euclidean(
        unit_xy: Sequence[Sequence[float]],
        target_xy: Sequence[Sequence[float]],
        closed: bool = False,
    ) -> RoutingProblem:
        """Straight-line costs between points (metres); closed: tours back to each start."""
        units = np.asarray(unit_xy, dtype=float).reshape(-1, 2)
        targets = np.asarray(target_xy, dtype=float).reshape(-1, 2)
        start = distances(units, targets)
        between = distances(targets, targets)
        return RoutingProblem(start, between, start.copy() if closed else None)


def distances(a_xy: np.ndarray, b_xy: np.ndarray) -> np.ndarray:
    """(len(a), len(b)) straight-line distances between two sets of points (m)."""
    a = np.asarray(a_xy, dtype=float).reshape(-1, 2)
    b = np.asarray(b_xy, dtype=float).reshape(-1, 2)
    return np.hypot(*(a[:, None, :] - b[None, :, :]).transpose(2, 0, 1))


def route_length(problem: RoutingProblem, unit: int, route: Sequence[int]) -> float:
    """Length (m) of one unit's route; 0 for an empty route."""
    if not route:
        return 0.0
    length = float(problem.start_costs[unit, route[0]])
    for a, b in zip(route[:-1], route[1:], strict=True):
        length += float(problem.target_costs[a, b])
    if problem.return_costs is not None:
        length += float(problem.return_costs[unit, route[-1]])
    return length


def route_lengths(problem: RoutingProblem, routes: Routes) -> np.ndarray:
    return np.array([route_length(problem, u, r) for u, r in enumerate(routes)])


def cost(problem: RoutingProblem, routes: Routes, objective: Objective) -> float:
    """The objective's value: the total, or the longest route plus TIE_WEIGHT * total."""
    lengths = route_lengths(problem, routes)
    if objective == "minsum":
        return float(lengths.sum())
    return float(lengths.max(initial=0.0) + TIE_WEIGHT * lengths.sum())


def check_routes(problem: RoutingProblem, routes: Routes) -> None:
    """Raise ValueError unless there is one route per unit and every target is in exactly one."""
    if len(routes) != problem.units:
        raise ValueError(f"{len(routes)} routes for {problem.units} units")
    seen = sorted(t for route in routes for t in route)
    if seen != list(range(problem.targets)):
        raise ValueError("every target must be visited exactly once")
