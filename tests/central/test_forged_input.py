"""Well-formed but wrong input to central: camera targets at NaN, off the map or unknown,
far stamps, a vehicle that is not in the fleet, replays and wrong senders. None may raise,
each is counted as rejected with its reason, central's clock does not move, no vehicle looks
silent, and the assignment is unchanged."""

from __future__ import annotations

import math
from typing import Any

import msgspec
import pytest

from central.config import CentralConfig
from central.inbound import CentralInbound
from central.node import CentralNode
from messages.command import GoTo
from messages.header import Header
from messages.scenario import MapSpec
from messages.sim import CameraFrame, Fix
from messages.vehicle import VehicleState
from tests.central.test_node import KEYS, bid, of_type, state
from tests.wire import Wire

WORLD = MapSpec(width_m=10.0, height_m=8.0)
HOUR_NS = 3600 * 10**9


class Central:
    """CentralNode behind its inbound checks and the wire, as central/process.py runs it."""

    def __init__(self) -> None:
        config = CentralConfig(bid_deadline_s=2.0, command_retry_s=1.0, mode="closest")
        self.node = CentralNode(config, KEYS)
        self.wire = Wire()
        self.inbound = CentralInbound(WORLD, (1, 2, 3), ("T1", "T2"), self.wire.rejections)
        self.seq = 0

    def feed(self, now_s: float, key: str, message: Any, wire: bool = True) -> list:
        decoded = self.wire.deliver(key, message) if wire else message
        clock_ns = self.inbound.clock.clock_ns  # the camera clock, as central/process.py passes
        if decoded is None or not self.inbound.admit(now_s, key, decoded, clock_ns):
            return []
        return self.node.handle(now_s, decoded)

    def frame(self, t_s: float, *fixes: Fix) -> CameraFrame:
        self.seq += 1
        stamp = int(t_s * 1e9)
        header = Header(stamp_ns=stamp, sender="sim/0", seq=self.seq)
        return CameraFrame(header=header, capture_ns=stamp, fixes=fixes, position_std_m=0.01)


def target(name: str, x: float = 1.0, y: float = 2.0) -> Fix:
    return Fix(object_kind="target", object_id=name, x_m=x, y_m=y)


def stamped(message: VehicleState, seq: int, stamp_ns: int, sender: str = "") -> VehicleState:
    header = Header(stamp_ns=stamp_ns, sender=sender or message.header.sender, seq=seq)
    return msgspec.structs.replace(message, header=header)


@pytest.fixture
def central() -> Central:
    """Three vehicles, T1 assigned to vehicle 1 (the closest bidder) at t = 1 s."""
    running = Central()
    for vid in (1, 2, 3):
        running.node.on_alive(vid, True)
        running.feed(0.0, KEYS.state(vid), stamped(state(vid), 0, 0))
    running.feed(0.0, KEYS.camera, running.frame(1.0, target("T1")))
    request = running.node.round
    assert request is not None
    out: list = []
    for vid, length in ((1, 1.0), (2, 2.0), (3, 3.0)):
        out += running.feed(
            0.1,
            KEYS.bid(vid),
            msgspec.structs.replace(
                bid(vid, request.round_id, "T1", length),
                header=Header(stamp_ns=10**9, sender=f"agent/{vid}", seq=1),
            ),
        )
    ((_, command),) = of_type(out, GoTo)
    assert command.vehicle_id == 1 and running.node.targets["T1"].status == "assigned"
    return running


def unchanged(central: Central) -> None:
    t1 = central.node.targets["T1"]
    assert (t1.status, t1.vehicle_ids) == ("assigned", [1])
    assert central.node.vehicles[1].plan == ["T1"]
    assert set(central.node.targets) == {"T1"}


@pytest.mark.parametrize(("x", "reason"), [(math.nan, "invalid"), (1e5, "off_map")])
def test_a_camera_target_at_nan_or_off_the_map_is_refused(
    central: Central, x: float, reason: str
) -> None:
    out = central.feed(0.2, KEYS.camera, central.frame(1.1, target("T2", x=x)))
    assert out == [] and central.wire.rejected(KEYS.camera, reason) == 1
    unchanged(central)
    assert central.node.round is None  # no bidding round over it


def test_a_camera_target_the_scenario_does_not_have_is_refused(central: Central) -> None:
    central.feed(0.2, KEYS.camera, central.frame(1.1, target("FAKE", 3.0, 3.0)))
    assert central.wire.rejected(KEYS.camera, "unknown") == 1
    unchanged(central)


def test_a_camera_frame_an_hour_ahead_does_not_move_the_clock(central: Central) -> None:
    central.feed(0.2, KEYS.camera, central.frame(3601.0))
    assert central.wire.rejected(KEYS.camera, "stamp") == 1
    assert central.node.sim_ns == 10**9
    central.feed(0.3, KEYS.camera, central.frame(1.1))  # the sim's next frame is believed
    assert central.node.sim_ns == int(1.1e9)


@pytest.mark.parametrize(("stamp_ns", "reason"), [(2**62, "invalid"), (10**16, "unknown")])
def test_a_state_from_vehicle_99_far_ahead_moves_nothing(
    central: Central, stamp_ns: int, reason: str
) -> None:
    forged = stamped(state(99), 5, stamp_ns, "agent/99")
    out = central.feed(0.2, KEYS.state(99), forged)
    assert out == [] and central.wire.rejected(KEYS.state(99), reason) == 1
    assert central.node.sim_ns == 10**9 and 99 not in central.node.vehicles
    for t_s in (2.0, 3.0, 4.0):  # the fleet goes on talking: nobody looks silent
        central.feed(t_s, KEYS.camera, central.frame(t_s))
        for vid in (1, 2, 3):
            central.feed(t_s, KEYS.state(vid), stamped(state(vid), int(t_s), int(t_s * 1e9)))
    assert not any(v.silent for v in central.node.vehicles.values())
    unchanged(central)


def test_a_fleet_vehicle_s_state_an_hour_ahead_is_refused(central: Central) -> None:
    forged = stamped(state(2), 9, 10**9 + HOUR_NS)
    central.feed(0.2, KEYS.state(2), forged)
    assert central.wire.rejected(KEYS.state(2), "stamp") == 1
    assert central.node.vehicles[2].last_state_ns == 0 and central.node.sim_ns == 10**9


def test_at_sim_time_zero_a_state_an_hour_ahead_is_refused() -> None:
    """The first camera frame is captured at 0: that is a clock, not the lack of one (in a
    fast start, forged arrival claims stamped an hour ahead came at sim time 0 and were not
    judged). Before any frame there is no clock to judge by, and a state is let in."""
    running = Central()
    for vid in (1, 2):
        running.node.on_alive(vid, True)
    early = stamped(state(1), 0, HOUR_NS)
    assert running.feed(0.0, KEYS.state(1), early) is not None  # no clock yet: let in
    assert running.wire.rejected(KEYS.state(1), "stamp") == 0
    running.feed(0.0, KEYS.camera, running.frame(0.0))
    running.feed(0.1, KEYS.state(2), stamped(state(2), 1, HOUR_NS))
    assert running.wire.rejected(KEYS.state(2), "stamp") == 1
    assert running.node.vehicles[2].last_state_ns == 0


def test_replayed_and_foreign_states_are_refused(central: Central) -> None:
    arrived = stamped(state(1, visited=("T1",)), 3, int(1.5e9))
    central.feed(0.3, KEYS.state(1), stamped(state(1), 2, int(1.0e9)))
    central.feed(0.3, KEYS.state(1), stamped(state(1), 4, int(1.6e9)))
    central.feed(0.4, KEYS.state(1), arrived)  # a replay: seq 3 after 4, older stamp
    assert central.wire.rejected(KEYS.state(1), "replay") == 1
    by_other = stamped(state(1, visited=("T1",)), 5, int(1.7e9), "agent/2")
    central.feed(0.5, KEYS.state(1), by_other)
    assert central.wire.rejected(KEYS.state(1), "sender") == 1
    unchanged(central)  # T1 is not "reached" on their word
