"""Many targets per unit (paper II.C.2, IV.B): the GA and the improved auction against brute
force on small instances, plus validity, closed tours, units left out, balance, determinism."""

from __future__ import annotations

import functools
import itertools
from collections.abc import Callable

import numpy as np
import pytest

from central.assignment.mtsp_ga import chromosome_cost, solve_ga
from central.assignment.multi_auction import finite_costs, solve_multi_auction
from central.assignment.routes import (
    OBJECTIVES,
    TIE_WEIGHT,
    Objective,
    Routes,
    RoutingProblem,
    check_routes,
    cost,
    route_lengths,
)

# The improved auction is a heuristic: on the small instances below it must be optimal on at
# least AUCTION_OPTIMAL_SHARE of them and never worse than AUCTION_FACTOR x the optimum.
AUCTION_FACTOR = 1.02
AUCTION_OPTIMAL_SHARE = 0.95  # seen: optimal on all 41
GA_SEEDS, GA_MUST_FIND = 20, 18  # the GA finds the optimum on >= 18 of 20 seeds


def small_problem(seed: int, units: int, targets: int, closed: bool, kind: str) -> RoutingProblem:
    """Euclidean points in a 100 m square, or arbitrary asymmetric costs (1-50 m)."""
    rng = np.random.default_rng(seed)
    if kind == "euclid":
        units_xy, targets_xy = rng.uniform(0, 100, (units, 2)), rng.uniform(0, 100, (targets, 2))
        return RoutingProblem.euclidean(units_xy.tolist(), targets_xy.tolist(), closed)
    between = rng.uniform(1, 50, (targets, targets))
    np.fill_diagonal(between, 0.0)
    back = rng.uniform(1, 50, (units, targets)) if closed else None
    return RoutingProblem(rng.uniform(1, 50, (units, targets)), between, back)


@functools.cache
def orderings(count: int) -> np.ndarray:
    """Every permutation of range(count), one a row."""
    return np.array(list(itertools.permutations(range(count))))


def best_route_lengths(problem: RoutingProblem) -> np.ndarray:
    """best[u, mask]: unit u's shortest route over exactly the targets in the bit mask, every
    visiting order tried."""
    units, targets = problem.units, problem.targets
    back = problem.return_costs if problem.return_costs is not None else np.zeros((units, targets))
    best = np.zeros((units, 1 << targets))
    for mask in range(1, 1 << targets):
        members = np.array([t for t in range(targets) if mask >> t & 1])
        orders = members[orderings(members.size)]
        chain = problem.target_costs[orders[:, :-1], orders[:, 1:]].sum(axis=1)
        for u in range(units):
            lengths = problem.start_costs[u, orders[:, 0]] + chain + back[u, orders[:, -1]]
            best[u, mask] = lengths.min()
    return best


def brute_force(problem: RoutingProblem, objective: Objective, best: np.ndarray) -> float:
    """The optimal `cost`: every assignment of targets to units (units may get none), each
    unit's targets in their best order."""
    units, targets = problem.units, problem.targets
    labels = np.array(list(itertools.product(range(units), repeat=targets)))
    bits = 1 << np.arange(targets)
    masks = np.stack([((labels == u) * bits).sum(axis=1) for u in range(units)], axis=1)
    lengths = best[np.arange(units)[None, :], masks]
    total = lengths.sum(axis=1)
    values = total if objective == "minsum" else lengths.max(axis=1) + TIE_WEIGHT * total
    return float(values.min())


# (seed, units, targets, closed, kind): 1-3 units, 5-8 targets, open and closed, asymmetric too;
# the last one is an instance where plain relocations and swaps stall (3 units, min-max)
CASES = [
    (seed, 1 + seed % 3, 5 + seed % 4, seed % 2 == 1, "asym" if seed % 5 == 4 else "euclid")
    for seed in range(40)
] + [(7, 3, 7, False, "euclid")]


@pytest.fixture(scope="module")
def optima() -> dict[tuple, dict[Objective, float]]:
    found = {}
    for case in CASES:
        problem = small_problem(*case)
        best = best_route_lengths(problem)
        found[case] = {o: brute_force(problem, o, best) for o in OBJECTIVES}
    return found


def is_optimal(value: float, optimum: float) -> bool:
    return value <= optimum * (1 + 1e-9) + 1e-9


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_auction_is_near_optimal_on_small_instances(
    objective: Objective, optima: dict[tuple, dict[Objective, float]]
) -> None:
    optimal = 0
    for case in CASES:
        problem = small_problem(*case)
        routes = solve_multi_auction(problem, objective, np.random.default_rng(0))
        check_routes(problem, routes)
        value, optimum = cost(problem, routes, objective), optima[case][objective]
        assert value >= optimum * (1 - 1e-9), "better than brute force: the oracle is wrong"
        assert value <= AUCTION_FACTOR * optimum, (case, value, optimum)
        optimal += is_optimal(value, optimum)
    assert optimal >= AUCTION_OPTIMAL_SHARE * len(CASES), optimal


def ga_problem(seed: int, closed: bool) -> RoutingProblem:
    return small_problem(100 + seed, 2 + seed % 2, 7, closed, "euclid")


@pytest.fixture(scope="module")
def ga_optima() -> dict[tuple[int, bool], dict[Objective, float]]:
    found = {}
    for seed in range(GA_SEEDS):
        for closed in (False, True):
            problem = ga_problem(seed, closed)
            best = best_route_lengths(problem)
            found[seed, closed] = {o: brute_force(problem, o, best) for o in OBJECTIVES}
    return found


@pytest.mark.parametrize("objective", OBJECTIVES)
@pytest.mark.parametrize("closed", [False, True])
def test_ga_finds_the_optimum_on_most_seeds(
    objective: Objective, closed: bool, ga_optima: dict[tuple[int, bool], dict[Objective, float]]
) -> None:
    """Each seed draws its own instance (2-3 units, 7 targets) and seeds the GA."""
    found = 0
    for seed in range(GA_SEEDS):
        problem, optimum = ga_problem(seed, closed), ga_optima[seed, closed][objective]
        routes = solve_ga(problem, objective, np.random.default_rng(seed), 1500, 64)
        check_routes(problem, routes)
        value = cost(problem, routes, objective)
        assert value >= optimum * (1 - 1e-9)
        found += is_optimal(value, optimum)
    assert found >= GA_MUST_FIND, found


def test_ga_fitness_is_the_cost_of_the_split_routes() -> None:
    for closed in (False, True):
        problem = small_problem(3, 4, 9, closed, "asym")
        rng = np.random.default_rng(0)
        for _ in range(30):
            perm = rng.permutation(9)
            breaks = np.sort(rng.integers(0, 10, 3))
            bounds = [0, *breaks.tolist(), 9]
            routes = [perm[a:b].tolist() for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
            for objective in OBJECTIVES:
                fitness = chromosome_cost(
                    *finite_costs(problem), perm, breaks, objective == "minmax"
                )
                assert fitness == pytest.approx(cost(problem, routes, objective))


Solver = Callable[[RoutingProblem, Objective], Routes]
SOLVERS: dict[str, Solver] = {
    "auction": lambda p, o: solve_multi_auction(p, o, np.random.default_rng(0)),
    "ga": lambda p, o: solve_ga(p, o, np.random.default_rng(1), 400, 40),
}


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("objective", OBJECTIVES)
@pytest.mark.parametrize("closed", [False, True])
def test_routes_are_valid_on_larger_instances(
    solver: str, objective: Objective, closed: bool
) -> None:
    for seed, (units, targets) in enumerate([(4, 30), (1, 12), (6, 4), (3, 1), (2, 0)]):
        problem = small_problem(seed, units, targets, closed, "euclid")
        routes = SOLVERS[solver](problem, objective)
        check_routes(problem, routes)


@pytest.mark.parametrize("solver", SOLVERS)
def test_a_far_unit_is_left_out(solver: str) -> None:
    rng = np.random.default_rng(5)
    targets_xy = rng.uniform(0, 20, (7, 2)).tolist()
    problem = RoutingProblem.euclidean([(0, 0), (5, 5), (900, 900)], targets_xy)
    for objective in OBJECTIVES:
        routes = SOLVERS[solver](problem, objective)
        assert routes[2] == []


@pytest.mark.parametrize("solver", SOLVERS)
def test_minmax_balances_where_minsum_does_not(solver: str) -> None:
    """Unit 0 sweeps the line x = 1..10 alone in 10 m (the min-sum optimum); min-max brings
    unit 1 in from (10, 5): 7 m each, 14 m in all."""
    problem = RoutingProblem.euclidean([(0, 0), (10, 5)], [(x, 0) for x in range(1, 11)])
    energy = route_lengths(problem, SOLVERS[solver](problem, "minsum"))
    time = route_lengths(problem, SOLVERS[solver](problem, "minmax"))
    assert energy.sum() == pytest.approx(10.0) and energy.max() == pytest.approx(10.0)
    assert time.max() == pytest.approx(7.0) and time.sum() == pytest.approx(14.0)
    assert time.max() < energy.max() and energy.sum() < time.sum()


def test_improvement_never_hurts() -> None:
    for seed in range(6):
        problem = small_problem(seed, 4, 25, seed % 2 == 1, "asym" if seed % 3 else "euclid")
        for objective in OBJECTIVES:
            plain = cost(
                problem,
                solve_multi_auction(problem, objective, np.random.default_rng(0), improve=False),
                objective,
            )
            improved = cost(
                problem,
                solve_multi_auction(problem, objective, np.random.default_rng(0)),
                objective,
            )
            assert improved <= plain + 1e-9


def test_unreachable_legs_are_avoided() -> None:
    problem = small_problem(2, 2, 6, False, "asym")
    start = problem.start_costs.copy()
    start[0, :] = np.inf  # unit 0 reaches nothing
    between = problem.target_costs.copy()
    between[0, 1] = between[1, 0] = np.inf
    blocked = RoutingProblem(start, between)
    for objective in OBJECTIVES:
        for routes in (
            solve_multi_auction(blocked, objective, np.random.default_rng(0)),
            solve_ga(blocked, objective, np.random.default_rng(0), 300, 40),
        ):
            assert routes[0] == [] and np.isfinite(cost(blocked, routes, objective))


def test_deterministic() -> None:
    problem = small_problem(4, 5, 30, False, "euclid")
    for objective in OBJECTIVES:
        assert solve_multi_auction(
            problem, objective, np.random.default_rng(0)
        ) == solve_multi_auction(problem, objective, np.random.default_rng(0))
        first = solve_ga(problem, objective, np.random.default_rng(9), 50)
        assert first == solve_ga(problem, objective, np.random.default_rng(9), 50)


def test_ga_stops_when_asked() -> None:
    calls: list[int] = []

    def should_stop() -> bool:
        calls.append(1)
        return len(calls) >= 3

    problem = small_problem(0, 2, 10, False, "euclid")
    routes = solve_ga(problem, "minmax", np.random.default_rng(0), 10**9, should_stop=should_stop)
    check_routes(problem, routes)
    assert len(calls) == 3  # asked between chunks of generations, so it stopped early


def test_bad_input_is_refused() -> None:
    problem = small_problem(0, 2, 4, False, "euclid")
    with pytest.raises(ValueError):
        solve_multi_auction(problem, "fastest", np.random.default_rng(0))  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        solve_ga(problem, "fastest", np.random.default_rng(0))  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        solve_multi_auction(
            RoutingProblem(-np.ones((1, 2)), np.zeros((2, 2))), "minsum", np.random.default_rng(0)
        )
