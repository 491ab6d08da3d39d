"""The shipped surveillance scenario in one process (sim/batch.py), three seeds (the free
agents' paths and every noise change with the seed): every free agent spotted within the time
limit, zero contacts, no false alarm; reaction mode (a): units sent to follow a confirmed free
agent leave the pool and the others divide the area again (one more division per departure
at most, as two departures within the policy's settling time make one); each unit that
patrols to the end at no less than half the cruise speed (MIN_SPEED_MPS).
Prints, per seed, when each free agent was spotted (and how long after it appeared) and each
unit's mode, laps and mean speed.

Run: `make campaign`, or `pytest -q -s -m campaign tests/campaign/test_surveillance_scenario.py`.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from messages.scenario import load_scenario
from sim.batch import BatchRun

pytestmark = [pytest.mark.campaign, pytest.mark.timeout(3600)]
SCENARIO = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "surveillance.toml"
# A patrolling unit drives at no less than half the cruise speed (0.35 m/s): pure pursuit slows
# in turns and stops at each reversal, the start's cautious seconds included. Measured before
# following existed: 0.25-0.32 m/s over seeds 7-9. (Not laps: once followers leave, the others'
# zones and loops grow, so a lap takes longer.)
MIN_SPEED_MPS = 0.175


@pytest.mark.parametrize("seed", [7, 8, 9])
def test_every_free_agent_is_spotted_by_the_patrols(seed: int) -> None:
    scenario, _ = load_scenario(SCENARIO)
    batch = BatchRun(scenario, seed=seed)
    monitor = batch.run()
    summary = monitor.summary()
    appear = {a.id: a.appear_at_s for a in scenario.free_agents}
    spotted = monitor.spotting.spotted_s
    print(f"\nseed {seed}: ended at {monitor.sim_time_s:.1f} s")
    for agent_id, t_s in sorted(spotted.items()):
        print(
            f"  {agent_id} spotted at {t_s:.1f} s, {t_s - appear[agent_id]:.1f} s after it appeared"
        )
    patrols = batch.central.patrols
    assert patrols is not None
    modes = {unit: agent.mode.value for unit, agent in batch.agents.items()}
    followers = [unit for unit, mode in modes.items() if mode == "following"]
    print(f"  modes {modes}, {patrols.policy.divisions} divisions")
    assert set(modes.values()) <= {"patrolling", "following"}, modes
    assert followers, "no free agent was followed (reaction closest)"
    assert 2 <= patrols.policy.divisions <= 1 + len(followers)
    for unit, agent in batch.agents.items():
        if modes[unit] != "patrolling":
            continue
        assert agent.patrol is not None
        laps = monitor.travelled_m[unit] / agent.patrol.coverage.length_m
        speed = monitor.travelled_m[unit] / monitor.sim_time_s
        print(
            f"  unit {unit}: loop {agent.patrol.coverage.length_m:.1f} m, {laps:.2f} laps, "
            f"{speed:.3f} m/s"
        )
        assert speed >= MIN_SPEED_MPS
    assert monitor.success, spotted
    assert summary["vehicle_contact_count"] == 0 and summary["collisions"] == 0
    assert [e for e in monitor.health_events if e["level"] != "ok"] == []
