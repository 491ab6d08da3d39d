"""plan_rendezvous: the k closest go; tau from the slowest; staggering by priority."""

from __future__ import annotations

import math

import pytest

from central.assignment.rendezvous import Candidate, plan_rendezvous


def test_the_k_closest_go_and_the_slowest_fixes_tau() -> None:
    candidates = {
        1: Candidate(5.0, 20.0),
        2: Candidate(3.0, 30.0),
        3: Candidate(9.0, 5.0),
        4: Candidate(4.0, 12.0),
    }
    meeting = plan_rendezvous(candidates, 3, margin_s=0.5)
    assert meeting is not None
    assert sorted(meeting.units) == [1, 2, 4]  # by path length, not by time
    assert set(meeting.arrival_s.values()) == {30.5}  # unit 2 is the slowest of them
    assert meeting.tau_s == 30.5


def test_too_few_reachable_is_none() -> None:
    candidates = {1: Candidate(5.0, 10.0), 2: Candidate(math.inf, math.inf)}
    assert plan_rendezvous(candidates, 2) is None
    assert plan_rendezvous(candidates, 1) is not None


def test_stagger_orders_by_priority_and_keeps_every_unit_feasible() -> None:
    candidates = {
        1: Candidate(2.0, 10.0, priority=0),
        2: Candidate(3.0, 4.0, priority=5),
        3: Candidate(4.0, 6.0, priority=1),
    }
    meeting = plan_rendezvous(candidates, 3, stagger_s=2.0, margin_s=0.0)
    assert meeting is not None
    assert meeting.units == (2, 3, 1)  # priority 5, then 1, then 0
    arrivals = [meeting.arrival_s[u] for u in meeting.units]
    assert arrivals == pytest.approx([6.0, 8.0, 10.0])  # unit 1 needs 10 s at rank 2
    for unit in meeting.units:
        assert meeting.arrival_s[unit] >= candidates[unit].min_travel_s


def test_ties_in_priority_go_by_id() -> None:
    candidates = {u: Candidate(1.0, 1.0) for u in (5, 2, 9)}
    meeting = plan_rendezvous(candidates, 3, stagger_s=1.0)
    assert meeting is not None and meeting.units == (2, 5, 9)


@pytest.mark.parametrize(
    ("units", "stagger", "margin"), [(0, 0.0, 0.0), (1, -1.0, 0.0), (1, 0.0, -1.0)]
)
def test_bad_arguments_raise(units: int, stagger: float, margin: float) -> None:
    with pytest.raises(ValueError):
        plan_rendezvous({1: Candidate(1.0, 1.0)}, units, stagger, margin)
