"""`swarm up --mavlink` on the quadrotor city (sim/scenarios/city3d.toml), six quadrotors
each on its own PX4-compatible autopilot in the sim, in real time, with an agent killed in
flight: it leaves its vehicle to the autopilot's offboard-loss failsafe (hold after
COM_OF_LOSS_T, land after COM_FAIL_ACT_T) while central gives its target to another. Judged
from the sim's truth (summary.json, trace.json): every target reached once, no contact, no
crash. About 50 s of real time: the short instance of `swarm up --mavlink` in `make test` is
the rover run of tests/integration/test_mavlink_up.py.

Run: `pytest -q -s -m campaign tests/campaign/test_mavlink_city.py`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from tests.integration.test_mavlink_up import (
    COM_FAIL_ACT_T_S,
    COM_OF_LOSS_T_S,
    HOLD_RADIUS_M,
    KILL_AT_S,
    mavlink_run,
)

pytestmark = [pytest.mark.campaign, pytest.mark.integration, pytest.mark.timeout(900)]


def test_a_killed_agent_leaves_its_vehicle_to_the_autopilots_failsafe(tmp_path: Path) -> None:
    """Bounds: the hold starts COM_OF_LOSS_T after the last setpoint (the agent's stream is
    20 Hz, so within 0.05 s of the kill; 0.5 s more to brake) and the land COM_FAIL_ACT_T
    later; the descent from the hold altitude z at the autopilot's land speeds (0.7 m/s above
    1 m, 0.3 m/s below, sim/autopilot/quad_inner.py) takes max(z - 1, 0) / 0.7 + min(z, 1) /
    0.3; 1 s more for the braking and the touchdown. During the hold the vehicle stays where
    it stopped: within HOLD_RADIUS_M across, 0.1 m in height."""
    fault = f'\n[[faults]]\nkind = "agent_killed"\nvehicle = 1\nat_s = {KILL_AT_S}\n'
    code, stdout, summary = mavlink_run(tmp_path, fault)
    assert code == 0 and summary["success"], stdout[-2000:]
    assert summary["crashes"] == [] and summary["vehicle_contact_count"] == 0
    # vehicle 1 reached nothing (its first arrival would come after ~12 s): its target went
    # to another, and every target was reached once
    # judged from the sim's verdict (the truth): the bus's arrivals can miss the last one,
    # heard after the verdict ended the run
    for target_id, target in summary["verdict"]["per_target"].items():
        visitors = target["visitors_s"]
        assert "1" not in visitors and len(visitors) == 1, (target_id, target)
    trace = json.loads((Path(summary["run_dir"]) / "trace.json").read_text())["vehicles"]["1"]
    hold_from = KILL_AT_S + 0.05 + COM_OF_LOSS_T_S + 0.5
    land_from = KILL_AT_S + COM_OF_LOSS_T_S + COM_FAIL_ACT_T_S
    held_xy = [(x, y) for t, x, y in trace["true"] if hold_from <= t <= land_from]
    held_z = [z for t, z in trace["altitude"] if hold_from <= t <= land_from]
    assert held_xy and held_z
    x0, y0 = held_xy[0]
    assert max(math.hypot(x - x0, y - y0) for x, y in held_xy) <= HOLD_RADIUS_M
    z_hold = held_z[0]
    assert z_hold > 0.3 and max(abs(z - z_hold) for z in held_z) <= 0.1  # held in the air
    descent_s = max(z_hold - 1.0, 0.0) / 0.7 + min(z_hold, 1.0) / 0.3
    landed_by = KILL_AT_S + 0.05 + COM_OF_LOSS_T_S + COM_FAIL_ACT_T_S + descent_s + 1.0
    down = [t for t, z in trace["altitude"] if t > KILL_AT_S and z <= 0.0]
    assert down and land_from <= down[0] <= landed_by, (down[:1], landed_by)
