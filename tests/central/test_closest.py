"""closest_unit: the shortest finite path wins; ties go to the lowest id; unreachable never wins."""

from __future__ import annotations

import math

import numpy as np
import pytest

from central.assignment.closest import closest_unit


def test_shortest_wins() -> None:
    assert closest_unit({3: 4.0, 1: 5.5, 2: 4.5}) == 3


def test_ties_go_to_the_lowest_id() -> None:
    assert closest_unit({4: 2.0, 2: 2.0, 7: 2.0}) == 2


@pytest.mark.parametrize("bad", [None, math.inf, math.nan, -1.0])
def test_unreachable_never_wins(bad: float | None) -> None:
    assert closest_unit({1: bad, 2: 9.0}) == 2
    assert closest_unit({1: bad}) is None


def test_empty_is_none() -> None:
    assert closest_unit({}) is None


def test_matches_argmin_on_random_costs() -> None:
    rng = np.random.default_rng(3)
    for _ in range(200):
        costs = rng.integers(0, 20, size=rng.integers(1, 12)).astype(float)
        winner = closest_unit(dict(enumerate(costs.tolist())))
        assert winner == int(np.argmin(costs))  # argmin also takes the first of equal values
