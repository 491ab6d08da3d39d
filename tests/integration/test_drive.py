"""`swarm drive` across real processes (issue 13, item 1), judged by the sim's ground truth
(real-time sim: the keys come on the wall clock), never by the command's echo:

`swarm drive 1` runs on a pty, as on an operator's terminal, and is fed the key w. Central
takes the vehicle's target back and gives it no other while it is driven; the vehicle truly
drives along its heading by what speed x time predicts; once the keys stop, the vehicle's
dead-man brings it to rest and it stays still; q quits with a hold; `swarm release 1` gives
it back to the pool and it takes its target again and drives off to it.
"""

from __future__ import annotations

import math
import os
import pty
import time
from pathlib import Path

import msgspec
import pytest
import zenoh

from agent.pipeline.estimate import RADIUS_CONFIDENT
from messages.central import CentralStatus
from messages.operator import ManualControl
from messages.transport import client_config, query_one
from messages.vehicle import Mode, VehicleState
from sim.launcher import free_port
from tests.integration.conftest import Processes, wait_until
from tests.integration.test_operator import SETTLE_S, STILL_FOR_S, STILL_M, Swarm

pytestmark = pytest.mark.integration

SCENARIO = """
name = "drive"
seed = 4
[map]
width_m = 5.0
height_m = 3.5
[[vehicles]]
id = 1
x_m = 0.8
y_m = 1.0
yaw_rad = 0.0
[[targets]]
id = "A"
x_m = 4.0
y_m = 2.9
[central]
mode = "closest"
[success]
time_limit_s = 300.0
"""
SPEED_MPS, DEADMAN_S = 0.2, 0.5  # swarm drive's --speed-mps, --deadman-s
KEYS_FED, KEY_PERIOD_S = 30, 0.1  # w, as a held key repeats: 3 s of keys
TICK_S = 0.05  # the sim's tick (sim/config.py dt_s): the agent heeds a setpoint at its next
AXLE_M = 0.15  # the robot's axle (messages/scenario.py default)


class Manuals:
    """Each ManualControl the CLI sends, with the sim time (s) of the newest truth when it
    came: it reaches the agent through the same router at about the same time."""

    def __init__(self, session: zenoh.Session, run: Swarm) -> None:
        self.heard_s: list[float] = []
        decoder = msgspec.msgpack.Decoder(ManualControl)

        def on_sample(sample: zenoh.Sample) -> None:
            decoder.decode(sample.payload.to_bytes())
            self.heard_s.append(run.now_s())

        session.declare_subscriber(run.keys.manual(1), on_sample)


def test_drive_moves_the_vehicle_and_the_deadman_holds_it(
    processes: Processes, tmp_path: Path
) -> None:
    scenario = tmp_path / "drive.toml"
    scenario.write_text(SCENARIO)
    endpoint, fleet = f"tcp/127.0.0.1:{free_port()}", "drive"
    common = ["--connect", endpoint, "--fleet", fleet]
    processes.start("router", "-m", "central.router", "--listen", endpoint, "--fleet", fleet)
    processes.start("sim", "-m", "sim", str(scenario), "--realtime", *common)
    processes.start("central", "-m", "central", "--scenario", str(scenario), *common)
    processes.start("agent1", "-m", "agent", "--id", "1", *common)
    with zenoh.open(client_config([endpoint])) as session:
        run = Swarm(session, fleet, common)
        states: list[VehicleState] = []
        state_decoder = msgspec.msgpack.Decoder(VehicleState)
        session.declare_subscriber(
            run.keys.state(1), lambda s: states.append(state_decoder.decode(s.payload.to_bytes()))
        )
        manuals = Manuals(session, run)
        wait_until(lambda: run.truths, 120, "the sim's first tick")
        wait_until(lambda: run.unit_of("A") == 1, 30, "A assigned to vehicle 1")

        # swarm drive on a terminal (a pty): central confirms, the vehicle holds for a key
        terminal, tty_side = pty.openpty()
        drive_args = ["drive", "1", "--speed-mps", str(SPEED_MPS), "--deadman-s", str(DEADMAN_S)]
        drive = processes.start("drive", "-m", "central.cli", *drive_args, *common, stdin=tty_side)
        os.close(tty_side)
        wait_until(lambda: "driven by hand" in processes.log("drive"), 30, "drive confirmed")
        status = query_one(session, run.keys.central_status, CentralStatus, 2.0)
        assert status is not None
        (entry,) = [v for v in status.vehicles if v.vehicle_id == 1]
        assert entry.operator == "drive" and entry.mode is Mode.DRIVEN
        assert run.unit_of("A") == 0  # its target went back to the pool, to nobody
        assert run.still(1) < STILL_M  # no key yet: it holds
        start, yaw = run.pose(1), next(p.yaw_rad for p in run.truths[-1].vehicles)

        for _ in range(KEYS_FED):  # w held down
            os.write(terminal, b"w")
            time.sleep(KEY_PERIOD_S)
        # the CLI sends for DEADMAN_S after the last key, then nothing; the agent holds
        # DEADMAN_S after the last setpoint it heard (next tick), and the motors settle
        quiet_s = DEADMAN_S + TICK_S + SETTLE_S
        wait_until(
            lambda: manuals.heard_s and run.now_s() - manuals.heard_s[-1] > quiet_s,
            30,
            "the keys' setpoints to end and the vehicle to settle",
        )
        rest = run.pose(1)
        run.sim_wait(STILL_FOR_S)
        assert math.dist(rest, run.pose(1)) < STILL_M  # the dead-man holds it still
        held = [s for s in states if s.header.stamp_ns / 1e9 > manuals.heard_s[-1] + quiet_s]
        assert held and all(s.mode is Mode.DRIVEN and s.manual_hold for s in held)

        # along its heading by speed x (setpoints' span + the dead-man's time): the ramps at
        # the start and at the stop each take at most SETTLE_S, and each end of the span is
        # heard up to a tick early or late by the agent and by this test's truth
        along = (rest[0] - start[0]) * math.cos(yaw) + (rest[1] - start[1]) * math.sin(yaw)
        aside = -(rest[0] - start[0]) * math.sin(yaw) + (rest[1] - start[1]) * math.cos(yaw)
        driven_s = manuals.heard_s[-1] - manuals.heard_s[0] + DEADMAN_S
        slack_m = SPEED_MPS * (SETTLE_S + 4 * TICK_S)
        print(f"drive: {along:.3f} m along (speed x time {SPEED_MPS * driven_s:.3f} m), "
              f"{aside:+.3f} m aside, {math.dist(rest, run.pose(1)) * 1e3:.3f} mm after rest")
        assert along == pytest.approx(SPEED_MPS * driven_s, abs=slack_m)
        # straight, open loop on the wheel radii (tests/agent/test_manual.py): the nominal ones
        # until learned, then each within two of its confident std: a curvature of at most
        # 4 x RADIUS_CONFIDENT over the axle
        length_m = SPEED_MPS * driven_s + slack_m
        assert abs(aside) < 4 * RADIUS_CONFIDENT / AXLE_M * length_m**2 / 2
        driven = [s for s in states if s.mode is Mode.DRIVEN]
        assert driven and all(s.task_id == "" for s in driven)  # no target while driven
        assert run.unit_of("A") == 0

        # q: the CLI quits with a hold; release: back in the pool, it takes A and drives off
        os.write(terminal, b"q")
        assert drive.wait(timeout=30) == 0, processes.log("drive")
        assert "holding" in processes.log("drive")
        os.close(terminal)
        run.swarm("release", "1")
        wait_until(lambda: run.unit_of("A") == 1, 30, "A assigned to vehicle 1 again")
        run.under_way(1, rest, "vehicle 1 to A")
        last = run.truths[-1]
        assert last.vehicle_contact_count == 0 and last.collisions == 0
