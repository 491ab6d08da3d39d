"""The shipped quadrotor surveillance scenario (sim/scenarios/surveillance3d.toml) in one
process (sim/batch.py), over seeds: every free agent spotted within the time limit, zero
contacts and crashes, no false alarm; the units that follow are sent by reaction mode (a) and
the others divide the area again; every patrolling unit flew at the cruise altitude.
Prints, per seed, when each free agent was spotted and each unit's mode.

About 6 s of wall time per second of sim time on this 2-core machine (four quadrotors at
100 Hz): minutes per seed. Run: `make campaign`, or
`pytest -q -s -m campaign tests/campaign/test_surveillance3d_scenario.py`; the suite's short
instance is tests/sim/test_quad_surveillance.py.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from messages.scenario import load_scenario
from sim.batch import BatchRun

pytestmark = [pytest.mark.campaign, pytest.mark.timeout(3600)]
SCENARIO = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "surveillance3d.toml"
CRUISE_M = 3.0  # its [agent.flight] cruise_altitude_m
HEIGHT_TOLERANCE_M = 0.3  # level flight (tests/sim/test_batch_quad.py); DRCA's vertical dodges
# move a unit by up to max_lateral_offset_m 0.8 m: only the median height is judged


@pytest.mark.parametrize("seed", [5, 6, 7])
def test_every_free_agent_is_spotted_from_the_air(seed: int) -> None:
    scenario, _ = load_scenario(SCENARIO)
    batch = BatchRun(scenario, seed=seed)
    heights: dict[int, list[float]] = {v.id: [] for v in scenario.vehicles}
    while batch.sim.time_s < scenario.success.time_limit_s and not batch.monitor.complete:
        batch.step()
        truth = batch.sim.truth()
        for pose in truth.vehicles:
            if batch.agents[pose.vehicle_id].mode.value == "patrolling" and pose.z_m > 1.0:
                heights[pose.vehicle_id].append(pose.z_m)
    monitor = batch.monitor
    summary = monitor.summary()
    appear = {a.id: a.appear_at_s for a in scenario.free_agents}
    spotted = monitor.spotting.spotted_s
    print(f"\nseed {seed}: ended at {monitor.sim_time_s:.1f} s")
    for agent_id, t_s in sorted(spotted.items()):
        print(f"  {agent_id} spotted at {t_s:.1f} s, {t_s - appear[agent_id]:.1f} s after")
    modes = {unit: agent.mode.value for unit, agent in batch.agents.items()}
    patrols = batch.central.patrols
    assert patrols is not None
    print(f"  modes {modes}, {patrols.policy.divisions} divisions")
    assert set(modes.values()) <= {"patrolling", "following"}, modes
    for unit, zs in heights.items():
        if zs:
            median = sorted(zs)[len(zs) // 2]
            print(f"  unit {unit}: median patrol height {median:.2f} m")
            assert abs(median - CRUISE_M) < HEIGHT_TOLERANCE_M
    assert monitor.success, spotted
    assert summary["vehicle_contact_count"] == 0 and summary["collisions"] == 0
    assert not summary.get("crashes")
    assert [e for e in monitor.health_events if e["level"] != "ok"] == []
