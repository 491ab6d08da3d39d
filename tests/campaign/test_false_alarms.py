"""No false alarm: healthy runs of the ground scenarios over ten seeds each, every node in one
process (sim/batch.py), about 3,300 vehicle-seconds of the full onboard stack: each run
succeeds and no vehicle's health ever leaves ok (each reports ok once). `make test` runs one
healthy run of every shipped scenario (tests/sim/test_shipped_scenarios.py, its own seed);
tests/agent/test_diagnosis.py adds 2 vehicle-hours of healthy driving through the diagnosis
core alone, and tests/faults/ checks that the vehicles without a fault raise nothing. Prints
one line per run and the tally; every run is made before the verdict."""

from __future__ import annotations

from pathlib import Path

import pytest

from messages.scenario import load_scenario
from sim.batch import BatchRun

pytestmark = [pytest.mark.campaign, pytest.mark.timeout(3600)]
SCENARIOS = Path(__file__).resolve().parents[2] / "sim" / "scenarios"
NAMES = ("city_blocks", "rendezvous", "many_targets", "return_to_base")
SEEDS = range(1, 11)


def raised(name: str, seed: int) -> list[dict]:
    """The non-ok health events of one healthy run (which must succeed)."""
    scenario, _ = load_scenario(SCENARIOS / f"{name}.toml")
    run = BatchRun(scenario, seed=seed)
    monitor = run.run()
    assert monitor.success, (name, seed)
    assert len(monitor.health_events) >= len(scenario.vehicles)  # each reported at least once
    return [e for e in monitor.health_events if e["level"] != "ok"]


def test_healthy_runs_raise_nothing_over_ten_seeds() -> None:
    failed: list[tuple[str, int]] = []
    for name in NAMES:
        for seed in SEEDS:
            events = raised(name, seed)
            print(f"false alarms {name} seed {seed}: {events[:2] if events else 'none'}")
            if events:
                failed.append((name, seed))
    print(f"false alarms: {len(NAMES) * len(SEEDS)} runs, {len(failed)} with a false alarm")
    assert failed == []
