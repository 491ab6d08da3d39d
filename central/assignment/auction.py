"""Auction allocator (paper II.C.2): one target per unit, minimum total cost (Bertsekas).

The paper's auction has "n people and n objects" and maximises the total benefit, "modified to
account for a higher number of vehicles than targets ... capable of leaving agents out". Here
the targets are the bidders (every one must be served) and the units are the objects (some
stay out); the benefit of unit u for target t is -costs[u, t].

Forward auction with epsilon scaling: each phase starts with every target unassigned and the
prices of the phase before; an unassigned target bids for its best unit (value = benefit -
price), raising that price by (best - second best) + epsilon, and takes it from its holder.
At the end every target holds a unit within epsilon of its best (epsilon-complementary
slackness). With more units than targets that alone bounds nothing: a unit left out may keep
a high price from an earlier phase. So each phase closes with reverse iterations (Bertsekas
and Castanon 1992, the asymmetric assignment problem): with floor = the lowest price of a held
unit, every unit left out above the floor either drops to it or, when some target values it
more than the floor by epsilon, takes that target from the unit it held. Then units left out
are priced at most the floor and held ones at least, and the total is within targets * epsilon
of the optimum. Integer costs with the default final epsilon 1 / (targets + 1) are solved
exactly, and in integer arithmetic: costs are scaled by targets + 1 so that every price is an
integer (while the scaled costs stay far below 2**53, where float64 is exact; wider ones run in
plain floating point).

+inf marks a unit that cannot do a target. Whether every target can be served is checked first
(a maximum matching); the auction then runs with +inf replaced by a cost larger than any
feasible total plus targets * epsilon, so it is never part of the result. Bids are counted and
bounded: a bid raises a price by at least epsilon and no price can rise more than the spread of
benefits and prices in one phase, so exceeding that bound means broken arithmetic, and raises.

Ties go to the lowest index: targets bid in index order, then in the order they were outbid;
a bidder prefers the lowest-indexed of equally good units, and a unit bidding back the
lowest-indexed of equally good targets. So the result is deterministic, but among several
optima it is the one the bidding reaches, not always the lowest-indexed. The bidding loops are
compiled by numba (cached on disk after the first call).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching

EXACT_LIMIT = 2.0**53  # float64 holds every integer below this exactly
HEADROOM = 64.0  # integer mode only while benefits span less than EXACT_LIMIT / HEADROOM
MAX_BIDS = 2**62


@dataclass(frozen=True)
class AuctionResult:
    """assignment: unit index -> target index (units left out are absent). total_cost: the
    sum of the assigned costs. rounds: bidding iterations (forward and reverse) over all
    epsilon phases. epsilon: the final epsilon, in cost units."""

    assignment: dict[int, int]
    total_cost: float
    rounds: int
    epsilon: float


class InfeasibleAssignment(ValueError):
    """No assignment serves every target. `target` cannot be served together with the others:
    it is one of `targets`, which only `units` (fewer of them) can do."""

    def __init__(self, target: int, targets: tuple[int, ...], units: tuple[int, ...]) -> None:
        self.target, self.targets, self.units = target, targets, units
        if not units:
            reason = "no unit can do it (all its costs are +inf)"
        else:
            reason = f"targets {list(targets)} can only be done by units {list(units)}"
        super().__init__(f"target {target} cannot be served: {reason}")


class AuctionDidNotConverge(RuntimeError):
    """The bids exceeded their proven bound (only non-finite or rounded-away arithmetic can)."""


def auction_assign(
    costs: np.ndarray, epsilon: float | None = None, scaling: float = 4.0
) -> AuctionResult:
    """Minimum-cost assignment of every target to its own unit, by auction.

    costs: (units, targets), units >= targets; +inf means the unit cannot do the target.
    epsilon: the final epsilon, in cost units; the total is within targets * epsilon of the
    optimum. Default 1 / (targets + 1): optimal on integer costs. scaling (> 1): epsilon is
    divided by it from phase to phase, starting from half the spread of the finite costs.
    Raises ValueError on a bad matrix or argument, InfeasibleAssignment when no assignment
    serves every target.
    """
    matrix = _validated(costs, epsilon, scaling)
    units, targets = matrix.shape
    final = 1.0 / (targets + 1) if epsilon is None else float(epsilon)
    if targets == 0:
        return AuctionResult({}, 0.0, 0, final)
    finite = np.isfinite(matrix)
    if not finite.all():
        _require_feasible(finite)
    benefit, final_scaled, integral = _benefits(matrix, finite, epsilon)
    spread = float(benefit.max() - benefit.min())
    start = float(-benefit[finite.T].min()) / 2.0  # half the spread of the finite costs
    prices = np.zeros(units)
    unit_of_target = np.full(targets, -1, dtype=np.int64)
    target_of_unit = np.full(units, -1, dtype=np.int64)
    rounds = 0
    for eps in _phases(start, final_scaled, scaling, integral):
        for stage in (_forward_stage, _reverse_stage):
            limit = _bid_limit(units, spread + float(prices.max() - prices.min()), eps)
            bids = stage(benefit, prices, unit_of_target, target_of_unit, eps, limit)
            if bids < 0:
                raise AuctionDidNotConverge(f"more than {limit} bids at epsilon {eps}")
            rounds += bids
    assignment = {int(unit_of_target[t]): t for t in range(targets)}
    total = math.fsum(float(matrix[u, t]) for u, t in assignment.items())
    return AuctionResult(dict(sorted(assignment.items())), total, rounds, final)


def _validated(costs: np.ndarray, epsilon: float | None, scaling: float) -> np.ndarray:
    """costs as a float (units, targets) array, or ValueError saying what is wrong."""
    matrix = np.asarray(costs, dtype=np.float64)
    if matrix.ndim != 2:
        raise ValueError(f"costs must be a (units, targets) matrix, got shape {matrix.shape}")
    units, targets = matrix.shape
    if units < targets:
        raise ValueError(f"{targets} targets for {units} units: need units >= targets")
    if np.isnan(matrix).any():
        raise ValueError("costs contain NaN")
    if (matrix == -np.inf).any():
        raise ValueError("costs contain -inf (only +inf, cannot do, is allowed)")
    if epsilon is not None and not (math.isfinite(epsilon) and epsilon > 0):
        raise ValueError(f"epsilon must be finite and > 0, got {epsilon}")
    if not (math.isfinite(scaling) and scaling > 1):
        raise ValueError(f"scaling must be finite and > 1, got {scaling}")
    return matrix


def _benefits(
    matrix: np.ndarray, finite: np.ndarray, epsilon: float | None
) -> tuple[np.ndarray, float, bool]:
    """(targets, units) benefits, the final epsilon in their units, and whether both are
    integers. Costs are shifted to start at 0 (every assignment has as many terms, so the
    optimum is the same); with the default epsilon and integer differences, they are also
    scaled by targets + 1, so that the final epsilon is 1 and every price an integer."""
    targets = matrix.shape[1]
    shifted = np.where(finite, matrix - matrix[finite].min(), 0.0)
    if not math.isfinite(float(shifted.max())):
        raise ValueError("the finite costs span a range beyond float64")
    final = 1.0 / (targets + 1) if epsilon is None else epsilon
    integral = False
    if epsilon is None and np.array_equal(shifted, np.round(shifted)):
        spread = float(shifted.max()) * (targets + 1)
        widest = spread if finite.all() else _forbidden_cost(targets, spread, 1.0)
        integral = widest * HEADROOM < EXACT_LIMIT
    if integral:
        shifted *= targets + 1
        final = 1.0
    if not finite.all():
        forbidden = _forbidden_cost(targets, float(shifted.max()), final)
        if not math.isfinite(forbidden):
            raise ValueError("the finite costs span too wide a range to stand in for +inf")
        shifted[~finite] = forbidden
    return np.ascontiguousarray(-shifted.T), final, integral


def _forbidden_cost(targets: int, spread: float, final: float) -> float:
    """A cost for +inf above any feasible total (at most targets * spread, costs starting at
    0) plus the targets * final the auction may miss the optimum by: never in the result."""
    return (targets + 1) * (spread + final) + 1.0


def _require_feasible(finite: np.ndarray) -> None:
    """Raise InfeasibleAssignment unless some assignment serves every target.

    The target named is canonical (not the matching's choice): the lowest one that no unit can
    do, else the lowest one that some maximum matching leaves out. Those left out by some
    maximum matching are the targets reached by alternating paths from the ones this matching
    leaves out; together they can only be done by the units on those paths, which are fewer.
    """
    units = finite.shape[0]
    if not finite.any(axis=0).all():
        target = int(np.flatnonzero(~finite.any(axis=0))[0])
        raise InfeasibleAssignment(target, (target,), ())
    can_do = finite.T  # (targets, units)
    unit_of_target = maximum_bipartite_matching(csr_matrix(can_do), perm_type="column")
    left_out = [int(t) for t in np.flatnonzero(unit_of_target < 0)]
    if not left_out:
        return
    target_of_unit = np.full(units, -1, dtype=np.int64)
    matched = np.flatnonzero(unit_of_target >= 0)
    target_of_unit[unit_of_target[matched]] = matched
    reached_targets, reached_units = set(left_out), set()
    frontier = list(left_out)
    while frontier:
        target = frontier.pop()
        for unit in np.flatnonzero(can_do[target]):
            if int(unit) not in reached_units:
                reached_units.add(int(unit))
                holder = int(target_of_unit[unit])  # matched: else the matching was not maximum
                if holder not in reached_targets:
                    reached_targets.add(holder)
                    frontier.append(holder)
    group = tuple(sorted(reached_targets))
    raise InfeasibleAssignment(group[0], group, tuple(sorted(reached_units)))


def _phases(start: float, final: float, scaling: float, integral: bool) -> list[float]:
    """The epsilons, from start down to final, divided by scaling each phase (integers in
    integer mode, where final is 1)."""
    eps = max(start, final)
    if integral:
        eps = float(math.floor(eps))
    epsilons = [eps]
    while eps > final:
        eps = max(final, eps / scaling)
        if integral:
            eps = float(math.floor(eps))
        epsilons.append(eps)
    return epsilons


def _bid_limit(units: int, spread: float, eps: float) -> int:
    """Twice the proven bound on the bids of one stage: every bid raises a price (forward) or a
    target's profit (reverse) by at least eps, none can rise more than `spread` (benefits plus
    prices) in a stage, and there are at most `units` prices and fewer targets."""
    bound = 2.0 * units * (spread / eps + 2.0) + 16.0
    return int(min(bound, MAX_BIDS))


@njit(cache=True)
def _forward_stage(
    benefit: np.ndarray,
    prices: np.ndarray,
    unit_of_target: np.ndarray,
    target_of_unit: np.ndarray,
    eps: float,
    limit: int,
) -> int:
    """Gauss-Seidel forward auction from no assignment until every target holds a unit.
    Returns the number of bids, or -1 past `limit`. Updates prices and the assignment."""
    targets, units = benefit.shape
    unit_of_target[:] = -1
    target_of_unit[:] = -1
    queue = np.arange(targets)  # circular FIFO of unassigned targets
    head, waiting, bids = 0, targets, 0
    while waiting > 0:
        if bids >= limit:
            return -1
        bidder = queue[head]
        head = (head + 1) % targets
        waiting -= 1
        best, second, choice = -np.inf, -np.inf, 0
        for unit in range(units):
            value = benefit[bidder, unit] - prices[unit]
            if value > best:
                best, second, choice = value, best, unit
            elif value > second:
                second = value
        if units == 1:
            second = best
        prices[choice] = benefit[bidder, choice] - second + eps
        outbid = target_of_unit[choice]
        if outbid >= 0:
            unit_of_target[outbid] = -1
            queue[(head + waiting) % targets] = outbid
            waiting += 1
        target_of_unit[choice] = bidder
        unit_of_target[bidder] = choice
        bids += 1
    return bids


@njit(cache=True)
def _reverse_stage(
    benefit: np.ndarray,
    prices: np.ndarray,
    unit_of_target: np.ndarray,
    target_of_unit: np.ndarray,
    eps: float,
    limit: int,
) -> int:
    """Reverse iterations after a forward stage: until every unit left out is priced at most
    the floor (the lowest price of a held unit), one of them above it bids for the target that
    values it most, or drops to the floor when none values it above floor + eps. Returns the
    number of iterations, or -1 past `limit`."""
    targets, units = benefit.shape
    spare = units - targets
    if spare == 0:
        return 0
    floor = np.inf
    profit = np.empty(targets)
    for target in range(targets):
        held = unit_of_target[target]
        floor = min(floor, prices[held])
        profit[target] = benefit[target, held] - prices[held]
    queue = np.empty(spare, dtype=np.int64)  # circular FIFO of units left out above the floor
    head, waiting, bids = 0, 0, 0
    for unit in range(units):
        if target_of_unit[unit] < 0 and prices[unit] > floor:
            queue[waiting] = unit
            waiting += 1
    while waiting > 0:
        if bids >= limit:
            return -1
        unit = queue[head]
        head = (head + 1) % spare
        waiting -= 1
        bids += 1
        best, second, choice = -np.inf, -np.inf, 0
        for target in range(targets):
            value = benefit[target, unit] - profit[target]
            if value > best:
                best, second, choice = value, best, target
            elif value > second:
                second = value
        if floor >= best - eps:
            prices[unit] = floor
            continue
        prices[unit] = max(floor, second - eps)
        freed = unit_of_target[choice]
        target_of_unit[freed] = -1
        unit_of_target[choice] = unit
        target_of_unit[unit] = choice
        profit[choice] = benefit[choice, unit] - prices[unit]
        if prices[freed] > floor:
            queue[(head + waiting) % spare] = freed
            waiting += 1
    return bids
