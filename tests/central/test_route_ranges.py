"""Battery range: each unit's max_route_m bounds its route (the way home included for closed
tours). Targets no unit can reach within range are reported unassigned with the reason; every
route returned is within its unit's range. Lengths are recomputed here with math.dist."""

from __future__ import annotations

import math

import numpy as np
import pytest

from central.allocate import NO_ROOM, OUT_OF_RANGE, RouteOptions, allocate, euclidean_matrix

Point = tuple[float, float]


def tour_m(start: Point, stops: list[Point], closed: bool) -> float:
    points = [start, *stops, *([start] if closed else [])]
    return sum(math.dist(a, b) for a, b in zip(points[:-1], points[1:], strict=True))


def instance(seed: int, units: int, targets: int) -> tuple[list[Point], list[Point]]:
    rng = np.random.default_rng(seed)
    units_xy = [tuple(p) for p in rng.uniform(0, 100, (units, 2)).tolist()]
    targets_xy = [tuple(p) for p in rng.uniform(0, 100, (targets, 2)).tolist()]
    return units_xy, targets_xy  # type: ignore[return-value]


def run(units_xy, targets_xy, ranges, closed, mode="routes", objective="minsum"):
    ids = [f"t{i}" for i in range(len(targets_xy))]
    start = {u: [math.dist(p, t) for t in targets_xy] for u, p in enumerate(units_xy)}
    options = RouteOptions(return_costs=start if closed else None, max_route_m=ranges)
    return ids, allocate(mode, objective, ids, targets_xy, start, euclidean_matrix, options)


@pytest.mark.parametrize("closed", [False, True])
@pytest.mark.parametrize("objective", ["minsum", "minmax"])
def test_routes_stay_within_range_and_far_targets_are_reported(closed, objective) -> None:
    for seed in range(6):
        units_xy, targets_xy = instance(seed, 4, 20)
        targets_xy.append((400.0, 400.0))  # beyond every unit's range
        ranges = {u: 120.0 + 40.0 * u for u in range(4)}
        ids, allocation = run(units_xy, targets_xy, ranges, closed, objective=objective)
        xy = dict(zip(ids, targets_xy, strict=True))
        for unit, plan in allocation.plans.items():
            length = tour_m(units_xy[unit], [xy[t] for t in plan], closed)
            assert length <= ranges[unit] + 1e-9, (seed, unit, length)
            assert allocation.route_lengths_m[unit] == pytest.approx(length)
        planned = [t for plan in allocation.plans.values() for t in plan]
        assert len(planned) == len(set(planned))
        assert set(planned) | set(allocation.unassigned) == set(ids)  # none lost silently
        assert not set(planned) & set(allocation.unassigned)
        for target, why in allocation.unassigned.items():
            alone = min(tour_m(u, [xy[target]], closed) for u in units_xy)
            # out of range alone, or dropped because no route had room for it
            assert why.startswith(OUT_OF_RANGE) == (alone > max(ranges.values())), why
            assert why.startswith(OUT_OF_RANGE) or why == NO_ROOM
        assert allocation.unassigned[ids[-1]].startswith(OUT_OF_RANGE)


def test_a_short_range_makes_a_second_unit_fly() -> None:
    """Two units at the same base, two targets on each axis at 5 and 10 m: one closed tour
    over all is 20 + 10 sqrt(2) = 34.1 m; with a 25 m range the only split that fits is one
    tour per axis, 20 m each (any tour with targets on both axes and a 10 m one is > 25 m)."""
    units_xy = [(0.0, 0.0), (0.0, 0.0)]
    targets_xy = [(5.0, 0.0), (10.0, 0.0), (0.0, 5.0), (0.0, 10.0)]
    _, free = run(units_xy, targets_xy, {}, True)
    assert len(free.plans) == 1 and sum(free.route_lengths_m.values()) == pytest.approx(
        20 + 10 * 2**0.5
    )
    _, limited = run(units_xy, targets_xy, {0: 25.0, 1: 25.0}, True)
    assert len(limited.plans) == 2 and not limited.unassigned
    assert sorted(limited.route_lengths_m.values()) == pytest.approx([20.0, 20.0])


@pytest.mark.parametrize("mode", ["closest", "auction"])
def test_one_target_per_unit_respects_range_too(mode: str) -> None:
    units_xy = [(0.0, 0.0), (50.0, 0.0)]
    targets_xy = [(3.0, 4.0)] if mode == "closest" else [(3.0, 4.0), (60.0, 0.0)]
    ids, allocation = run(units_xy, targets_xy, {0: 9.0, 1: 30.0}, True, mode=mode)
    # unit 0's round trip to (3, 4) is 10 m > 9 m; unit 1's is 2 * 47.2 m > 30 m
    assert allocation.unassigned[ids[0]].startswith(OUT_OF_RANGE)
    if mode == "auction":
        assert allocation.plans == {1: (ids[1],)}
