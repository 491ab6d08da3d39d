"""Central's journal (SQLite, WAL) and a node rebuilt from it mid-mission."""

from __future__ import annotations

import sqlite3
from pathlib import Path
from typing import Any

from central.config import CentralConfig
from central.journal import JOURNAL_NAME, Journal
from central.node import CentralNode
from messages.central import BidRequest
from messages.command import FollowRoute, GoTo, Hold, Land, Release
from messages.keys import Keys
from tests.central.fleet_double import FakeVehicle, sighting

KEYS = Keys("t")
TARGETS = {f"T{i}": (float(2 * i), float(i % 3)) for i in range(1, 9)}
STEP_NS = 500_000_000  # one step of the stand-in fleet: 0.5 s of sim time


def fresh(mode: str = "auction") -> CentralNode:
    # settle 1.0 s: two steps of the fleet double, which reports every step
    config = CentralConfig(mode=mode, objective="minsum", restart_settle_s=1.0)  # type: ignore[arg-type]
    return CentralNode(config, KEYS)


class Mission:
    """Central and the stand-in fleet, messages delivered each step; bids answered at once."""

    def __init__(
        self,
        central: CentralNode,
        fleet: dict[int, FakeVehicle],
        targets: dict[str, tuple[float, float]] = TARGETS,
    ) -> None:
        self.central, self.fleet, self.step_index = central, fleet, 0
        self.targets = targets
        self.commands_seen: list[Any] = []
        for vid in fleet:
            central.on_alive(vid, True)

    def central_s(self, sim_ns: int) -> float:
        """Central's clock at sim time sim_ns: the sim's own, as in lockstep."""
        return sim_ns / 1e9

    def deliver(self, out: list[tuple[str, Any]]) -> None:
        now_ns = self.step_index * STEP_NS
        queue = list(out)
        while queue:
            _key, message = queue.pop(0)
            if isinstance(message, BidRequest):
                for vehicle in self.fleet.values():
                    queue += self.central.handle(
                        self.central_s(now_ns), vehicle.bid(message, now_ns)
                    )
            elif isinstance(message, GoTo | FollowRoute | Release | Hold | Land):
                self.commands_seen.append(message)
                if message.vehicle_id in self.fleet:  # a frozen one hears nothing
                    self.fleet[message.vehicle_id].obey(message)

    def step(self) -> None:
        self.step_index += 1
        now_ns = self.step_index * STEP_NS
        for vehicle in self.fleet.values():
            vehicle.step()
        # the sim's camera frame of every tick: central's clock (its targets in the first)
        seen = self.targets if self.step_index == 1 else {}
        central_s = self.central_s(now_ns)
        self.deliver(self.central.handle(central_s, sighting(seen, now_ns)))
        for vehicle in self.fleet.values():
            self.deliver(self.central.handle(central_s, vehicle.state(now_ns)))
        self.deliver(self.central.tick(central_s))


def fleet_of(count: int) -> dict[int, FakeVehicle]:
    return {v: FakeVehicle(v, 0.0, float(v)) for v in range(1, count + 1)}


def test_the_journal_is_in_wal_mode_and_reopens_to_what_was_written(tmp_path: Path) -> None:
    mission = Mission(fresh(), fleet_of(3))
    for _ in range(3):
        mission.step()
    before = mission.central.snapshot()
    journal = Journal(tmp_path / JOURNAL_NAME)
    assert journal.journal_mode() == "wal"
    journal.save(before)
    journal.close()
    with sqlite3.connect(tmp_path / JOURNAL_NAME) as raw:  # independent reader
        assert raw.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        kinds = {k for (k,) in raw.execute("SELECT kind FROM rows")}
    assert kinds == {"fleet", "target", "vehicle"}
    reopened = Journal(tmp_path / JOURNAL_NAME).load()
    assert reopened == before


def test_a_rebuilt_node_has_the_journaled_state(tmp_path: Path) -> None:
    mission = Mission(fresh(), fleet_of(3))
    for _ in range(3):
        mission.step()
    journal = Journal(tmp_path / JOURNAL_NAME)
    journal.save(mission.central.snapshot())
    rebuilt = fresh()
    snapshot = Journal(tmp_path / JOURNAL_NAME).load()
    assert snapshot is not None
    rebuilt.restore(snapshot, 1.0)
    old, new = mission.central, rebuilt
    assert {t: (r.status, r.vehicle_ids) for t, r in new.targets.items()} == {
        t: (r.status, r.vehicle_ids) for t, r in old.targets.items()
    }
    assert {v: r.plan for v, r in new.vehicles.items()} == {
        v: r.plan for v, r in old.vehicles.items()
    }
    assert new.commands.next_command_id == old.commands.next_command_id
    assert rebuilt.snapshot() == snapshot  # the rebuild journals what it was rebuilt from


def test_only_changed_rows_are_written(tmp_path: Path) -> None:
    mission = Mission(fresh(), fleet_of(2))
    mission.step()
    journal = Journal(tmp_path / JOURNAL_NAME)
    journal.save(mission.central.snapshot())
    journal.save(mission.central.snapshot())  # nothing changed
    assert journal.writes == 1


def test_a_central_rebuilt_mid_mission_finishes_every_target_once(tmp_path: Path) -> None:
    """Central is lost after 3 steps (some targets reached, others assigned); a new one is
    built from the journal. Every target ends visited exactly once (the fleet double's own
    visit lists judge), command ids never go back, and nothing is allocated before settling."""
    fleet = fleet_of(3)
    first = Mission(fresh(), fleet)
    journal = Journal(tmp_path / JOURNAL_NAME)
    for _ in range(3):
        first.step()
        journal.save(first.central.snapshot())
    reached_before = {t for v in fleet.values() for t in v.visited}
    assert reached_before and len(reached_before) < len(TARGETS)  # truly mid-mission
    last_id = max(c.command_id for c in first.commands_seen)
    journal.close()

    rebuilt = fresh()
    snapshot = Journal(tmp_path / JOURNAL_NAME).load()
    assert snapshot is not None
    rebuilt.restore(snapshot, 1.0)
    second = Mission.__new__(Mission)
    second.central, second.fleet, second.step_index, second.commands_seen = rebuilt, fleet, 3, []
    rebuilt.on_alive(1, True)  # only one vehicle's token is back at first
    second.step()
    assert not [c for c in second.commands_seen if isinstance(c, GoTo | FollowRoute)]
    rebuilt.on_alive(2, True)
    rebuilt.on_alive(3, True)
    for _ in range(20):
        second.step()
        if all(t.status == "reached" for t in rebuilt.targets.values()):
            break
    visits = [t for v in fleet.values() for t in v.visited]
    assert sorted(visits) == sorted(TARGETS)  # each once, none lost
    assert all(c.command_id > last_id for c in second.commands_seen)
    assert {t for t, r in rebuilt.targets.items() if r.status == "reached"} == set(TARGETS)


def test_a_revoked_vehicle_is_released_before_it_gets_new_work() -> None:
    """A vehicle that stops reporting loses its targets to the others; it is sent a Release
    (when they go, central/decide.py, and resent until acknowledged) and gets no plan before
    it has acknowledged it."""
    fleet = fleet_of(2)
    mission = Mission(fresh(), fleet)
    mission.step()
    frozen = next(v for v in fleet.values() if v.route)
    others = {v: f for v, f in fleet.items() if f is not frozen}
    kept_route = list(frozen.route)
    mission.fleet = others  # it stops reporting (and moving)
    mission.commands_seen.clear()
    for _ in range(12):  # 6 s of sim time > state_timeout_s = 5 s
        mission.step()
    assert not mission.central.vehicles[frozen.vehicle_id].plan
    mission.fleet = fleet
    frozen.route = kept_route  # it would resume its old route ...
    now_ns = (mission.step_index + 1) * STEP_NS
    out = mission.central.handle(now_ns / 1e9, frozen.state(now_ns))
    out += mission.central.tick(now_ns / 1e9)
    sent = mission.commands_seen + [m for _k, m in out]
    to_it = [m for m in sent if getattr(m, "vehicle_id", None) == frozen.vehicle_id]
    to_it = to_it[next(i for i, m in enumerate(to_it) if not isinstance(m, GoTo)) :]
    assert to_it and isinstance(to_it[0], Release)  # ... but is told first
    assert all(isinstance(m, Release) for m in to_it)  # and nothing else until it acks
