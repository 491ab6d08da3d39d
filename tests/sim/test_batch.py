"""The default scenario with every node in one process: the closest free unit gets each target."""

from __future__ import annotations

from pathlib import Path

import pytest

from messages.scenario import load_scenario
from sim.batch import BatchRun
from sim.monitor import RunMonitor
from tests.oracles import closest_unit_by_dijkstra

DEFAULT = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "city_blocks.toml"


@pytest.fixture(scope="module")
def run() -> tuple[BatchRun, RunMonitor]:
    scenario, _ = load_scenario(DEFAULT)
    batch = BatchRun(scenario)
    return batch, batch.run()


def test_every_target_is_reached_within_the_radius(run: tuple[BatchRun, RunMonitor]) -> None:
    batch, monitor = run
    assert monitor.success, monitor.summary()["targets"]
    for target in monitor.targets.values():
        assert target.reach_error_m is not None and target.reach_error_m <= 0.2
    assert monitor.sim_time_s < batch.sim.scenario.success.time_limit_s
    assert batch.sim.truth().collisions == 0
    assert batch.sim.truth().vehicle_contact_count == 0  # the sim checks every sub-step


def test_each_target_goes_to_the_closest_free_unit(run: tuple[BatchRun, RunMonitor]) -> None:
    batch, monitor = run
    scenario = batch.sim.scenario
    inflation = next(iter(batch.agents.values())).inflation_m
    for target in monitor.targets.values():
        free = {
            u: xy
            for u, xy in target.truth_at_appearance.items()
            if u not in target.busy_at_appearance
        }
        ranked = closest_unit_by_dijkstra(scenario, inflation, free, (target.x_m, target.y_m))
        assert ranked[1][0] - ranked[0][0] > 0.3, "the scenario must not hinge on a near tie"
        assert target.vehicle_id == ranked[0][1], (target.target_id, ranked)
        bid = target.bids_m[target.vehicle_id]
        assert bid == pytest.approx(ranked[0][0], abs=0.3)


def test_a_busy_unit_is_not_used(run: tuple[BatchRun, RunMonitor]) -> None:
    _, monitor = run
    units = [t.vehicle_id for t in monitor.targets.values()]
    assert len(set(units)) == len(units)  # the three targets overlap in time: three units
    assert monitor.targets["T3"].busy_at_appearance == sorted(units[:2])


def test_a_staggered_rendezvous_arrives_in_priority_order() -> None:
    import msgspec

    scenario, _ = load_scenario(DEFAULT.parent / "rendezvous.toml")
    vehicles = tuple(
        msgspec.structs.replace(v, priority=p)
        for v, p in zip(scenario.vehicles, (0, 2, 1), strict=True)
    )
    targets = tuple(msgspec.structs.replace(t, stagger_s=3.0) for t in scenario.targets)
    scenario = msgspec.structs.replace(scenario, vehicles=vehicles, targets=targets)
    monitor = BatchRun(scenario).run()
    (target,) = monitor.targets.values()
    assert monitor.success
    order = sorted(target.arrivals_s, key=target.arrivals_s.__getitem__)
    assert order == [2, 3, 1]
    times = [target.arrivals_s[v] for v in order]
    assert times[1] - times[0] == pytest.approx(3.0, abs=0.2)
    assert times[2] - times[1] == pytest.approx(3.0, abs=0.2)
    for vehicle, arrived in target.arrivals_s.items():
        assert arrived == pytest.approx(target.scheduled_s[vehicle], abs=0.2)


def test_late_camera_fixes_are_fused_at_their_capture_time() -> None:
    import msgspec

    scenario, _ = load_scenario(DEFAULT)
    late = msgspec.structs.replace(scenario, sim={"camera_latency_s": 0.25})
    run = BatchRun(late)
    monitor = run.run()
    assert monitor.success
    errors = [v["final_estimate_error_m"] for v in monitor.summary()["vehicles"]]
    assert max(errors) < 0.02
    assert all(a.health.level == "ok" for a in run.agents.values())
