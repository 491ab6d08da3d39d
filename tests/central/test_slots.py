"""Rendezvous slots (issue 8, item 2): k units meet on k distinct points around a target."""

from __future__ import annotations

import itertools
import math

import pytest

from central.assignment.slots import assign_slots, meeting_slots, ring_radius_m, slot_spacing_m


@pytest.mark.parametrize("units", [2, 3, 4, 5, 8, 12])
def test_slots_are_pairwise_at_least_the_spacing_apart(units: int) -> None:
    spacing = slot_spacing_m(0.09)
    slots = meeting_slots((5.0, 5.0), units, spacing)
    assert slots is not None and len(slots) == units
    closest = min(math.dist(a, b) for a, b in itertools.combinations(slots, 2))
    # a regular polygon with side `spacing`: adjacent corners are exactly that far apart
    assert closest == pytest.approx(spacing, rel=1e-9)
    for x, y in slots:  # all on the circumcircle
        assert math.hypot(x - 5.0, y - 5.0) == pytest.approx(ring_radius_m(units, spacing))


def test_one_unit_meets_on_the_target() -> None:
    assert meeting_slots((1.0, 2.0), 1, 0.33) == [(1.0, 2.0)]


def test_slots_avoid_occupied_points_by_turning_or_widening_the_ring() -> None:
    wall_x = 5.1  # everything right of x = 5.1 is occupied
    slots = meeting_slots((5.0, 5.0), 3, 0.33, lambda x, y: x < wall_x)
    assert slots is not None and all(x < wall_x for x, _ in slots)
    assert min(math.dist(a, b) for a, b in itertools.combinations(slots, 2)) >= 0.33 - 1e-9
    assert meeting_slots((5.0, 5.0), 3, 0.33, lambda x, y: False) is None


@pytest.mark.parametrize("seed", range(10))
def test_units_get_the_matching_of_least_total_distance(seed: int) -> None:
    import numpy as np

    rng = np.random.default_rng(seed)
    units = {int(u): tuple(rng.uniform(0, 10, 2)) for u in rng.choice(50, 5, replace=False) + 1}
    slots = meeting_slots((5.0, 5.0), 5, 0.33)
    assert slots is not None
    chosen = assign_slots(units, slots)
    assert sorted(chosen.values()) == sorted(slots)
    total = sum(math.dist(units[u], chosen[u]) for u in units)
    ids = sorted(units)
    best = min(  # the oracle: every permutation
        sum(math.dist(units[u], slots[p]) for u, p in zip(ids, perm, strict=True))
        for perm in itertools.permutations(range(5))
    )
    assert total == pytest.approx(best)
