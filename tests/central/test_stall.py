"""A unit that makes no progress on its target gives it up (central/stall.py): the chaos
campaign's bug B, a vehicle circling a target that another one stands on, at node level."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import msgspec
import pytest

from central.config import CentralConfig
from central.node import CentralNode
from messages.central import Assignment
from messages.command import Release
from messages.keys import Keys
from messages.vehicle import Mode, VehicleState
from tests.central.fleet_double import FakeVehicle
from tests.central.test_journal import Mission

KEYS = Keys("t")
STEP_S = 0.5  # the Mission's step of sim time
STALL_S = 12.0  # CentralConfig's default


@dataclass
class Circling(FakeVehicle):
    """Reaches nothing in `unreachable`: it circles there with its remaining path at
    `remaining_m` (shrinking by `creep_m` a step); anything else it reaches in one step."""

    unreachable: tuple[str, ...] = ()
    remaining_m: float = 0.3
    creep_m: float = 0.0

    def step(self) -> None:
        if self.mode is Mode.GOING and self.route and self.route[0][0] in self.unreachable:
            self.remaining_m = max(0.0, self.remaining_m - self.creep_m)
            return
        super().step()

    def state(self, stamp_ns: int) -> VehicleState:
        remaining_m = self.remaining_m if self.route else 0.0
        return msgspec.structs.replace(super().state(stamp_ns), path_remaining_m=remaining_m)


class Watch(Mission):
    """The Mission of test_journal.py, keeping every Assignment central answers with."""

    def __init__(self, central: CentralNode, fleet: dict[int, FakeVehicle], targets: Any) -> None:
        super().__init__(central, fleet, targets)
        self.assignments: list[Assignment] = []
        handle = central.handle

        def handle_and_keep(now_s: float, message: Any) -> list[tuple[str, Any]]:
            out = handle(now_s, message)
            self.assignments += [m for _k, m in out if isinstance(m, Assignment)]
            return out

        central.handle = handle_and_keep  # type: ignore[method-assign]


def central(mode: str) -> CentralNode:
    return CentralNode(CentralConfig(mode=mode), KEYS)  # type: ignore[arg-type]


def holder(mission: Mission, target_id: str) -> list[int]:
    return list(mission.central.targets[target_id].vehicle_ids)


@pytest.mark.parametrize("mode", ["closest", "auction"])
def test_a_unit_circling_its_target_gives_it_to_one_that_can_reach_it(mode: str) -> None:
    """Vehicle 1 is nearest B (its bid wins) but cannot get onto it; after stall_s of sim
    time without progress it is released from B, which goes to vehicle 2 although 1 still
    bids lower, and 2 reaches it."""
    fleet: dict[int, FakeVehicle] = {
        1: Circling(1, 0.0, 0.0, unreachable=("B",)),
        2: FakeVehicle(2, 3.0, 0.0),
    }
    mission = Watch(central(mode), fleet, {"B": (0.5, 0.0)})
    for _ in range(4):
        mission.step()
    assert holder(mission, "B") == [1]
    stall_steps = math.ceil(STALL_S / STEP_S)
    for _ in range(stall_steps - 6):
        mission.step()
    assert holder(mission, "B") == [1], "given up before stall_s"
    for _ in range(12):
        mission.step()
    assert "B" in fleet[2].visited
    assert "B" not in fleet[1].visited
    assert any(isinstance(m, Release) and m.vehicle_id == 1 for m in mission.commands_seen)
    assert any("no progress toward B" in w for w in mission.central.board.warnings)
    later = [a for a in mission.assignments if a.routes.get(2) and "B" in a.routes[2]]
    assert later, [(a.routes, a.bids) for a in mission.assignments]
    # vehicle 1 was left out of the round that gave B away, or bid lower and lost
    assert all(1 not in a.bids or a.bids[1].path_length_m < a.bids[2].path_length_m for a in later)


def test_a_unit_that_creeps_forward_keeps_its_target() -> None:
    """Progress (0.15 m every step of 0.5 s, above stall_progress_m = 0.1 m) is no stall."""
    fleet: dict[int, FakeVehicle] = {
        1: Circling(1, 0.0, 0.0, unreachable=("B",), remaining_m=20.0, creep_m=0.15),
        2: FakeVehicle(2, 3.0, 0.0),
    }
    mission = Watch(central("closest"), fleet, {"B": (0.5, 0.0)})
    for _ in range(3 * math.ceil(STALL_S / STEP_S)):
        mission.step()
    assert holder(mission, "B") == [1]
    assert not any(isinstance(m, Release) for m in mission.commands_seen)


def test_a_target_only_the_stalled_unit_can_take_is_reported_and_retried() -> None:
    """With no other unit, B is left unassigned (reported, so never silently lost) for one
    round, then put up again to all: vehicle 1 gets it back."""
    fleet: dict[int, FakeVehicle] = {1: Circling(1, 0.0, 0.0, unreachable=("B",))}
    mission = Watch(central("closest"), fleet, {"B": (0.5, 0.0)})
    given_back = []
    for _ in range(3 * math.ceil(STALL_S / STEP_S)):
        mission.step()
        given_back.append(holder(mission, "B"))
    assert [] in given_back, "B was never taken back"
    released_at = given_back.index([])
    assert [1] in given_back[released_at:], "B was never put up again"


def test_a_target_two_units_gave_up_is_reported_failed(caplog: pytest.LogCaptureFixture) -> None:
    """Neither unit can get onto B (a vehicle landed on it, say): after the second gives it
    up it is reported "left unassigned" (what the operator and the chaos judge read as
    failed), not cycled between them in silence."""
    fleet: dict[int, FakeVehicle] = {
        v: Circling(v, 0.0, float(v), unreachable=("B",)) for v in (1, 2)
    }
    mission = Watch(central("closest"), fleet, {"B": (0.5, 0.0)})
    with caplog.at_level("INFO", logger="zenswarm.central"):
        for _ in range(3 * math.ceil(STALL_S / STEP_S)):
            mission.step()
    reports = [r.getMessage() for r in caplog.records if "B left unassigned" in r.getMessage()]
    assert reports and "2 units made no progress" in reports[0]
    gave_up = [w for w in mission.central.board.warnings if "no progress toward B" in w]
    assert {w.split("vehicle ")[1].split(" ")[0] for w in gave_up} == {"1", "2"}


def test_a_new_longer_path_is_measured_afresh() -> None:
    """A leg whose first states still carry the last leg's end (0.03 m left), then its own
    path (3 m) driven at 0.05 m a step: progress all along, no give-up."""
    fleet: dict[int, FakeVehicle] = {
        1: Circling(1, 0.0, 0.0, unreachable=("B",), remaining_m=0.03, creep_m=0.0),
        2: FakeVehicle(2, 9.0, 0.0),
    }
    mission = Watch(central("closest"), fleet, {"B": (0.5, 0.0)})
    circling = fleet[1]
    assert isinstance(circling, Circling)
    for _ in range(4):
        mission.step()
    circling.remaining_m, circling.creep_m = 3.0, 0.05
    for _ in range(2 * math.ceil(STALL_S / STEP_S)):
        mission.step()
    assert holder(mission, "B") == [1]
    assert not any("no progress" in w for w in mission.central.board.warnings)


def test_what_a_giving_up_unit_keeps_is_not_given_to_another_meanwhile() -> None:
    """Routes: vehicle 1 has A then B and gives A up. Until it acknowledges its shortened
    plan [B] it may take no new plan, and the round that puts A up again must not put B up
    too (the chaos campaign's seed 1: B went to a second unit while the first drove to it)."""
    fleet: dict[int, FakeVehicle] = {
        1: Circling(1, 0.0, 0.0, unreachable=("A",)),
        2: FakeVehicle(2, 6.0, 0.0),
    }
    mission = Watch(central("routes"), fleet, {"A": (0.5, 0.0), "B": (0.9, 0.3)})
    doubles = []
    for _ in range(3 * math.ceil(STALL_S / STEP_S)):
        mission.step()
        plans = [r.plan for r in mission.central.vehicles.values()]
        doubles += [t for t in ("A", "B") if sum(t in p for p in plans) > 1]
        for out in mission.assignments:
            holders = [v for v, r in out.routes.items() if "B" in r]
            doubles += ["B"] * (len(holders) > 1)
    assert any("no progress toward A" in w for w in mission.central.board.warnings)
    assert doubles == []


class SlowSim(Watch):
    """An overloaded real-time run: central's clock (the wall) runs WALL_PER_SIM times as fast
    as the sim's, which stamps the camera frames and the vehicles' states."""

    WALL_PER_SIM = 10.0  # the 64-agent city ran at 0.1-0.16 x real time

    def central_s(self, sim_ns: int) -> float:
        return self.WALL_PER_SIM * sim_ns / 1e9


def test_progress_is_judged_on_the_units_clock_not_centrals() -> None:
    """0.03 m a step of 0.5 s of sim time: 0.1 m in 2 s of the unit's time, well within
    stall_s; on central's wall clock, 10 x as fast, that is 20 s, beyond it. No give-up."""
    fleet: dict[int, FakeVehicle] = {
        1: Circling(1, 0.0, 0.0, unreachable=("B",), remaining_m=20.0, creep_m=0.03),
        2: FakeVehicle(2, 3.0, 0.0),
    }
    mission = SlowSim(central("closest"), fleet, {"B": (0.5, 0.0)})
    for _ in range(3 * math.ceil(STALL_S / STEP_S)):  # 18 s of sim time, 180 s of wall
        mission.step()
    assert holder(mission, "B") == [1]
    assert not any("no progress" in w for w in mission.central.board.warnings)
