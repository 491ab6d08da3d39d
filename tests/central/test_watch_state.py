"""What `swarm watch` makes of the messages it reads (central/watch_state.py): the vehicles'
own streams newest-first, central's registry for the rest, zones from central's status."""

from __future__ import annotations

import math

from central.patrols import zone_entries
from central.registry import VehicleRecord
from central.watch_state import WatchState, has_every_state
from messages.central import CentralStatus, TargetEntry, VehicleEntry, ZoneEntry
from messages.command import Follow, Hold, KeepIn, Patrol
from messages.header import Header
from messages.scenario import load_scenario_text
from messages.sightings import Sightings, TargetSighting
from messages.vehicle import Health, HealthLevel, Mode, PathPlan, VehicleState
from messages.zone import zone_runs

SCENARIO = load_scenario_text(
    """
name = "w"
[map]
width_m = 4.0
height_m = 2.0
obstacles = [{ xmin_m = 1.0, ymin_m = 0.5, xmax_m = 1.5, ymax_m = 1.5, known = false }]
[[vehicles]]
id = 1
x_m = 0.5
y_m = 0.5
[[vehicles]]
id = 2
x_m = 3.5
y_m = 1.5
"""
)


def header(stamp_s: float, sender: str = "agent/1") -> Header:
    return Header(stamp_ns=int(stamp_s * 1e9), sender=sender, seq=0)


def state(vid: int, x: float, stamp_s: float) -> VehicleState:
    return VehicleState(
        header=header(stamp_s, f"agent/{vid}"), vehicle_id=vid, x_m=x, y_m=1.0, yaw_rad=0.5,
        speed_mps=0.0, turn_rate_radps=0.0, position_std_m=0.01, carrot_x_m=x, carrot_y_m=1.0,
        mode=Mode.GOING, task_id="A",
    )  # fmt: skip


def entry(vid: int, alive: bool = True) -> VehicleEntry:
    return VehicleEntry(
        vehicle_id=vid, alive=alive, x_m=3.0, y_m=0.25, yaw_rad=math.pi, mode=Mode.IDLE,
        task_id="", health=HealthLevel.DEGRADED, last_seen_ns=0,
    )  # fmt: skip


def status(*vehicles: VehicleEntry, zones: tuple[ZoneEntry, ...] = ()) -> CentralStatus:
    target = TargetEntry(target_id="A", x_m=2.0, y_m=1.0, status="assigned", vehicle_id=1,
                         seen_ns=0)  # fmt: skip
    return CentralStatus(header=header(7.0, "central/0"), vehicles=vehicles, targets=(target,),
                         mode="closest", warnings=("w1",), zones=zones)  # fmt: skip


def test_a_vehicle_is_its_newest_state_with_its_own_health_over_centrals() -> None:
    watch = WatchState(SCENARIO)
    watch.take(state(1, 2.0, 5.0))
    watch.take(state(1, 1.0, 4.0))  # older, arrived late: not drawn
    watch.take(Health(header=header(5.0), vehicle_id=1, level=HealthLevel.CRITICAL,
                      fault_codes=("motor_dead_left",)))  # fmt: skip
    watch.status = status(entry(1), entry(2))
    snapshot = watch.snapshot()
    one, two = snapshot.vehicles
    assert (one.x_m, one.stamp_s, one.mode, one.task_id) == (2.0, 5.0, "going", "A")
    assert one.health is HealthLevel.CRITICAL and one.faults == ("motor_dead_left",)
    # no state from 2 yet: where central last saw it, with central's health
    assert (two.x_m, two.y_m, two.yaw_rad, two.health) == (3.0, 0.25, math.pi, HealthLevel.DEGRADED)
    assert math.isnan(two.stamp_s)
    assert snapshot.boxes[0].known is False and snapshot.targets[0].status == "assigned"
    assert watch.info().notes == ("w1",) and watch.info().sim_time_s == 7.0


def test_once_waits_for_every_vehicle_central_has_not_lost() -> None:
    watch = WatchState(SCENARIO)
    watch.take(state(1, 2.0, 5.0))
    assert not has_every_state(watch)  # central has not answered
    watch.status = status(entry(1), entry(2))
    assert not has_every_state(watch)  # 2 has sent nothing
    watch.status = status(entry(1), entry(2, alive=False))
    assert has_every_state(watch)  # 2 is lost: nothing to wait for


def test_zones_and_paths_come_through_and_a_bad_zone_is_left_out() -> None:
    watch = WatchState(SCENARIO)
    inside = [c >= 2 for _ in range(2) for c in range(4)]  # 1 m cells: x >= 2 m
    good = ZoneEntry(vehicle_id=2, rows=2, cols=4, cell_m=1.0, zone_runs=zone_runs(inside))
    bad = ZoneEntry(vehicle_id=1, rows=2, cols=4, cell_m=1.0, zone_runs=(3, 2))  # 5 of 8 cells
    watch.status = status(entry(1), entry(2), zones=(good, bad))
    watch.take(PathPlan(header=header(1.0), vehicle_id=1, task_id="A",
                        points_xy=((0.5, 0.5), (2.0, 1.0))))  # fmt: skip
    snapshot = watch.snapshot()
    assert [z.vehicle_id for z in snapshot.zones] == [2] and watch.ignored == 1
    assert snapshot.zones[0].contains(3.5, 0.5) and not snapshot.zones[0].contains(1.5, 0.5)
    assert snapshot.paths == {1: ((0.5, 0.5), (2.0, 1.0))}


def test_central_lists_the_zone_of_each_live_unit_whose_last_command_gave_one() -> None:
    runs = zone_runs([c >= 2 for _ in range(2) for c in range(4)])
    grid = {"rows": 2, "cols": 4, "cell_m": 1.0, "zone_runs": runs}
    base = {"header": header(1.0, "central/0"), "command_id": 1}
    records = [
        VehicleRecord(3, alive=True, command=Patrol(vehicle_id=3, **base, **grid)),
        VehicleRecord(1, alive=True, command=Follow(vehicle_id=1, target_id="F1",
                                                    keep_in=KeepIn(**grid), **base)),
        VehicleRecord(2, alive=True, command=Follow(vehicle_id=2, target_id="F2", **base)),
        VehicleRecord(4, alive=False, command=Patrol(vehicle_id=4, **base, **grid)),  # lost
        VehicleRecord(5, alive=True, command=Hold(vehicle_id=5, **base)),  # patrol ended
    ]  # fmt: skip
    zones = zone_entries(records)
    assert [z.vehicle_id for z in zones] == [1, 3]
    assert all((z.rows, z.cols, z.cell_m, z.zone_runs) == (2, 4, 1.0, runs) for z in zones)


def test_a_free_agent_is_where_it_was_last_seen_with_its_age() -> None:
    watch = WatchState(SCENARIO)

    def seen(vid: int, agent: str, x: float, stamp_s: float) -> Sightings:
        sighting = TargetSighting(target_id=agent, x_m=x, y_m=1.0,
                                  stamp_ns=int(stamp_s * 1e9), noise_std_m=0.05)  # fmt: skip
        return Sightings(header=header(stamp_s, f"agent/{vid}"), vehicle_id=vid,
                         sightings=(sighting,))  # fmt: skip

    watch.take(seen(1, "F1", 1.0, 3.0))
    watch.take(seen(2, "F1", 2.0, 4.0))  # another vehicle saw it later: that one counts
    watch.take(seen(1, "F1", 0.5, 2.0))  # an older sighting, arrived late: not drawn
    watch.take(seen(2, "", 3.0, 4.0))  # a sensor that cannot tell them apart
    watch.status = status(entry(1), entry(2))  # central's sim time: 7 s
    agents = watch.snapshot().free_agents
    assert [(a.agent_id, a.x_m, a.age_s) for a in agents] == [("?2", 3.0, 3.0), ("F1", 2.0, 3.0)]
