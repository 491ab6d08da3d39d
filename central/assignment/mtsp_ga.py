"""Genetic algorithm for more targets than units (paper II.C.2, Fig. 4): the classic mTSP GA.

A chromosome is a permutation of the targets and (units - 1) sorted break points in 0..T that
cut it into one sub-list per unit: unit k visits perm[breaks[k-1]:breaks[k]] in order from its
own start (an open path, or a closed tour back to its depot when the problem has return
costs). Equal break points give a unit an empty route, so the GA can keep units out.

Each generation (after Kirk's mtspofs_ga) the population is shuffled into groups of 8; the
fittest of each group survives unchanged (elitism by tournament) and also yields 7 mutants,
all with the same two random positions I < J: flip (reverse perm[I..J]), swap (perm[I] and
perm[J]), slide (rotate perm[I..J] left by one), new random break points, and flip, swap and
slide each with one break point moved. Fitness is `routes.cost` (the total, or the longest
route plus TIE_WEIGHT times the total). The generations run compiled by numba (cached on disk
after the first call), CHUNK at a time, on random numbers drawn for the chunk from the
Generator passed in, the only source of randomness. The budget is a number of generations and
an optional `should_stop` callable from the caller, asked between chunks (the module reads no
clock).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit

from central.assignment.multi_auction.legs import finite_costs
from central.assignment.routes import OBJECTIVES, TIE_WEIGHT, Objective, Routes, RoutingProblem

GROUP = 8  # tournament group size: one survivor and its 7 mutants
CHUNK = 32  # generations per compiled call; random numbers are drawn per chunk


@njit(cache=True)
def chromosome_cost(S, C, R, perm, breaks, minmax):
    """`routes.cost` of one chromosome (S, C, R: finite start, between and back costs)."""
    units, targets = S.shape[0], perm.size
    total = longest = 0.0
    low = 0
    for k in range(units):
        high = breaks[k] if k < units - 1 else targets
        if high > low:
            length = S[k, perm[low]] + R[k, perm[high - 1]]
            for i in range(low, high - 1):
                length += C[perm[i], perm[i + 1]]
            total += length
            longest = max(longest, length)
        low = high
    return longest + TIE_WEIGHT * total if minmax else total


@njit(cache=True)
def _mutate(child, op, low, high):
    """Apply mutant op (1 flip, 2 swap, 3 slide; 0 none) to child between low and high."""
    if op == 1:
        for k in range((high - low + 1) // 2):
            child[low + k], child[high - k] = child[high - k], child[low + k]
    elif op == 2:
        child[low], child[high] = child[high], child[low]
    elif op == 3:
        first = child[low]
        for i in range(low, high):
            child[i] = child[i + 1]
        child[high] = first


@njit(cache=True)
def _move_break(breaks, which, where):
    """Move break point `which` to `where`, keeping the break points sorted."""
    breaks[which] = where
    while which > 0 and breaks[which - 1] > breaks[which]:
        breaks[which - 1], breaks[which] = breaks[which], breaks[which - 1]
        which -= 1
    while which < breaks.size - 1 and breaks[which + 1] < breaks[which]:
        breaks[which + 1], breaks[which] = breaks[which], breaks[which + 1]
        which += 1


@njit(cache=True)
def _generations(S, C, R, perms, breaks, fitness, best, draws, minmax):
    """Run one chunk of generations in place: perms, breaks and fitness are the population,
    best = (perm, breaks, value[1]) the best chromosome so far, draws the chunk's random
    numbers (see _draw)."""
    order, low, high, fresh, which, where = draws
    best_perm, best_breaks, best_value = best
    size = perms.shape[0]
    for g in range(order.shape[0]):
        parents, parent_breaks = perms.copy(), breaks.copy()
        for group in range(size // GROUP):
            members = order[g, group * GROUP : (group + 1) * GROUP]
            winner = members[np.argmin(fitness[members])]
            for o in range(GROUP):
                row = group * GROUP + o
                perms[row] = parents[winner]
                breaks[row] = parent_breaks[winner]
                _mutate(perms[row], o % 4, low[g, group], high[g, group])
                if o == 4:
                    breaks[row] = fresh[g, group]
                elif o > 4 and breaks.shape[1]:
                    _move_break(breaks[row], which[g, group, o - 5], where[g, group, o - 5])
        for row in range(size):
            fitness[row] = chromosome_cost(S, C, R, perms[row], breaks[row], minmax)
            if fitness[row] < best_value[0]:
                best_value[0] = fitness[row]
                best_perm[:], best_breaks[:] = perms[row], breaks[row]


def _draw(rng: np.random.Generator, count: int, size: int, units: int, targets: int) -> tuple:
    """Random numbers for count generations: group orders (a permutation of the population
    per generation), the positions low <= high of each group's mutants, fresh break points,
    and for 3 mutants which break point moves and where."""
    groups = size // GROUP
    order = np.argsort(rng.random((count, size)), axis=1)
    first = rng.integers(0, targets, (count, groups))
    second = rng.integers(0, max(targets - 1, 1), (count, groups))
    second = np.where(targets > 1, second + (second >= first), first)
    fresh = np.sort(rng.integers(0, targets + 1, (count, groups, units - 1)), axis=2)
    which = rng.integers(0, max(units - 1, 1), (count, groups, 3))
    where = rng.integers(0, targets + 1, (count, groups, 3))
    return order, np.minimum(first, second), np.maximum(first, second), fresh, which, where


def _split(perm: np.ndarray, breaks: np.ndarray) -> Routes:
    bounds = [0, *breaks.tolist(), perm.size]
    return [perm[a:b].tolist() for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


def solve_ga(
    problem: RoutingProblem,
    objective: Objective,
    rng: np.random.Generator,
    generations: int = 2000,
    population: int = 80,
    should_stop: Callable[[], bool] | None = None,
) -> Routes:
    """The best routes found (one list of target indices per unit, in visiting order) after
    `generations` generations of `population` chromosomes (rounded up to a multiple of 8),
    or earlier once should_stop() returns True (asked every CHUNK generations)."""
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}")
    units, targets = problem.units, problem.targets
    if units == 0:
        if targets:
            raise ValueError("targets but no units")
        return []
    if targets == 0:
        return [[] for _ in range(units)]
    start, between, back = finite_costs(problem)
    minmax = objective == "minmax"
    size = GROUP * max(1, -(-population // GROUP))
    perms = np.argsort(rng.random((size, targets)), axis=1)
    breaks = np.sort(rng.integers(0, targets + 1, (size, units - 1)), axis=1)
    fitness = np.array(
        [
            chromosome_cost(start, between, back, p, b, minmax)
            for p, b in zip(perms, breaks, strict=True)
        ]
    )
    leader = int(np.argmin(fitness))
    best = (perms[leader].copy(), breaks[leader].copy(), fitness[leader : leader + 1].copy())
    done = 0
    while done < generations and not (done and should_stop is not None and should_stop()):
        count = min(CHUNK, generations - done)
        draws = _draw(rng, count, size, units, targets)
        _generations(start, between, back, perms, breaks, fitness, best, draws, minmax)
        done += count
    return _split(best[0], best[1])
