"""Central's operator desk in-process: targets added and removed, vehicles held, landed,
resumed and released, each request applied once, logged with its sender, refused with a reason.

The vehicles are played by hand: a state message acknowledges a command (last_command_id)
and reports the mode the agent's mission table (agent/mission.py) gives that command.
"""

from __future__ import annotations

from typing import Any

import pytest

from central.config import CentralConfig
from central.node import CentralNode
from messages.central import AddTarget, BidRequest
from messages.command import Drive, GoTo, Hold, Land, Release
from messages.header import Header
from messages.operator import RemoveTarget, VehicleOrder
from tests.central.test_node import KEYS, bid, of_type, sighting, state

Out = list[tuple[str, Any]]
_seq = iter(range(1, 10**6))


def op_header(sender: str = "operator/test/1") -> Header:
    return Header(stamp_ns=0, sender=sender, seq=next(_seq))


def order(action: str, *vehicles: int, header: Header | None = None) -> VehicleOrder:
    return VehicleOrder(header=header or op_header(), action=action, vehicle_ids=vehicles)  # type: ignore[arg-type]


def remove(target: str) -> RemoveTarget:
    return RemoveTarget(header=op_header(), target_id=target)


def central(mode: str = "closest") -> CentralNode:
    node = CentralNode(CentralConfig(bid_deadline_s=2.0, mode=mode), KEYS)  # type: ignore[arg-type]
    for vid in (1, 2, 3):
        node.on_alive(vid, True)
        node.handle(0.0, state(vid))
    return node


def commands(out: Out, kind: type) -> dict[int, Any]:
    """vehicle id -> the command of that kind sent to it."""
    return {m.vehicle_id: m for _, m in of_type(out, kind)}


def assign(node: CentralNode, target: str, lengths: dict[int, float], now: float = 0.0) -> GoTo:
    """A target seen by the camera, bid on by the free vehicles; the GoTo central sends."""
    ((_, request),) = of_type(node.handle(now, sighting(target)), BidRequest)
    out: Out = []
    for vid in sorted(node.round.asked if node.round else ()):
        out += node.handle(now + 0.1, bid(vid, request.round_id, target, lengths.get(vid, 50.0)))
    ((_, goto),) = of_type(out, GoTo)
    acknowledge(node, goto.vehicle_id, "going", goto.command_id, task=target)
    return goto


def acknowledge(node: CentralNode, vid: int, mode: str, command_id: int, task: str = "") -> Out:
    from messages.vehicle import Mode

    return node.handle(0.5, state(vid, Mode(mode), task, acked=command_id))


def log_of(node: CentralNode) -> list[tuple[str, str]]:
    return [(r.request, r.refused) for r in node.status().operator_log]


def test_a_removed_target_frees_its_unit_and_is_never_assigned_again() -> None:
    node = central()
    goto = assign(node, "T1", {1: 5.0, 2: 3.0, 3: 9.0})
    assert goto.vehicle_id == 2
    out = node.handle(1.0, remove("T1"))
    (release,) = commands(out, Release).values()
    assert release.vehicle_id == 2
    acknowledge(node, 2, "idle", release.command_id)
    assert node.free_vehicles() == [1, 2, 3]
    # the camera keeps seeing it and new targets come, each bid on: no round names T1 again
    named: list[str] = []
    for step in range(1, 6):
        now = 2.0 * step
        out = node.handle(now, sighting("T1")) + node.handle(now, sighting(f"N{step}", x=step))
        requests = [m for _, m in of_type(out, BidRequest)]
        named += [t.target_id for r in requests for t in r.targets]
        for vid in sorted(node.round.asked if node.round else ()):
            for r in requests:
                out += node.handle(now + 0.1, bid(vid, r.round_id, f"N{step}", 1.0 + vid))
        for goto in commands(out, GoTo).values():  # the winner arrives: free for the next one
            named.append(goto.target_id)
            visited = tuple(t for t in node.targets if node.targets[t].status == "reached")
            node.handle(
                now + 0.2,
                state(goto.vehicle_id, acked=goto.command_id, visited=(*visited, goto.target_id)),
            )
    assert {f"N{k}" for k in range(1, 6)} <= set(named) and "T1" not in named
    (entry,) = [t for t in node.status().targets if t.target_id == "T1"]
    assert entry.status == "removed" and entry.vehicle_id == 0
    assert log_of(node) == [("remove target T1", "")]


def test_removing_a_target_while_it_is_bid_on_ends_the_round() -> None:
    node = central()
    ((_, request),) = of_type(node.handle(0.0, sighting("T1")), BidRequest)
    node.handle(0.1, remove("T1"))
    assert node.round is None or "T1" not in node.round.target_ids
    out = node.handle(0.2, bid(1, request.round_id, "T1", 1.0)) + node.tick(5.0)
    assert commands(out, GoTo) == {} and node.targets["T1"].status == "removed"


def test_hold_then_resume_goes_on_with_the_same_task() -> None:
    node = central()
    goto = assign(node, "T1", {1: 2.0})
    out = node.handle(1.0, order("hold", 1))
    (hold,) = commands(out, Hold).values()
    acknowledge(node, 1, "holding", hold.command_id, task="T1")
    assert node.status().vehicles[0].operator == "hold"
    # held: out of allocation, even for a target it would win, and it keeps T1
    ((_, request),) = of_type(node.handle(2.0, sighting("T2", x=0.0, y=0.0)), BidRequest)
    assert node.round is not None and 1 not in node.round.asked
    out = node.handle(2.1, bid(1, request.round_id, "T2", 0.1)) + node.tick(5.0)
    assert 1 not in commands(out, GoTo) and node.vehicles[1].plan == ["T1"]
    out = node.handle(6.0, order("resume", 1))
    (resumed,) = commands(out, GoTo).values()
    assert (resumed.vehicle_id, resumed.target_id) == (1, "T1")
    assert (resumed.x_m, resumed.y_m) == (goto.x_m, goto.y_m)
    assert resumed.command_id > hold.command_id  # a new command: the agent takes it
    assert node.status().vehicles[0].operator == ""


def test_a_held_vehicles_target_is_not_given_away_by_the_auction() -> None:
    node = central("auction")
    node.handle(0.0, sighting("T1"))
    request = node.round
    assert request is not None
    out: Out = []
    for vid in (1, 2, 3):
        out += node.handle(0.1, bid(vid, request.round_id, "T1", float(vid)))
    ((_, goto),) = of_type(out, GoTo)
    acknowledge(node, 1, "going", goto.command_id, task="T1")
    node.handle(1.0, order("hold", 1))
    node.handle(1.1, sighting("T2", x=3.0, y=3.0))  # a new target: the fleet is re-auctioned
    assert node.round is not None and "T1" not in node.round.target_ids
    assert node.targets["T1"].vehicle_ids == [1]


def test_land_gives_the_target_to_another_and_release_frees_the_vehicle() -> None:
    node = central()
    assign(node, "T1", {1: 2.0, 2: 4.0, 3: 6.0})
    out = node.handle(1.0, order("land", 1))
    (land,) = commands(out, Land).values()
    acknowledge(node, 1, "landed", land.command_id)
    assert node.targets["T1"].status in ("pending", "bidding")
    round_ = node.round
    assert round_ is not None and round_.asked == {2, 3}
    out = node.handle(1.2, bid(2, round_.round_id, "T1", 4.0))
    out += node.handle(1.3, bid(3, round_.round_id, "T1", 6.0))
    assert commands(out, GoTo)[2].target_id == "T1"
    assert 1 not in node.free_vehicles()
    out = node.handle(2.0, order("release", 1))
    (release,) = commands(out, Release).values()
    acknowledge(node, 1, "idle", release.command_id)
    assert node.free_vehicles() == [1, 3]
    assert any("landed by the operator (operator/test/1)" in w for w in node.warnings)


def test_release_of_a_busy_vehicle_gives_its_target_back_and_frees_it() -> None:
    node = central()
    assign(node, "T1", {1: 2.0, 2: 4.0})
    out = node.handle(1.0, order("release", 1))
    (release,) = commands(out, Release).values()
    acknowledge(node, 1, "idle", release.command_id)
    assert node.targets["T1"].status in ("pending", "bidding") and node.vehicles[1].plan == []
    assert 1 in node.free_vehicles()


def test_all_orders_every_live_vehicle() -> None:
    node = central()
    node.on_alive(3, False)
    out = node.handle(1.0, order("hold"))
    assert sorted(commands(out, Hold)) == [1, 2]


@pytest.mark.parametrize(
    ("message", "reason"),
    [
        (order("hold", 9), "vehicles [9] are not in the fleet"),
        (order("resume", 2), "vehicle 2 is not held"),
        (remove("nope"), "central has no target nope"),
        (
            AddTarget(header=op_header(), target_id="R", x_m=1.0, y_m=1.0, units=4),
            "a rendezvous of 4 units, but 3 vehicles are alive",
        ),
        (
            AddTarget(header=op_header(), target_id="G", x_m=1.0, y_m=1.0, for_vehicles=(7,)),
            "vehicles [7] are not in the fleet",
        ),
    ],
)
def test_a_refused_request_says_why_and_changes_nothing(message: Any, reason: str) -> None:
    node = central()
    before = [(v.vehicle_id, v.mode, v.operator) for v in node.status().vehicles]
    out = node.handle(1.0, message)
    assert not [m for _, m in out if isinstance(m, GoTo | Hold | Land | Release)]
    (record,) = node.status().operator_log
    assert reason in record.refused and record.sender == "operator/test/1"
    assert [(v.vehicle_id, v.mode, v.operator) for v in node.status().vehicles] == before
    assert set(node.targets) == set()


def test_a_request_sent_again_is_applied_once() -> None:
    node = central()
    header = op_header()
    first = node.handle(1.0, order("hold", 1, header=header))
    again = node.handle(1.1, order("hold", 1, header=header))
    assert len(commands(first, Hold)) == 1 and commands(again, Hold) == {}
    assert log_of(node) == [("hold 1", "")]
    add = AddTarget(header=op_header(), target_id="A", x_m=1.0, y_m=1.0)
    node.handle(1.2, add)
    node.handle(1.3, add)  # the CLI resends until the status lists it: no "exists" refusal
    assert log_of(node)[1:] == [("add target A at (1, 1)", "")]
    other = AddTarget(header=op_header(), target_id="A", x_m=2.0, y_m=2.0)
    node.handle(1.4, other)
    assert "exists already" in log_of(node)[-1][1]
    assert (node.targets["A"].x_m, node.targets["A"].y_m) == (1.0, 1.0)


def test_an_operator_targets_height_reaches_the_command() -> None:
    node = central()
    node.handle(0.0, AddTarget(header=op_header(), target_id="Z", x_m=1.0, y_m=1.0, z_m=2.5))
    assert node.round is not None
    out = node.handle(0.1, bid(1, node.round.round_id, "Z", 1.0)) + node.tick(3.0)
    (goto,) = commands(out, GoTo).values()
    assert goto.target_id == "Z" and goto.z_m == 2.5


def test_an_operator_target_may_not_take_a_scenario_targets_id() -> None:
    from messages.scenario import TargetSpec

    node = CentralNode(
        CentralConfig(), KEYS, [TargetSpec(id="Z", x_m=1.0, y_m=1.0, appear_at_s=99)]
    )
    node.on_alive(1, True)
    node.handle(0.0, AddTarget(header=op_header(), target_id="Z", x_m=2.0, y_m=2.0))
    assert "Z" not in node.targets
    assert "id of a target of the scenario" in node.status().operator_log[-1].refused


def test_a_held_vehicle_is_left_out_before_its_state_shows_the_hold() -> None:
    node = central()
    node.handle(1.0, order("hold", 1))  # vehicle 1's last state still says idle
    node.handle(1.1, sighting("T1", x=0.0, y=0.0))
    assert node.round is not None and node.round.asked == {2, 3}
    assert node.free_vehicles() == [2, 3]


def test_drive_gives_the_target_back_and_keeps_the_vehicle_out_until_released() -> None:
    node = central()
    assign(node, "T1", {1: 2.0, 2: 4.0, 3: 6.0})
    out = node.handle(1.0, order("drive", 1, header=op_header("operator/drive/7")))
    (drive,) = commands(out, Drive).values()
    out = acknowledge(node, 1, "driven", drive.command_id)
    assert not commands(out, Release)  # the Drive stands for the revoke: nothing undoes it
    assert node.targets["T1"].status in ("pending", "bidding")
    round_ = node.round
    assert round_ is not None and round_.asked == {2, 3}  # the driven one is not asked
    assert 1 not in node.free_vehicles()
    (entry,) = [v for v in node.status().vehicles if v.vehicle_id == 1]
    assert entry.operator == "drive"
    assert ("drive 1", "") in log_of(node)
    assert node.status().operator_log[-1].sender == "operator/drive/7"  # who sent it
    assert any("driven by the operator (operator/drive/7)" in w for w in node.warnings)
    out = node.handle(2.0, order("release", 1))
    (release,) = commands(out, Release).values()
    acknowledge(node, 1, "idle", release.command_id)
    assert 1 in node.free_vehicles()


@pytest.mark.parametrize(
    ("vehicles", "reason"),
    [((1, 2), "drive names exactly one vehicle"), ((), "drive names exactly one vehicle")],
)
def test_drive_is_for_one_vehicle(vehicles: tuple[int, ...], reason: str) -> None:
    node = central()
    node.handle(1.0, order("drive", *vehicles))
    assert log_of(node)[-1][1] == reason


def test_a_landed_vehicle_is_not_driven() -> None:
    node = central()
    (land,) = commands(node.handle(1.0, order("land", 2)), Land).values()
    acknowledge(node, 2, "landed", land.command_id)
    out = node.handle(1.5, order("drive", 2))
    assert not commands(out, Drive)
    assert "landed: release it first" in log_of(node)[-1][1]
