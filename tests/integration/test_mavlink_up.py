"""`swarm up --mavlink` across real processes: every vehicle flown by its own PX4-compatible
autopilot in the sim (UDP, PX4 SITL's ports from a free base), every agent on a MAVLink link,
in real time. Here the default scenario (sim/scenarios/city_blocks.toml): its ground robots
driven as PX4 rovers by agent/autopilot_ground.py, judged from the sim's truth. The quadrotor
city the same way, with an agent killed in flight (50 s of real time, six quadrotors), is in
tests/campaign/test_mavlink_city.py; the autopilot's side of that failsafe is tested here too,
in tests/integration/test_sitl.py (a stream that stops: hold after COM_OF_LOSS_T, then land)."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from messages.scenario import load_scenario
from tests.integration.conftest import ROOT, run_up

pytestmark = [pytest.mark.integration, pytest.mark.slow]

CITY3D = ROOT / "sim" / "scenarios" / "city3d.toml"
CITY_BLOCKS = ROOT / "sim" / "scenarios" / "city_blocks.toml"
VEHICLES = 6
KILL_AT_S = 8.0  # vehicle 1 is flying its first leg (take-off from 1 s, 2 m by ~4 s)
COM_OF_LOSS_T_S = 1.0  # sim/autopilot/params.py defaults, as PX4's
COM_FAIL_ACT_T_S = 5.0
HOLD_RADIUS_M = 0.5  # the hold: where the stream stopped, give or take the braking


def free_base_port() -> int:
    """A base port whose UDP ports for every vehicle (base + i, base + 40 + i, base + 4030 + i,
    sim/autopilot/udp.py) and a ground station (base + 10) are free now."""
    for base in range(21000, 40000, 137):
        ports = [base + 10] + [base + o + i for o in (0, 40, 4030) for i in range(VEHICLES)]
        sockets = []
        try:
            for p in ports:
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                sockets.append(s)
                s.bind(("127.0.0.1", p))
            return base
        except OSError:
            continue
        finally:
            for s in sockets:
                s.close()
    raise RuntimeError("no free UDP port range")


def mavlink_run(tmp: Path, extra_toml: str = "", source: Path = CITY3D) -> tuple[int, str, dict]:
    scenario = tmp / source.name
    scenario.write_text(source.read_text() + extra_toml)
    base = free_base_port()
    args = ("--mavlink", "--mavlink-base-port", str(base), "--wall-timeout-s", "280")
    return run_up(scenario, tmp / "runs", *args)


def test_the_default_scenario_is_driven_through_rover_autopilots(tmp_path: Path) -> None:
    """Four ground robots, each a MAV_TYPE_GROUND_ROVER autopilot in the sim, each agent on
    its MAVLink link: every target reached once, within the scenario's reach radius (the
    requirement the sim judges success by), with no contact or collision."""
    code, stdout, summary = mavlink_run(tmp_path, source=CITY_BLOCKS)
    assert code == 0 and summary["success"], stdout[-2000:]
    assert summary["vehicle_contact_count"] == 0, summary["vehicle_contacts"]
    assert summary["collisions"] == 0 and summary["crashes"] == []
    scenario, _ = load_scenario(CITY_BLOCKS)
    assert len(summary["targets"]) == len(scenario.targets)
    for target in summary["targets"]:
        assert len(target["arrivals_s"]) == 1, target
        assert target["reach_error_m"] <= scenario.success.reach_radius_m, target
