"""Every shipped scenario, all nodes in one process: every target reached, zero contacts of
any kind (vehicle-vehicle, vehicle-obstacle, map edge) from the sim's true poses."""

from __future__ import annotations

from pathlib import Path

import pytest

from messages.scenario import load_scenario
from sim.batch import BatchRun

SCENARIOS = sorted((Path(__file__).resolve().parents[2] / "sim" / "scenarios").glob("*.toml"))


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_the_scenario_completes_without_any_contact(path: Path) -> None:
    scenario, _ = load_scenario(path)
    monitor = BatchRun(scenario).run()
    summary = monitor.summary()
    assert monitor.complete, [(t["target_id"], t["reached_s"]) for t in summary["targets"]]
    assert summary["vehicle_contact_count"] == 0, summary["vehicle_contacts"]
    assert summary["collisions"] == 0
    assert monitor.success
