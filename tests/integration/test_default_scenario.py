"""`swarm up` on the default scenario, lockstep, across real processes and a real router."""

from __future__ import annotations

from pathlib import Path

import pytest

from agent.config import agent_config
from messages.scenario import load_scenario
from tests.integration.conftest import DEFAULT_SCENARIO, run_up, sim_time_part
from tests.oracles import closest_unit_by_dijkstra

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def default_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, str, dict]:
    return run_up(DEFAULT_SCENARIO, tmp_path_factory.mktemp("runs"), "--lockstep")


def test_exits_zero_with_every_target_reached(default_run: tuple[int, str, dict]) -> None:
    code, stdout, summary = default_run
    assert code == 0, stdout
    assert summary["success"] is True
    assert "success: 3/3 targets reached" in stdout
    assert summary["late_ticks"] == 0
    assert summary["collisions"] == 0
    assert summary["vehicle_contact_count"] == 0 and summary["vehicle_contacts"] == []


def test_each_target_reached_by_the_closest_free_unit(default_run: tuple[int, str, dict]) -> None:
    _, _, summary = default_run
    scenario, text = load_scenario(DEFAULT_SCENARIO)
    inflation = scenario.vehicle.body_radius_m + agent_config(scenario).inflation_margin_m
    for target in summary["targets"]:
        assert target["reach_error_m"] <= 0.2, target
        free = {
            int(u): tuple(xy)
            for u, xy in target["truth_at_appearance"].items()
            if int(u) not in target["busy_at_appearance"]
        }
        ranked = closest_unit_by_dijkstra(scenario, inflation, free, (target["x_m"], target["y_m"]))
        assert target["vehicle_id"] == ranked[0][1], (target["target_id"], ranked)
        assert ranked[1][0] - ranked[0][0] > 0.3


def test_summary_names_every_vehicle(default_run: tuple[int, str, dict]) -> None:
    _, _, summary = default_run
    vehicles = summary["vehicles"]
    assert [v["vehicle_id"] for v in vehicles] == [1, 2, 3, 4]
    assert all(v["final_estimate_error_m"] < 0.05 for v in vehicles)
    logs = {p.name for p in Path(summary["run_dir"]).glob("*.log")}
    assert logs == {"router.log", "sim.log", "central.log"} | {f"agent{i}.log" for i in range(1, 5)}


def test_a_second_lockstep_run_gives_the_same_summary(
    default_run: tuple[int, str, dict], tmp_path: Path
) -> None:
    """Issue 11's reproducible lockstep, one short instance (three runs of many_targets are in
    tests/campaign/test_central_chaos.py): same scenario, same seed, the same summary.json in
    every field but the wall clock's: times, assignments, arrivals, errors, events."""
    code, stdout, again = run_up(DEFAULT_SCENARIO, tmp_path / "runs", "--lockstep")
    assert code == 0, stdout
    first = sim_time_part(default_run[2])
    second = sim_time_part(again)
    differing = sorted(k for k in first.keys() | second.keys() if first.get(k) != second.get(k))
    assert differing == [], differing
