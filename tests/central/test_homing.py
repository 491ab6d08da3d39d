"""Central with `return_to_base` (central/homing.py), in-process: closed tours in the
allocation, the unit's start appended as the last stop of its route, Land once it is home."""

from __future__ import annotations

import math
from typing import Any

import msgspec

from central.config import CentralConfig
from central.homing import Homing, is_home_stop
from central.node import CentralNode
from messages.central import Assignment, BidRequest
from messages.command import FollowRoute, Land
from messages.sim import CameraFrame, Fix
from messages.vehicle import Bid, BidCost, Mode
from tests.central.test_node import KEYS, header, of_type, state

STARTS = {1: (0.0, 0.0), 2: (10.0, 0.0)}


def located(vid: int, xy: tuple[float, float], **kwargs: Any) -> Any:
    return msgspec.structs.replace(state(vid, **kwargs), x_m=xy[0], y_m=xy[1])


def fleet(return_to_base: bool, objective: str = "minsum") -> CentralNode:
    config = CentralConfig(mode="routes", objective=objective, return_to_base=return_to_base)  # type: ignore[arg-type]
    central = CentralNode(config, KEYS)
    for vid, xy in STARTS.items():
        central.on_alive(vid, True)
        central.handle(0.0, located(vid, xy))
    return central


def allocate_round(central: CentralNode, positions: dict[str, tuple[float, float]]) -> list:
    fixes = tuple(
        Fix(object_kind="target", object_id=t, x_m=x, y_m=y) for t, (x, y) in positions.items()
    )
    frame = CameraFrame(header=header(), capture_ns=10**9, fixes=fixes, position_std_m=0.01)
    (request,) = [m for _, m in of_type(central.handle(0.0, frame), BidRequest)]
    out: list[tuple[str, Any]] = []
    for vid, xy in STARTS.items():
        costs = tuple(
            BidCost(target_id=t, reachable=True, path_length_m=math.dist(xy, p))
            for t, p in positions.items()
        )
        bid = Bid(
            header=header(), vehicle_id=vid, round_id=request.round_id, available=True, costs=costs
        )
        out += central.handle(0.1, bid)
    return out


def test_routes_end_at_the_unit_s_start_and_it_lands_there() -> None:
    central = fleet(True)
    positions = {"A": (2.0, 1.0), "B": (3.0, 1.0), "C": (8.0, 1.0)}
    routes = {m.vehicle_id: m for _, m in of_type(allocate_round(central, positions), FollowRoute)}
    assert set(routes) == {1, 2}  # min-sum of closed tours: each side keeps its own targets
    for vid, route in routes.items():
        *targets, home = route.stops
        assert is_home_stop(home.target_id) and (home.x_m, home.y_m) == STARTS[vid]
        assert not any(is_home_stop(s.target_id) for s in targets)
    assert [s.target_id for s in routes[2].stops[:-1]] == ["C"]
    home_2 = routes[2].stops[-1].target_id
    on_target = central.handle(
        0.5, located(2, (8.0, 1.0), mode=Mode.GOING, visited=("C",), acked=99)
    )
    assert not of_type(on_target, Land)  # not home yet
    assert central.targets["C"].status == "reached"
    at_home = central.handle(
        0.9, located(2, STARTS[2], mode=Mode.ARRIVED, visited=("C", home_2), acked=99)
    )
    assert [m.vehicle_id for _, m in of_type(at_home, Land)] == [2]
    again = central.handle(
        1.0, located(2, STARTS[2], mode=Mode.LANDED, visited=("C", home_2), acked=99)
    )
    assert not of_type(again, Land)  # once


def test_reported_lengths_include_the_way_home() -> None:
    """Units at 0 and 10 m, targets at 6 and 7 m on the line: unit 2's closed tour over both
    is 10-7-6-10 or 10-6-7-10, 8 m either way (as an open path it would be 4 m); unit 1's
    would be 14 m."""
    central = fleet(True)
    out = allocate_round(central, {"P": (6.0, 0.0), "Q": (7.0, 0.0)})
    (route,) = [m for _, m in of_type(out, FollowRoute)]
    assert route.vehicle_id == 2 and {s.target_id for s in route.stops[:-1]} == {"P", "Q"}
    (assignment,) = [m for _, m in of_type(out, Assignment)]
    assert assignment.route_lengths_m == {2: 8.0}


def test_without_return_to_base_no_home_stop() -> None:
    central = fleet(False)
    out = allocate_round(central, {"A": (2.0, 1.0), "B": (3.0, 1.0), "C": (8.0, 1.0)})
    for _, route in of_type(out, FollowRoute):
        assert not any(is_home_stop(s.target_id) for s in route.stops)


def test_every_route_gets_a_fresh_home_stop() -> None:
    """Agents skip stops they already visited, so a second route home must name a new stop."""
    homing = Homing(True)
    homing.note_position(3, (1.0, 2.0))
    homing.note_position(3, (5.0, 5.0))  # the first position seen is home
    first, second = homing.home_stop(3, 10), homing.home_stop(3, 11)
    assert first is not None and second is not None
    assert (first.x_m, first.y_m) == (1.0, 2.0) and first.target_id != second.target_id
    assert not homing.reached_home(3, (first.target_id,))  # only the last one sent counts
    assert homing.reached_home(3, (first.target_id, second.target_id))


def test_central_plans_within_each_unit_s_range() -> None:
    """Ranges from the scenario (max_route_m): unit 1 may fly 6 m, unit 2 20 m, closed tours.
    A at (2, 1) is a 4.5 m round trip for unit 1; C at (8, 1), 4.5 m for unit 2; F at
    (30, 0) is a 40 m round trip for unit 2 (60 m for unit 1): beyond every range, so it is
    given to nobody and stays pending."""
    config = CentralConfig(mode="routes", objective="minsum", return_to_base=True)
    central = CentralNode(config, KEYS, ranges_m={1: 6.0, 2: 20.0})
    for vid, xy in STARTS.items():
        central.on_alive(vid, True)
        central.handle(0.0, located(vid, xy))
    out = allocate_round(central, {"A": (2.0, 1.0), "C": (8.0, 1.0), "F": (30.0, 0.0)})
    routes = {
        m.vehicle_id: [s.target_id for s in m.stops[:-1]] for _, m in of_type(out, FollowRoute)
    }
    assert routes == {1: ["A"], 2: ["C"]}
    (assignment,) = [m for _, m in of_type(out, Assignment)]
    assert all(assignment.route_lengths_m[v] <= r for v, r in ((1, 6.0), (2, 20.0)))
    assert central.targets["F"].status == "pending"


def test_a_unit_whose_targets_go_to_another_flies_home() -> None:
    central = fleet(True)
    first = allocate_round(central, {"A": (2.0, 1.0), "C": (8.0, 1.0)})
    assert {m.vehicle_id for _, m in of_type(first, FollowRoute)} == {1, 2}
    central.handle(0.2, located(1, STARTS[1], mode=Mode.GOING, acked=99))
    central.handle(0.2, located(2, STARTS[2], mode=Mode.GOING, acked=99))
    frame = CameraFrame(
        header=header(),
        capture_ns=2 * 10**9,
        fixes=(Fix(object_kind="target", object_id="D", x_m=3.0, y_m=1.0),),
        position_std_m=0.01,
    )
    (request,) = [m for _, m in of_type(central.handle(0.3, frame), BidRequest)]
    assert {t.target_id for t in request.targets} == {"A", "C", "D"}
    reachable = {"A": 2.2, "C": 8.1, "D": 3.2}
    for vid in STARTS:  # unit 2 can no longer reach anything: everything goes to unit 1
        costs = tuple(
            BidCost(target_id=t, reachable=vid == 1, path_length_m=v if vid == 1 else -1.0)
            for t, v in reachable.items()
        )
        out = central.handle(
            0.4,
            Bid(
                header=header(),
                vehicle_id=vid,
                round_id=request.round_id,
                available=True,
                costs=costs,
            ),
        )
    routes = {m.vehicle_id: m.stops for _, m in of_type(out, FollowRoute)}
    (home,) = routes[2]
    assert is_home_stop(home.target_id) and (home.x_m, home.y_m) == STARTS[2]
    assert {s.target_id for s in routes[1][:-1]} == {"A", "C", "D"}
