"""CentralNode in-process: targets from the camera, bidding rounds, assignment, reassignment."""

from __future__ import annotations

from typing import Any

import pytest

from central.config import CentralConfig
from central.node import CentralNode
from messages.central import Assignment, BidRequest
from messages.command import GoTo
from messages.header import Header
from messages.keys import Keys
from messages.sim import CameraFrame, Fix
from messages.vehicle import Bid, BidCost, Mode, VehicleState

KEYS = Keys("t")


def header(stamp_ns: int = 0, sender: str = "x/0") -> Header:
    return Header(stamp_ns=stamp_ns, sender=sender, seq=0)


def state(
    vid: int,
    mode: Mode = Mode.IDLE,
    task: str = "",
    stamp_ns: int = 0,
    visited: tuple[str, ...] = (),
    acked: int = -1,
) -> VehicleState:
    return VehicleState(
        header=header(stamp_ns, f"agent/{vid}"),
        vehicle_id=vid,
        x_m=0.0,
        y_m=0.0,
        yaw_rad=0.0,
        speed_mps=0.0,
        turn_rate_radps=0.0,
        position_std_m=0.01,
        carrot_x_m=0.0,
        carrot_y_m=0.0,
        mode=mode,
        task_id=task,
        visited_ids=visited,
        last_command_id=acked,
    )


def sighting(target: str, x: float = 1.0, y: float = 2.0, t_ns: int = 10**9) -> CameraFrame:
    fix = Fix(object_kind="target", object_id=target, x_m=x, y_m=y)
    return CameraFrame(header=header(t_ns), capture_ns=t_ns, fixes=(fix,), position_std_m=0.01)


def bid(vid: int, round_id: int, target: str, length: float | None) -> Bid:
    cost = BidCost(target_id=target, reachable=length is not None, path_length_m=length or -1.0)
    return Bid(header=header(), vehicle_id=vid, round_id=round_id, available=True, costs=(cost,))


def of_type(out: list[tuple[str, Any]], kind: type) -> list[tuple[str, Any]]:
    return [(k, m) for k, m in out if isinstance(m, kind)]


@pytest.fixture
def node() -> CentralNode:
    central = CentralNode(
        CentralConfig(bid_deadline_s=2.0, command_retry_s=1.0, mode="closest"), KEYS
    )
    for vid in (1, 2, 3):
        central.on_alive(vid, True)
        central.handle(0.0, state(vid))
    return central


def open_round(node: CentralNode, target: str = "T1", now: float = 0.0) -> BidRequest:
    requests = of_type(node.handle(now, sighting(target)), BidRequest)
    assert len(requests) == 1
    key, request = requests[0]
    assert key == KEYS.bid_request and request.targets[0].target_id == target
    return request


def test_closest_bidder_gets_the_goto(node: CentralNode) -> None:
    request = open_round(node)
    assert node.handle(0.1, bid(1, request.round_id, "T1", 5.0)) == []  # waits for all
    node.handle(0.2, bid(2, request.round_id, "T1", 3.0))
    out = node.handle(0.3, bid(3, request.round_id, "T1", None))
    ((key, goto),) = of_type(out, GoTo)
    assert key == KEYS.command(2) and goto.target_id == "T1" and (goto.x_m, goto.y_m) == (1, 2)
    ((_, assignment),) = of_type(out, Assignment)
    assert assignment.vehicle_id == 2 and set(assignment.bids) == {1, 2, 3}
    assert node.free_vehicles() == [1, 3]


def test_deadline_closes_a_round_with_the_bids_that_came(node: CentralNode) -> None:
    request = open_round(node)
    node.handle(0.1, bid(3, request.round_id, "T1", 7.0))
    assert of_type(node.tick(1.9), GoTo) == []
    ((key, _),) = of_type(node.tick(2.1), GoTo)
    assert key == KEYS.command(3)


def test_bids_of_another_round_are_ignored(node: CentralNode) -> None:
    request = open_round(node)
    node.handle(0.1, bid(1, request.round_id + 1, "T1", 1.0))
    node.handle(0.1, bid(2, request.round_id, "T1", 4.0))
    ((key, _),) = of_type(node.tick(2.5), GoTo)
    assert key == KEYS.command(2)


def test_busy_vehicle_is_not_asked_and_becomes_free_on_arrival(node: CentralNode) -> None:
    first = open_round(node, "T1")
    for vid, length in ((1, 1.0), (2, 2.0), (3, 3.0)):
        node.handle(0.1, bid(vid, first.round_id, "T1", length))
    second = open_round(node, "T2", now=0.2)
    assert node.round is not None and node.round.asked == {2, 3}
    node.handle(0.3, state(1, Mode.GOING, "T1"))
    node.handle(0.4, state(1, Mode.ARRIVED, "T1", stamp_ns=5 * 10**9, visited=("T1",)))
    assert node.targets["T1"].status == "reached" and node.targets["T1"].reached_ns == 5 * 10**9
    assert 1 in node.free_vehicles()
    assert second.round_id == first.round_id + 1


def test_no_reachable_bid_leaves_the_target_pending_then_retries(node: CentralNode) -> None:
    request = open_round(node)
    for vid in (1, 2, 3):
        node.handle(0.1, bid(vid, request.round_id, "T1", None))
    assert node.targets["T1"].status == "pending"
    assert of_type(node.tick(1.0), BidRequest) == []  # not before the retry time
    assert len(of_type(node.tick(2.2), BidRequest)) == 1


def test_goto_is_resent_until_acknowledged(node: CentralNode) -> None:
    request = open_round(node)
    for vid, length in ((1, 1.0), (2, 2.0), (3, 3.0)):
        node.handle(0.1, bid(vid, request.round_id, "T1", length))
    assert of_type(node.tick(0.5), GoTo) == []
    ((_, again),) = of_type(node.tick(1.2), GoTo)
    assert again.target_id == "T1"
    node.handle(1.3, state(1, Mode.GOING, "T1", acked=again.command_id - 1))  # an older one
    assert len(of_type(node.tick(2.3), GoTo)) == 1
    node.handle(2.4, state(1, Mode.GOING, "T1", acked=again.command_id))
    assert of_type(node.tick(5.0), GoTo) == []


def test_a_vanished_vehicle_s_target_goes_to_another(node: CentralNode) -> None:
    request = open_round(node)
    for vid, length in ((1, 1.0), (2, 2.0), (3, 3.0)):
        node.handle(0.1, bid(vid, request.round_id, "T1", length))
    node.on_alive(1, False)
    retry = of_type(node.tick(0.2), BidRequest)
    assert len(retry) == 1 and node.round is not None and node.round.asked == {2, 3}
    node.handle(0.3, bid(2, retry[0][1].round_id, "T1", 2.0))
    ((key, _),) = of_type(node.handle(0.3, bid(3, retry[0][1].round_id, "T1", 3.0)), GoTo)
    assert key == KEYS.command(2)


def test_status_lists_vehicles_and_targets(node: CentralNode) -> None:
    open_round(node)
    status = node.status()
    assert [v.vehicle_id for v in status.vehicles] == [1, 2, 3]
    assert [(t.target_id, t.status) for t in status.targets] == [("T1", "bidding")]


def test_a_rendezvous_sends_k_units_with_one_arrival_time() -> None:
    from messages.scenario import TargetSpec

    spec = TargetSpec(id="R", x_m=1.0, y_m=2.0, units=2)
    central = CentralNode(
        CentralConfig(rendezvous_margin_s=1.0, state_timeout_s=60.0), KEYS, (spec,)
    )
    for vid in (1, 2, 3):
        central.on_alive(vid, True)
        central.handle(0.0, state(vid))
    requests = of_type(central.handle(0.0, sighting("R", t_ns=4 * 10**9)), BidRequest)
    round_id = requests[0][1].round_id
    out: list[tuple[str, Any]] = []
    for vid, length, travel in ((1, 5.0, 12.0), (2, 3.0, 9.0), (3, 9.0, 30.0)):
        cost = BidCost(target_id="R", reachable=True, path_length_m=length, min_travel_s=travel)
        out += central.handle(
            0.1,
            Bid(header=header(), vehicle_id=vid, round_id=round_id, available=True, costs=(cost,)),
        )
    gotos = {m.vehicle_id: m for _, m in of_type(out, GoTo)}
    assert set(gotos) == {1, 2}
    arrive = 4 * 10**9 + int(13.0 * 1e9)  # seen at 4 s, slowest chosen needs 12 s, margin 1 s
    assert {g.arrive_at_ns for g in gotos.values()} == {arrive}
    central.handle(1.0, state(1, Mode.ARRIVED, "R", stamp_ns=arrive, visited=("R",)))
    assert central.targets["R"].status == "assigned"  # one of two is there
    central.handle(1.0, state(2, Mode.ARRIVED, "R", stamp_ns=arrive + 10**8, visited=("R",)))
    assert central.targets["R"].status == "reached"
    assert central.targets["R"].reached_ns == arrive + 10**8


def _multi_bid(vid: int, round_id: int, lengths: dict[str, float]) -> Bid:
    costs = tuple(BidCost(target_id=t, reachable=True, path_length_m=v) for t, v in lengths.items())
    return Bid(header=header(), vehicle_id=vid, round_id=round_id, available=True, costs=costs)


def _fleet(mode: str, objective: str = "minsum", units: int = 2) -> CentralNode:
    central = CentralNode(CentralConfig(mode=mode, objective=objective), KEYS)  # type: ignore[arg-type]
    for vid in range(1, units + 1):
        central.on_alive(vid, True)
        central.handle(0.0, state(vid))
    return central


def test_auction_mode_reallocates_every_known_target_when_one_appears() -> None:
    central = _fleet("auction")
    (request,) = [m for _, m in of_type(central.handle(0.0, sighting("A")), BidRequest)]
    central.handle(0.1, _multi_bid(1, request.round_id, {"A": 1.0}))
    out = central.handle(0.1, _multi_bid(2, request.round_id, {"A": 2.0}))
    assert [m.vehicle_id for _, m in of_type(out, GoTo)] == [1]
    central.handle(0.2, state(1, Mode.GOING, "A", acked=1))
    # B appears: unit 1 is far better at B, unit 2 only a little worse at A: they swap
    (request,) = [m for _, m in of_type(central.handle(0.3, sighting("B")), BidRequest)]
    assert {t.target_id for t in request.targets} == {"A", "B"}
    central.handle(0.4, _multi_bid(1, request.round_id, {"A": 1.0, "B": 1.0}))
    out = central.handle(0.4, _multi_bid(2, request.round_id, {"A": 1.5, "B": 9.0}))
    gotos = {m.vehicle_id: m.target_id for _, m in of_type(out, GoTo)}
    assert gotos == {1: "B", 2: "A"}


def test_a_unit_that_bids_late_keeps_its_target_and_the_round_shares_the_rest() -> None:
    """An overloaded agent answers after the deadline: it is alive and on its way, so the
    round must not hand its target to the units that did answer (in the 64-agent real-time
    city every round did, and the fleet was reshuffled until no one reached anything)."""
    central = _fleet("auction", units=3)
    (request,) = [m for _, m in of_type(central.handle(0.0, sighting("A")), BidRequest)]
    for vid, length in ((1, 1.0), (2, 5.0), (3, 6.0)):
        out = central.handle(0.1, _multi_bid(vid, request.round_id, {"A": length}))
    assert {m.vehicle_id: m.target_id for _, m in of_type(out, GoTo)} == {1: "A"}
    central.handle(0.2, state(1, Mode.GOING, "A", acked=1))
    (request,) = [m for _, m in of_type(central.handle(0.3, sighting("B", 9.0, 9.0)), BidRequest)]
    assert {t.target_id for t in request.targets} == {"A", "B"}
    # 2 and 3 answer; unit 1 (cheapest for A by far) does not, and the deadline passes
    central.handle(0.4, _multi_bid(2, request.round_id, {"A": 1.5, "B": 4.0}))
    central.handle(0.4, _multi_bid(3, request.round_id, {"A": 2.0, "B": 3.0}))
    out = central.tick(0.3 + 2.0 + 0.1)
    commanded = {m.vehicle_id: m for _, m in out if hasattr(m, "vehicle_id")}
    assert 1 not in commanded, "the late unit was sent something: its target was taken"
    gotos = {m.vehicle_id: m.target_id for _, m in of_type(out, GoTo)}
    assert gotos == {3: "B"}  # B to the cheaper of the two that answered; A stays with 1
    assert central.vehicles[1].plan == ["A"] and central.targets["A"].vehicle_ids == [1]


def test_routes_mode_gives_many_targets_per_unit_and_minmax_balances() -> None:
    import numpy as np

    from messages.command import FollowRoute

    positions = {"A": (1.0, 0.0), "B": (2.0, 0.0), "C": (3.0, 0.0), "D": (4.0, 0.0)}
    central = _fleet("routes", "minmax")
    fixes = tuple(
        Fix(object_kind="target", object_id=t, x_m=x, y_m=y) for t, (x, y) in positions.items()
    )
    frame = CameraFrame(header=header(), capture_ns=10**9, fixes=fixes, position_std_m=0.01)
    (request,) = [m for _, m in of_type(central.handle(0.0, frame), BidRequest)]
    assert {t.target_id for t in request.targets} == set(positions)
    starts = {1: np.array([0.0, 0.0]), 2: np.array([5.0, 0.0])}  # both ends of the line
    out: list[tuple[str, Any]] = []
    for vid, xy in starts.items():
        out += central.handle(
            0.1,
            _multi_bid(
                vid,
                request.round_id,
                {t: float(np.hypot(*(np.array(p) - xy))) for t, p in positions.items()},
            ),
        )
    routes = {m.vehicle_id: [s.target_id for s in m.stops] for _, m in of_type(out, FollowRoute)}
    assert routes == {1: ["A", "B"], 2: ["D", "C"]}
    central.handle(0.3, state(1, Mode.GOING, "B", visited=("A",), acked=99))
    assert central.targets["A"].status == "reached" and central.vehicles[1].plan == ["B"]


def _health(vid: int, level: str, *codes: str) -> Any:
    from messages.vehicle import Health, HealthLevel

    return Health(
        header=header(), vehicle_id=vid, level=HealthLevel(level), fault_codes=codes, detail="test"
    )


def test_a_critical_vehicle_is_landed_and_its_target_goes_to_another(node: CentralNode) -> None:
    from messages.command import Land

    request = open_round(node)
    for vid, length in ((1, 1.0), (2, 2.0), (3, 3.0)):
        node.handle(0.1, bid(vid, request.round_id, "T1", length))
    assert node.vehicles[1].plan == ["T1"]
    out = node.handle(0.2, _health(1, "critical", "wheel_blocked"))
    ((key, _),) = of_type(out, Land)
    assert key == KEYS.command(1)
    retry = [m for _, m in of_type(out, BidRequest)]
    assert retry and node.round is not None and node.round.asked == {2, 3}
    assert any("vehicle 1 is critical (wheel_blocked)" in w for w in node.status().warnings)
    node.handle(0.3, bid(2, retry[0].round_id, "T1", 2.0))
    ((key, _),) = of_type(node.handle(0.3, bid(3, retry[0].round_id, "T1", 3.0)), GoTo)
    assert key == KEYS.command(2)
    assert node.status().vehicles[0].health.value == "critical"


def test_a_degraded_vehicle_is_used_only_when_no_healthy_one_can(node: CentralNode) -> None:
    node.handle(0.0, _health(1, "degraded", "camera_stale"))
    request = open_round(node)
    node.handle(0.1, bid(1, request.round_id, "T1", 1.0))  # closest, but degraded
    node.handle(0.1, bid(2, request.round_id, "T1", 5.0))
    ((key, _),) = of_type(node.handle(0.1, bid(3, request.round_id, "T1", None)), GoTo)
    assert key == KEYS.command(2)
    request = open_round(node, "T2", now=0.2)
    node.handle(0.3, bid(1, request.round_id, "T2", 1.0))
    ((key, _),) = of_type(node.handle(0.3, bid(3, request.round_id, "T2", None)), GoTo)
    assert key == KEYS.command(1)  # only the degraded one can reach T2


def test_a_silent_vehicle_loses_its_target(node: CentralNode) -> None:
    request = open_round(node)
    for vid, length in ((1, 1.0), (2, 2.0), (3, 3.0)):
        node.handle(0.1, bid(vid, request.round_id, "T1", length))
    for now in (1.0, 3.0, 5.5):  # 2 and 3 keep talking, 1 is silent from 0 s (sim time)
        # the clock is the sim's (the camera's capture time): vehicles' stamps never move it
        node.handle(
            0.2,
            CameraFrame(header=header(), capture_ns=int(now * 1e9), fixes=(), position_std_m=0.01),
        )
        node.handle(0.2, state(2, stamp_ns=int(now * 1e9)))
        node.handle(0.2, state(3, stamp_ns=int(now * 1e9)))
    assert node.vehicles[1].silent and node.targets["T1"].status in ("pending", "bidding")
    assert node.round is not None and 1 not in node.round.asked


def rendezvous_bid(vid: int, round_id: int, target: str, length: float) -> Bid:
    cost = BidCost(target_id=target, reachable=True, path_length_m=length, min_travel_s=length)
    return Bid(header=header(), vehicle_id=vid, round_id=round_id, available=True, costs=(cost,))


def test_a_target_for_named_vehicles_is_asked_of_them_only_whatever_the_mode() -> None:
    from messages.central import AddTarget

    central = CentralNode(CentralConfig(mode="auction"), KEYS)
    for vid in (1, 2, 3):
        central.on_alive(vid, True)
        central.handle(0.0, state(vid))
    add = AddTarget(header=header(), target_id="G", x_m=4.0, y_m=1.0, for_vehicles=(3,))
    ((_, request),) = of_type(central.handle(0.0, add), BidRequest)
    assert central.round is not None and central.round.asked == {3}
    out = central.handle(0.1, bid(3, request.round_id, "G", 9.0))  # far, but it is for 3
    ((key, goto),) = of_type(out, GoTo)
    assert key == KEYS.command(3) and (goto.x_m, goto.y_m) == (4.0, 1.0)
    assert central.free_vehicles() == [1, 2]


def test_a_rendezvous_sends_each_unit_to_its_own_slot() -> None:
    import itertools
    import math

    from central.assignment.slots import slot_spacing_m

    spacing = slot_spacing_m(0.09)
    central = CentralNode(CentralConfig(mode="closest"), KEYS, slot_spacing_m=spacing)
    for vid in (1, 2, 3):
        central.on_alive(vid, True)
        central.handle(0.0, state(vid))
    from messages.central import AddTarget

    add = AddTarget(header=header(), target_id="R", x_m=5.0, y_m=5.0, for_vehicles=(1, 2, 3))
    ((_, request),) = of_type(central.handle(0.0, add), BidRequest)
    assert central.round is not None and central.round.rendezvous
    out: list[tuple[str, Any]] = []
    for vid in (1, 2, 3):
        out += central.handle(0.1, rendezvous_bid(vid, request.round_id, "R", 6.0 + vid))
    gotos = [m for _, m in of_type(out, GoTo)]
    assert sorted(g.vehicle_id for g in gotos) == [1, 2, 3]
    points = [(g.x_m, g.y_m) for g in gotos]
    assert min(math.dist(a, b) for a, b in itertools.combinations(points, 2)) >= spacing - 1e-9
    assert len({g.arrive_at_ns for g in gotos}) == 1  # together, at one time
    ((_, assignment),) = of_type(out, Assignment)
    assert {v: (g.x_m, g.y_m) for v, g in ((g.vehicle_id, g) for g in gotos)} == dict(
        assignment.slots_xy
    )
