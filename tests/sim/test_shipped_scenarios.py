"""Every shipped scenario, all nodes in one process: every target reached, zero contacts of
any kind (vehicle-vehicle, vehicle-obstacle, map edge) from the sim's true poses, and no
vehicle ever reports itself anything but ok (no shipped scenario injects a fault: any report
is a false alarm; two were found this way, a wheel residual from avoidance chatter in
return_to_base and a barometer judged from its own zero in unknown_tower)."""

from __future__ import annotations

from pathlib import Path

import pytest

from messages.scenario import load_scenario
from sim.batch import BatchRun

# city3d's run here would be, tick for tick, the one tests/sim/test_batch_quad.py makes (same
# nodes, same seed) and judges on all of this and more: not made twice; surveillance runs
# until its last free agent is spotted (about 60 s of sim time): judged the same way, on three
# seeds, in tests/campaign/test_surveillance_scenario.py, and shortened in
# tests/sim/test_surveillance_run.py; surveillance3d, four quadrotors at 100 Hz for about a
# minute of sim time, costs minutes of wall time: judged the same way in
# tests/campaign/test_surveillance3d_scenario.py, shortened in tests/sim/test_quad_surveillance.py
MADE_ELSEWHERE = {"city3d", "surveillance", "surveillance3d"}
SCENARIOS = sorted(
    path
    for path in (Path(__file__).resolve().parents[2] / "sim" / "scenarios").glob("*.toml")
    if path.stem not in MADE_ELSEWHERE
)


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_the_scenario_completes_without_any_contact(path: Path) -> None:
    scenario, _ = load_scenario(path)
    monitor = BatchRun(scenario).run()
    summary = monitor.summary()
    assert monitor.complete, [(t["target_id"], t["reached_s"]) for t in summary["targets"]]
    assert summary["vehicle_contact_count"] == 0, summary["vehicle_contacts"]
    assert summary["collisions"] == 0
    assert summary["fence_violations"] == 0  # no true position in a keep-out zone (geofence)
    assert monitor.success
    raised = [e for e in monitor.health_events if e["level"] != "ok"]
    assert raised == [], raised
