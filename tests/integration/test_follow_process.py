"""Issue 12's follow across real processes (router, sim, central, agent; lockstep), for a few
seconds of sim time: a free agent drives away from a parked robot's sensor; central tracks it,
sends that robot a Follow, and the robot then closes on it toward d_trail. Judged from the
sim's Truth (true poses), not from the command's echo. The 120 s follow test runs in one
process: tests/sim/test_follow_batch.py."""

from __future__ import annotations

import math
import threading
from pathlib import Path
from typing import Any

import msgspec
import pytest
import zenoh

from messages.command import Command, Follow
from messages.keys import Keys
from messages.sim import Truth
from messages.transport import client_config
from sim.launcher import free_port
from tests.integration.conftest import Processes, wait_until

pytestmark = pytest.mark.integration

D_TRAIL_M = 1.0
WATCH_S = 6.0  # sim seconds after the Follow
SCENARIO = f"""
name = "follow-process"
seed = 3
[map]
width_m = 10.0
height_m = 4.0
[[vehicles]]
id = 1
x_m = 1.0
y_m = 2.0
[[free_agents]]
id = "F1"
x_m = 3.0
y_m = 2.0
yaw_rad = 0.0
min_speed_mps = 0.15
max_speed_mps = 0.2
arc_turn_rate_radps = 0.0
[detection.ground]
range_m = 4.0
fov_deg = 90.0
noise_std_m = 0.02
[follow]
d_trail_m = {D_TRAIL_M}
k_hd_per_s = 0.5
k_hphi_mps_per_rad = 0.1
d0_m = 0.5
k_obst = 0.02
[success]
time_limit_s = 60.0
"""


def test_the_robot_sent_to_follow_closes_on_the_free_agent(
    processes: Processes, tmp_path: Path
) -> None:
    scenario = tmp_path / "follow.toml"
    scenario.write_text(SCENARIO)
    endpoint, fleet = f"tcp/127.0.0.1:{free_port()}", "follow"
    common = ["--connect", endpoint, "--fleet", fleet]
    processes.start("router", "-m", "central.router", "--listen", endpoint, "--fleet", fleet)
    processes.start("sim", "-m", "sim", str(scenario), *common)
    processes.start("central", "-m", "central", "--scenario", str(scenario), *common)
    processes.start("agent1", "-m", "agent", "--id", "1", *common)
    keys, lock = Keys(fleet), threading.Lock()
    follows: list[Follow] = []
    truths: list[Truth] = []
    commands, truth_decoder = msgspec.msgpack.Decoder(Command), msgspec.msgpack.Decoder(Truth)

    def on_command(sample: zenoh.Sample) -> None:
        command: Any = commands.decode(sample.payload.to_bytes())
        if isinstance(command, Follow):
            with lock:
                follows.append(command)

    def on_truth(sample: zenoh.Sample) -> None:
        with lock:
            truths.append(truth_decoder.decode(sample.payload.to_bytes()))

    with zenoh.open(client_config([endpoint])) as session:
        session.declare_subscriber(keys.command(1), on_command)
        session.declare_subscriber(keys.truth, on_truth)
        wait_until(lambda: follows, 150, "central's Follow")
        with lock:
            sent_ns = follows[0].header.stamp_ns
        wait_until(
            lambda: truths and truths[-1].sim_time_ns >= sent_ns + WATCH_S * 1e9,
            150,
            f"{WATCH_S} s of sim time after the Follow",
        )
        with lock:
            seen = list(truths)
    assert follows[0].target_id == "F1" and follows[0].vehicle_id == 1

    def distance(truth: Truth) -> float:
        (robot,), (agent,) = truth.vehicles, truth.free_agents
        return math.dist((robot.x_m, robot.y_m), (agent.x_m, agent.y_m))

    at_follow = min(seen, key=lambda t: abs(t.sim_time_ns - sent_ns))
    last = seen[-1]
    start_d, end_d = distance(at_follow), distance(last)
    print(f"follow over processes: D {start_d:.2f} m at the Follow, {end_d:.2f} m {WATCH_S} s on")
    # D starts near 2 m; the law closes the error at up to 0.45 - 0.2 = 0.25 m/s (the wheel
    # limit less the target's top speed) until the error decays as exp(-0.5 t): after 6 s
    # D is within 0.25 m of d_trail even in the slowest case allowed here
    assert start_d > 1.6
    assert abs(end_d - D_TRAIL_M) < 0.25, (start_d, end_d)
    (robot_then,), (robot_now,) = at_follow.vehicles, last.vehicles
    assert robot_now.x_m - robot_then.x_m > 1.0  # it drove after the agent (along +x)
    assert last.collisions == 0 and last.vehicle_contact_count == 0
