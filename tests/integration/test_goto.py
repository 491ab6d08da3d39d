"""`swarm goto --vehicle N X Y` across real processes: the named vehicle drives there (judged
from the sim's true pose), whatever the coordination mode, and the others stay put."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import msgspec
import pytest
import zenoh

from messages.keys import Keys
from messages.sim import Truth
from messages.transport import client_config
from sim.launcher import free_port
from tests.integration.conftest import ROOT, Processes, wait_until

pytestmark = pytest.mark.integration

SCENARIO = """
name = "goto"
seed = 2
[map]
width_m = 6.0
height_m = 4.0
obstacles = [{ xmin_m = 2.5, ymin_m = 1.0, xmax_m = 3.5, ymax_m = 3.0 }]
[[vehicles]]
id = 1
x_m = 1.0
y_m = 2.0
[[vehicles]]
id = 2
x_m = 1.0
y_m = 0.6
[central]
mode = "auction"
[success]
time_limit_s = 200.0
"""
GOAL = (5.0, 2.0)  # behind the box: a planned path, not a straight line


def test_goto_sends_the_named_vehicle_there(processes: Processes, tmp_path: Path) -> None:
    scenario = tmp_path / "goto.toml"
    scenario.write_text(SCENARIO)
    endpoint, fleet = f"tcp/127.0.0.1:{free_port()}", "goto"
    common = ["--connect", endpoint, "--fleet", fleet]
    processes.start("router", "-m", "central.router", "--listen", endpoint, "--fleet", fleet)
    processes.start("sim", "-m", "sim", str(scenario), *common)
    processes.start("central", "-m", "central", "--scenario", str(scenario), *common)
    for vehicle in (1, 2):
        processes.start(f"agent{vehicle}", "-m", "agent", "--id", str(vehicle), *common)
    truths: list[Truth] = []
    decoder = msgspec.msgpack.Decoder(Truth)
    with zenoh.open(client_config([endpoint])) as session:
        session.declare_subscriber(
            Keys(fleet).truth, lambda s: truths.append(decoder.decode(s.payload.to_bytes()))
        )
        wait_until(lambda: truths, 120, "the sim's first tick")
        result = subprocess.run(
            [sys.executable, "-m", "central.cli", "goto", "--vehicle", "2", *map(str, GOAL)]
            + ["--id", "G2", *common],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert result.returncode == 0, result.stdout + result.stderr
        assert "G2" in result.stdout and "vehicle 2" in result.stdout

        def pose(truth: Truth, vehicle: int) -> tuple[float, float]:
            p = next(p for p in truth.vehicles if p.vehicle_id == vehicle)
            return p.x_m, p.y_m

        wait_until(lambda: math.dist(pose(truths[-1], 2), GOAL) < 0.2, 120, "vehicle 2 there")
        last = truths[-1]
        assert math.dist(pose(last, 1), (1.0, 2.0)) < 0.05  # not named: it stayed
        assert last.vehicle_contact_count == 0 and last.collisions == 0
