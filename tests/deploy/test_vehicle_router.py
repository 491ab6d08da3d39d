"""deploy/zenohd-vehicle.json5 meshes a vehicle's router with the ground router.

Two real routers on 127.0.0.1 (the embedded `swarm router`, which loads the same file as
zenohd): the ground one, and the vehicle one from the shipped file with its ground endpoint
pointed at it (what install.sh --ground does) and its loopback listener moved to a free port.
A client of the vehicle router (the agent's place) publishes; a client of the ground router
(central's place) must receive it, and the other way round. The vehicle router is started
first, so it also shows that the vehicle keeps retrying a ground router that is not up yet.
"""

from __future__ import annotations

import queue
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from messages.transport import client_config
from tests.agent.test_check import free_port

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "deploy" / "zenohd-vehicle.json5"


def start_router(*args: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "central.router", *args],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )


@pytest.fixture
def routers(tmp_path: Path) -> Iterator[tuple[int, int]]:
    ground, vehicle = free_port(), free_port()
    text = SHIPPED.read_text().replace("tcp/192.0.2.10:7447", f"tcp/127.0.0.1:{ground}")
    assert f"127.0.0.1:{ground}" in text  # the placeholder install.sh replaces is there
    config = tmp_path / "zenohd-vehicle.json5"
    config.write_text(text)
    started = [start_router("--config", str(config), "--listen", f"tcp/127.0.0.1:{vehicle}")]
    time.sleep(1.5)  # the ground router comes up later: the vehicle must keep retrying
    started.append(start_router("--listen", f"tcp/127.0.0.1:{ground}"))
    try:
        yield ground, vehicle
    finally:
        for process in started:
            process.terminate()
            process.wait(timeout=10)


def relays(source_port: int, sink_port: int, key: str) -> bool:
    """A put on a client of one router reaches a subscriber on a client of the other within
    the bound (the vehicle's first retry is after 1 s, then at most every 4 s: 15 s is ample)."""
    got: queue.SimpleQueue[bytes] = queue.SimpleQueue()
    with (
        zenoh.open(client_config([f"tcp/127.0.0.1:{sink_port}"])) as sink,
        zenoh.open(client_config([f"tcp/127.0.0.1:{source_port}"])) as source,
    ):
        subscriber = sink.declare_subscriber(key, lambda s: got.put(s.payload.to_bytes()))
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline:
            source.put(key, b"hello")
            try:
                return got.get(timeout=0.3) == b"hello"
            except queue.Empty:
                continue
        subscriber.undeclare()
    return False


def test_vehicle_router_meshes_with_the_ground(routers) -> None:
    ground, vehicle = routers
    assert relays(vehicle, ground, "zs/meshtest/vehicle/1/state")  # agent -> central
    assert relays(ground, vehicle, "zs/meshtest/vehicle/1/command")  # central -> agent
