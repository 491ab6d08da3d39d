"""auction_assign against scipy's linear_sum_assignment: optimal on integer costs, within
targets * epsilon otherwise, +inf never used, infeasibility named, ties to the lowest index."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

from central.assignment import auction
from central.assignment.auction import (
    AuctionDidNotConverge,
    AuctionResult,
    InfeasibleAssignment,
    auction_assign,
)

BLOCKS, PER_BLOCK = 10, 100  # 1,000 random integer instances


def _optimum(costs: np.ndarray) -> float:
    rows, cols = linear_sum_assignment(costs)  # rectangular: every target (column) served
    return float(costs[rows, cols].sum())


def _assert_valid(result: AuctionResult, costs: np.ndarray) -> None:
    units, targets = costs.shape
    assert sorted(result.assignment.values()) == list(range(targets))  # distinct, all served
    assert all(0 <= unit < units for unit in result.assignment)
    assert all(math.isfinite(costs[u, t]) for u, t in result.assignment.items())
    assert result.total_cost == pytest.approx(
        sum(costs[u, t] for u, t in result.assignment.items()), abs=1e-9
    )


def _shapes(rng: np.random.Generator) -> Iterator[tuple[int, int]]:
    """Per block: one 200 x 200, one 200 x 120, 8 medium and 90 small, half of them square."""
    yield 200, 200
    yield 200, 120
    for count, low, high in ((PER_BLOCK - 10, 1, 12), (8, 13, 80)):
        for k in range(count):
            targets = int(rng.integers(low, high + 1))
            yield targets + (0 if k % 2 else int(rng.integers(1, high + 1))), targets


@pytest.mark.parametrize("block", range(BLOCKS))
def test_integer_costs_are_solved_exactly(block: int) -> None:
    rng = np.random.default_rng(1000 + block)
    solved = 0
    for units, targets in _shapes(rng):
        high = int(rng.choice([1, 2, 10, 100, 10_000]))
        costs = rng.integers(0, high + 1, size=(units, targets)).astype(float)
        result = auction_assign(costs)
        _assert_valid(result, costs)
        assert result.total_cost == _optimum(costs)
        assert result.epsilon == 1.0 / (targets + 1)
        solved += 1
    assert solved == PER_BLOCK


def test_integer_costs_up_to_1e12_are_still_exact() -> None:
    rng = np.random.default_rng(7)
    costs = np.round(rng.uniform(0.0, 3000.0, size=(150, 100)) * 1000.0)  # mm
    costs[rng.random(costs.shape) < 0.2] = 1e12  # a "big M" stand-in
    result = auction_assign(costs)
    _assert_valid(result, costs)
    assert result.total_cost == _optimum(costs)


def test_integer_differences_are_exact_too() -> None:
    rng = np.random.default_rng(8)
    for _ in range(50):
        targets = int(rng.integers(1, 30))
        costs = rng.integers(0, 20, size=(targets + int(rng.integers(0, 10)), targets)) + 0.5
        assert auction_assign(costs).total_cost == _optimum(costs)


@pytest.mark.parametrize("epsilon", [None, 5.0, 0.5, 0.05])
def test_real_costs_are_within_targets_times_epsilon(epsilon: float | None) -> None:
    rng = np.random.default_rng(11)
    for _ in range(100):
        targets = int(rng.integers(1, 61))
        costs = rng.uniform(0.0, 100.0, size=(targets + int(rng.integers(0, 30)), targets))
        result = auction_assign(costs, epsilon=epsilon)
        _assert_valid(result, costs)
        eps = 1.0 / (targets + 1) if epsilon is None else epsilon
        assert result.epsilon == eps
        optimum = _optimum(costs)
        assert optimum - 1e-9 <= result.total_cost <= optimum + targets * eps + 1e-9


@pytest.mark.parametrize("scaling", [1.5, 2.0, 4.0, 10.0, 1000.0])
def test_any_scaling_gives_the_optimum(scaling: float) -> None:
    rng = np.random.default_rng(12)
    for _ in range(40):
        targets = int(rng.integers(1, 40))
        costs = rng.integers(0, 500, size=(targets + int(rng.integers(0, 20)), targets))
        assert auction_assign(costs, scaling=scaling).total_cost == _optimum(costs.astype(float))


@st.composite
def _costs_with_unreachable(draw: st.DrawFn) -> np.ndarray:
    """units >= targets, integer costs 0..50, a drawn share of them +inf, and sometimes a
    group of targets that only as many units as targets (or one fewer) can do."""
    targets = draw(st.integers(1, 8))
    units = targets + draw(st.integers(0, 4))
    unreachable = draw(st.sampled_from([0.0, 0.2, 0.4, 0.6]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    costs = rng.integers(0, 51, size=(units, targets)).astype(float)
    costs[rng.random(costs.shape) < unreachable] = np.inf
    if targets >= 2 and draw(st.booleans()):  # a group of targets shares as many units, or one less
        group = rng.choice(targets, size=int(rng.integers(2, targets + 1)), replace=False)
        shared = rng.choice(units, size=len(group) - int(rng.integers(0, 2)), replace=False)
        costs[np.ix_(np.setdiff1d(np.arange(units), shared), group)] = np.inf
    return costs


@settings(max_examples=200, derandomize=True, deadline=None)
@given(_costs_with_unreachable())
def test_unreachable_pairs_optimum_or_infeasible(costs: np.ndarray) -> None:
    targets = costs.shape[1]
    big = 50.0 * targets + 51.0  # any assignment using it costs more than any without
    replaced = np.where(np.isfinite(costs), costs, big)
    rows, cols = linear_sum_assignment(replaced)
    if (replaced[rows, cols] < big).all():
        result = auction_assign(costs)
        _assert_valid(result, costs)
        assert result.total_cost == replaced[rows, cols].sum()
        return
    with pytest.raises(InfeasibleAssignment) as raised:
        auction_assign(costs)
    error = raised.value
    # Hall's condition fails for the named group: it can only be done by fewer units
    can_do = np.isfinite(costs)[:, list(error.targets)].any(axis=1)
    assert error.target in error.targets
    assert set(np.flatnonzero(can_do)) == set(error.units)
    assert len(error.units) < len(error.targets)
    assert f"target {error.target} " in str(error)


def test_one_by_one() -> None:
    assert auction_assign(np.array([[5.0]])) == AuctionResult({0: 0}, 5.0, 1, 0.5)


@pytest.mark.parametrize("units", [0, 3])
def test_zero_targets_is_an_empty_assignment(units: int) -> None:
    result = auction_assign(np.zeros((units, 0)))
    assert result.assignment == {} and result.total_cost == 0.0 and result.rounds == 0


def test_ties_go_to_the_lowest_index() -> None:
    assert auction_assign(np.ones((2, 2))).assignment == {0: 0, 1: 1}
    costs = np.array([[1.0, 2.0], [1.0, 2.0], [2.0, 1.0], [2.0, 1.0]])
    assert auction_assign(costs).assignment == {0: 0, 2: 1}


def test_all_equal_costs() -> None:
    assert auction_assign(np.zeros((4, 4))).assignment == {0: 0, 1: 1, 2: 2, 3: 3}
    result = auction_assign(np.full((5, 3), 7.0))
    assert result.assignment == {0: 0, 1: 1, 2: 2} and result.total_cost == 21.0


def test_more_units_than_targets_leaves_the_expensive_ones_out() -> None:
    costs = np.array([[9.0, 9.0], [1.0, 2.0], [9.0, 8.0], [2.0, 1.0]])
    assert auction_assign(costs).assignment == {1: 0, 3: 1}


def test_a_unit_left_out_after_an_earlier_phase_comes_back() -> None:
    # Phase 1 (epsilon 4 in scaled units) gives unit 1 and prices it at 12; phase 2 prefers
    # unit 0. Only the reverse iterations bring unit 1 down to the floor and back in.
    result = auction_assign(np.array([[7.0], [3.0]]))
    assert result.assignment == {1: 0} and result.total_cost == 3.0


def test_the_only_unit_for_a_target_is_kept_for_it() -> None:
    costs = np.array([[1.0, 1.0], [math.inf, 9.0], [math.inf, 9.0]])
    result = auction_assign(costs)
    assert result.assignment[0] == 0 and result.total_cost == 10.0


def test_a_target_no_unit_can_do_is_named() -> None:
    costs = np.array([[1.0, math.inf, 2.0], [3.0, math.inf, 1.0], [1.0, math.inf, 1.0]])
    with pytest.raises(InfeasibleAssignment, match="target 1 cannot be served") as raised:
        auction_assign(costs)
    assert raised.value.target == 1 and raised.value.units == ()


def test_targets_competing_for_too_few_units_are_named() -> None:
    inf = math.inf
    costs = np.array([[inf, 1.0, inf], [1.0, 1.0, 1.0], [inf, 1.0, inf]])
    with pytest.raises(InfeasibleAssignment, match=r"target 0 .* units \[1\]") as raised:
        auction_assign(costs)
    assert isinstance(raised.value, ValueError)
    assert raised.value.targets == (0, 2) and raised.value.units == (1,)


def test_the_bid_bound_is_enforced(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(auction, "_bid_limit", lambda *_: 1)
    with pytest.raises(AuctionDidNotConverge):
        auction_assign(np.array([[1.0, 2.0], [2.0, 1.0]]))


def test_the_same_costs_give_the_same_result() -> None:
    costs = np.random.default_rng(5).integers(0, 3, size=(30, 20)).astype(float)
    assert auction_assign(costs) == auction_assign(costs.copy())


@pytest.mark.parametrize(
    "costs, kwargs",
    [
        (np.zeros((2, 3)), {}),  # more targets than units
        (np.zeros(3), {}),
        (np.array([[1.0, math.nan], [0.0, 1.0]]), {}),
        (np.array([[-math.inf]]), {}),
        (np.zeros((2, 2)), {"epsilon": 0.0}),
        (np.zeros((2, 2)), {"epsilon": math.nan}),
        (np.zeros((2, 2)), {"scaling": 1.0}),
    ],
)
def test_bad_input_raises(costs: np.ndarray, kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        auction_assign(costs, **kwargs)
