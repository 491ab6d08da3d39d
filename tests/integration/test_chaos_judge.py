"""The chaos run's oracle on made-up records (no processes): it must see a double assignment,
a double claim, a contact and a lost target when there is one, and none when there is none."""

from __future__ import annotations

from typing import Any

from tests.integration.chaos_judge import Live, judge
from tests.integration.chaos_scenario import chaos_plan


def _assignment(t_s: float, routes: dict[int, list[str]]) -> dict[str, Any]:
    return {
        "header": {"stamp_ns": int(t_s * 1e9)},
        "routes": {str(v): r for v, r in routes.items()},
        "bids": {str(v): {} for v in routes},
    }


def _summary(assignments: list[dict[str, Any]], reached: dict[str, float]) -> dict[str, Any]:
    targets: list[dict[str, Any]] = [
        {"target_id": t, "appeared_s": 1.0, "reached_s": reached.get(t), "arrivals_s": {}}
        for t in ("A", "B")
    ]
    return {
        "assignments": assignments,
        "targets": targets,
        "sim_time_s": 50.0,
        "vehicle_contact_count": 0,
        "collisions": 0,
    }


def _live(events: list[float], contacts_at: float = 1e9) -> Live:
    live = Live()
    for t in events:
        live.snapshots[t] = {
            "sim_time_s": t,
            "vehicle_contacts": int(t >= contacts_at),
            "collisions": 0,
        }
    return live


LOSS = (
    "2026-01-01 WARNING zenswarm.central: t=10.0 s: vehicle 1: critical health; "
    "targets ['A'] reassigned\n"
)


def test_a_handover_after_a_reported_loss_is_no_double_assignment() -> None:
    summary = _summary(
        [_assignment(2.0, {1: ["A"], 2: ["B"]}), _assignment(10.0, {2: ["B", "A"]})],
        {"A": 30.0, "B": 20.0},
    )
    verdict = judge([(5.0, "x"), (15.0, "y")], summary, LOSS, _live([5.0, 15.0]), {}, set())
    assert verdict.ok, verdict
    assert verdict.done == ["A", "B"]


def test_a_target_given_to_a_second_vehicle_without_taking_it_back_is_seen() -> None:
    summary = _summary(
        [_assignment(2.0, {1: ["A"], 2: ["B"]}), _assignment(10.0, {2: ["B", "A"]})],
        {"A": 30.0, "B": 20.0},
    )
    verdict = judge([(5.0, "x"), (15.0, "y")], summary, "", _live([5.0, 15.0]), {}, set())
    assert verdict.windows[0].ok  # before the second assignment: nothing wrong yet
    assert verdict.windows[1].double_assignments == [(10.0, "A", [1, 2])]


def test_a_unit_left_out_of_the_routes_of_a_round_it_bid_in_has_no_plan_any_more() -> None:
    second: dict[str, Any] = _assignment(10.0, {2: ["B", "A"]}) | {"bids": {"1": {}, "2": {}}}
    summary = _summary([_assignment(2.0, {1: ["A"], 2: ["B"]}), second], {"A": 30.0, "B": 20.0})
    verdict = judge([(15.0, "y")], summary, "", _live([15.0]), {}, set())
    assert verdict.ok, verdict


def test_a_target_passed_from_one_unit_to_another_in_one_decision_is_no_double() -> None:
    swap = _assignment(10.0, {1: ["B"], 2: ["A"]})  # 1 gives A to 2 in the same round
    summary = _summary([_assignment(2.0, {1: ["A"], 2: ["B"]}), swap], {"A": 30.0, "B": 20.0})
    verdict = judge([(15.0, "y")], summary, "", _live([15.0]), {}, set())
    assert verdict.ok, verdict


def test_a_plan_central_logged_as_it_told_it_counts_as_taken_back() -> None:
    """A unit that gave A up (no progress) is told its shortened plan outside any round's
    bids: its logged plan takes A out before A goes to the other unit at the same tick."""
    summary = _summary(
        [_assignment(2.0, {1: ["A"], 2: ["B"]}), _assignment(10.0, {2: ["B", "A"]})],
        {"A": 30.0, "B": 20.0},
    )
    told = "2026-01-01 INFO zenswarm.central: t=10.000 s: vehicle 1 plan []\n"
    verdict = judge([(15.0, "y")], summary, told, _live([15.0]), {}, set())
    assert verdict.ok, verdict
    other = told.replace("vehicle 1 plan []", "vehicle 1 plan ['A']")  # told it keeps A
    assert not judge([(15.0, "y")], summary, other, _live([15.0]), {}, set()).ok


def test_a_target_the_sim_saw_reached_is_done_though_nobody_claimed_it() -> None:
    summary = _summary([_assignment(2.0, {1: ["A"], 2: ["B"]})], {"B": 20.0})
    assert judge([], summary, "", _live([]), {}, set()).lost == ["A"]
    verdict = judge([], summary, "", _live([]), {}, set(), truth_reached={"A"})
    assert verdict.lost == [] and verdict.done == ["A", "B"]


def test_double_claims_contacts_and_lost_targets_are_seen() -> None:
    summary = _summary([_assignment(2.0, {1: ["A"]})], {"A": 30.0})
    live = _live([5.0, 40.0], contacts_at=35.0)
    live.claims = {"A": {1: 30.0, 2: 38.0}}
    verdict = judge([(5.0, "x"), (40.0, "y")], summary, "", live, {1: ["B"], 2: ["B"]}, {"A"})
    assert verdict.windows[0].ok
    assert verdict.windows[1].double_claims == ["A"] and verdict.windows[1].vehicle_contacts == 1
    assert verdict.lost == ["B"] and verdict.journal_double == ["B"]
    reported = summary | {}
    failed = judge(
        [], reported, "INFO target B left unassigned: no unit can reach it\n", _live([]), {}, {"A"}
    )
    assert failed.failed == {"B": "no unit can reach it"} and failed.lost == []


def test_the_generator_is_reproducible_and_bounded() -> None:
    plan = chaos_plan(3)
    assert plan == chaos_plan(3) and plan != chaos_plan(4)
    assert len(plan.faults) == 29 and len(plan.kill_central_at_s) == 2  # every 20 s of 600 s
    ending = [
        f
        for f in plan.faults
        if f[1] in ("wheel_blocked", "motor_dead", "encoder_loss", "battery_drain", "agent_killed")
    ]
    assert len(ending) == 3 and len({v for _, _, v in ending}) == 3  # a quarter of 12, once each
    assert all(v not in {e[2] for e in ending if e[0] < t} for t, _, v in plan.faults)
