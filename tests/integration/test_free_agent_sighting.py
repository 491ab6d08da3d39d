"""Issue 12, item 1, across real processes (router, sim, central, agent; lockstep): a free
agent driving into a parked vehicle's detection sensor is reported on the bus by that
vehicle's agent, and the overhead camera shows it from that sighting on, not before."""

from __future__ import annotations

import math
import threading
from pathlib import Path
from typing import Any

import msgspec
import pytest
import zenoh

from messages.keys import Keys
from messages.sightings import Sightings
from messages.sim import CameraFrame, Truth
from messages.transport import client_config
from sim.launcher import free_port
from tests.integration.conftest import Processes, wait_until

pytestmark = pytest.mark.integration

RANGE_M = 2.0
SCENARIO = f"""
name = "free-sighting"
seed = 5
[map]
width_m = 8.0
height_m = 4.0
[[vehicles]]
id = 1
x_m = 1.0
y_m = 2.0
[[free_agents]]
id = "F1"
x_m = 5.0
y_m = 2.0
yaw_rad = 3.14159
appear_at_s = 0.5
min_speed_mps = 0.4
max_speed_mps = 0.5
arc_turn_rate_radps = 0.0
[detection.ground]
range_m = {RANGE_M}
fov_deg = 90.0
noise_std_m = 0.02
[success]
time_limit_s = 60.0
"""


def test_a_free_agent_in_sight_is_reported_by_the_agent_then_shown_by_the_camera(
    processes: Processes, tmp_path: Path
) -> None:
    scenario = tmp_path / "free.toml"
    scenario.write_text(SCENARIO)
    endpoint, fleet = f"tcp/127.0.0.1:{free_port()}", "free"
    common = ["--connect", endpoint, "--fleet", fleet]
    processes.start("router", "-m", "central.router", "--listen", endpoint, "--fleet", fleet)
    processes.start("sim", "-m", "sim", str(scenario), *common)
    processes.start("central", "-m", "central", "--scenario", str(scenario), *common)
    processes.start("agent1", "-m", "agent", "--id", "1", *common)
    keys, lock = Keys(fleet), threading.Lock()
    got: dict[type, list[Any]] = {Sightings: [], CameraFrame: [], Truth: []}

    def listen(kind: type) -> Any:
        decoder = msgspec.msgpack.Decoder(kind)

        def on_sample(sample: zenoh.Sample) -> None:
            with lock:
                got[kind].append(decoder.decode(sample.payload.to_bytes()))

        return on_sample

    with zenoh.open(client_config([endpoint])) as session:
        session.declare_subscriber(keys.sightings_all, listen(Sightings))
        session.declare_subscriber(keys.camera, listen(CameraFrame))
        session.declare_subscriber(keys.truth, listen(Truth))
        wait_until(lambda: got[Sightings], 150, "the agent's first Sightings")
        with lock:
            first = got[Sightings][0]
        # frames are taken with the sensor's reading: the one at the first sighting's stamp
        # must show F1; wait until it and a few after it have come
        wait_until(
            lambda: sum(f.capture_ns >= first.header.stamp_ns for f in got[CameraFrame]) > 5,
            60,
            "camera frames after the first sighting",
        )
        with lock:
            frames, truths = list(got[CameraFrame]), list(got[Truth])
    assert first.header.sender == "agent/1" and first.vehicle_id == 1
    (sighting,) = first.sightings
    assert sighting.target_id == "F1" and sighting.stamp_ns == first.header.stamp_ns
    # where it was then (the truth of that tick), and that it was in the sensor's range
    truth = next(t for t in truths if t.sim_time_ns == first.header.stamp_ns)
    (agent,) = truth.free_agents
    assert agent.spotted and math.dist((agent.x_m, agent.y_m), (1.0, 2.0)) <= RANGE_M
    # 6 noise std (0.02 m per axis): P(Rayleigh > 6 sigma) = 1.5e-8
    assert math.dist((sighting.x_m, sighting.y_m), (agent.x_m, agent.y_m)) <= 6 * 0.02
    # the previous reading (one camera period before) was out of range: first really first
    earlier = [t for t in truths if t.sim_time_ns < first.header.stamp_ns and t.free_agents]
    assert earlier and not earlier[-1].free_agents[0].spotted

    def shows_f1(frame: CameraFrame) -> bool:
        return any(f.object_kind == "free_agent" and f.object_id == "F1" for f in frame.fixes)

    before = [f for f in frames if f.capture_ns < first.header.stamp_ns]
    after = [f for f in frames if f.capture_ns >= first.header.stamp_ns]
    assert before and not any(shows_f1(f) for f in before)
    # the camera misses an object with camera_dropout (2 %) per frame: >= 5 of 6 frames here
    assert sum(shows_f1(f) for f in after) >= len(after) - 1
