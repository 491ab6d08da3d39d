"""No false alarm: healthy runs of the shipped scenarios raise no fault, on any vehicle.

Every node in one process (sim/batch.py), three seeds each: 981 vehicle-seconds (0.27
vehicle-hours) of the full onboard stack; tests/agent/test_diagnosis.py adds 2 vehicle-hours
of healthy driving through the diagnosis core alone. tests/faults/ checks too that the
vehicles without a fault raise nothing."""

from __future__ import annotations

from pathlib import Path

import pytest

from messages.scenario import load_scenario
from sim.batch import BatchRun

SCENARIOS = Path(__file__).resolve().parents[2] / "sim" / "scenarios"
SEEDS = (1, 2, 3)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", ["city_blocks", "rendezvous", "many_targets"])
def test_healthy_runs_raise_nothing(name: str, seed: int) -> None:
    scenario, _ = load_scenario(SCENARIOS / f"{name}.toml")
    run = BatchRun(scenario, seed=seed)
    monitor = run.run()
    assert monitor.success
    raised = [e for e in monitor.health_events if e["level"] != "ok"]
    assert raised == []
    assert all(a.health.level == "ok" for a in run.agents.values())
    assert len(monitor.health_events) == len(scenario.vehicles)  # each reported ok once
