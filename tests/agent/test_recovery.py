"""The paper's non-systematic errors (section III) with the whole onboard stack: a wheel
blocked during a turn, and the robot moved 0.5 m sideways mid-segment. The vehicle returns
to its path; the times are stated, in sim seconds."""

from __future__ import annotations

import msgspec
import numpy as np

from messages.command import FollowRoute, RouteStop
from messages.header import Header
from messages.scenario import Scenario
from messages.vehicle import Mode
from sim.plot import deviation_from_paths
from tests.agent.loop import Loop

KIDNAP_RECOVERY_BOUND_S = 5.0  # measured 3.5 s: back within 5 cm of the path
BLOCKED_DEVIATION_BOUND_M = 0.05  # measured 2.2 cm for a 0.4 s block during a turn
H = Header(stamp_ns=0, sender="central/0", seq=0)
CORNERS = [(1.0, 1.0), (2.0, 1.0), (2.0, 2.0), (1.0, 2.0)]
SQUARE = [(0.0, CORNERS + [CORNERS[0]])]


def _drive(faults: list[dict]) -> tuple[Loop, np.ndarray]:
    scenario = msgspec.convert(
        {
            "name": "recovery",
            "map": {"width_m": 3.0, "height_m": 3.0, "cell_m": 0.05},
            "vehicles": [{"id": 1, "x_m": 1.0, "y_m": 1.0, "yaw_rad": 0.0}],
            "faults": faults,
            "agent": {
                "pursuit": {"arrive_tolerance_m": 0.015, "lookahead_m": 0.25, "aligned_rad": 0.05}
            },
        },
        Scenario,
    )
    loop = Loop(scenario, seed=2)
    stops = tuple(
        RouteStop(target_id=f"C{i}", x_m=CORNERS[(i + 1) % 4][0], y_m=CORNERS[(i + 1) % 4][1])
        for i in range(8)
    )
    loop.extra = [FollowRoute(header=H, vehicle_id=1, command_id=1, stops=stops)]
    true = []
    while loop.agent.mode not in (Mode.ARRIVED, Mode.LANDED) and loop.sim.time_s < 150.0:
        loop.step()
        true.append((loop.sim.time_s, *loop.true_xy()))
    return loop, np.array(true)


def test_a_kidnap_mid_segment_is_recovered_quickly() -> None:
    at_s = 31.0  # on the second lap's first side (y = 1), driving: moved out to y = 0.5
    loop, true = _drive([{"kind": "kidnap", "vehicle": 1, "at_s": at_s, "dy_m": -0.5}])
    deviation = deviation_from_paths(true, SQUARE)
    after = true[:, 0] > at_s
    assert deviation[after].max() > 0.45  # it really was moved off the path
    back = true[after][(deviation[after] < 0.05) & (true[after][:, 0] > at_s + 0.1)]
    assert len(back) and back[0, 0] - at_s <= KIDNAP_RECOVERY_BOUND_S
    assert loop.agent.relocalisations == 1
    assert loop.agent.mode == Mode.ARRIVED and len(loop.agent.visited) == 8


def test_a_wheel_blocked_during_a_turn_is_recovered() -> None:
    fault = {
        "kind": "wheel_blocked",
        "vehicle": 1,
        "at_s": 22.0,
        "duration_s": 0.4,
        "wheel": "left",
    }  # 22 s: turning in place at a corner
    loop, true = _drive([fault])
    deviation = deviation_from_paths(true, SQUARE)
    assert deviation[true[:, 0] > 22.0].max() <= BLOCKED_DEVIATION_BOUND_M
    assert loop.agent.mode == Mode.ARRIVED and len(loop.agent.visited) == 8
    assert loop.agent.health.level == "ok"  # shorter than the confirmation time


def test_a_wheel_blocked_for_good_is_critical_and_the_vehicle_stops() -> None:
    fault = {"kind": "wheel_blocked", "vehicle": 1, "at_s": 22.0, "wheel": "left"}
    loop, _ = _drive([fault])
    assert loop.agent.mode == Mode.LANDED and loop.agent.health.level == "critical"
    assert "wheel_blocked_left" in loop.agent.health.codes
