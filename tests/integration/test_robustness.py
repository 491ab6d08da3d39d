"""Garbage and wrong-type messages on every topic each process subscribes to.

Every process must keep running and working, and its rejection counter must rise.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import msgspec
import pytest
import zenoh

from messages.central import CentralStatus
from messages.codec import encode
from messages.command import Hold
from messages.diag import Diagnostics
from messages.header import Header
from messages.keys import Keys
from messages.sim import Clock, Truth
from messages.transport import client_config, query_one
from messages.vehicle import Mode
from sim.launcher import free_port
from tests.integration.conftest import DEFAULT_SCENARIO, ROOT, Processes, wait_until

pytestmark = pytest.mark.integration
H = Header(stamp_ns=0, sender="test/0", seq=0)
GARBAGE = [b"", b"\x00\x01\x02 not msgpack", b"\xc1", encode([1, 2, 3]), encode({"header": "x"})]
# well-formed messages of a type that no subscribed key carries
WRONG_TYPE = [
    encode(Clock(header=H, tick=1, sim_time_ns=1, dt_ns=1, lockstep=True)),
    encode(Diagnostics(header=H, role="x", process_id="0", pid=1, received={}, rejected={})),
]


def test_every_process_survives_bad_input(processes: Processes, tmp_path: Path) -> None:
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    fleet = "robust"
    keys = Keys(fleet)
    common = ["--connect", endpoint, "--fleet", fleet]
    scenario = str(DEFAULT_SCENARIO)
    processes.start("router", "-m", "central.router", "--listen", endpoint, "--fleet", fleet)
    sim = processes.start("sim", "-m", "sim", scenario, "--realtime", *common)
    central = processes.start("central", "-m", "central", "--scenario", scenario, *common)
    agents = [
        processes.start(f"agent{i}", "-m", "agent", "--id", str(i), *common) for i in range(1, 5)
    ]  # agents fetch the scenario from the sim's queryable
    subscribed = {
        ("sim", "0"): [keys.actuation(1)],
        ("central", "0"): [keys.camera, keys.state(1), keys.bid(1)],
        ("agent", "1"): [keys.sensors(1), keys.camera, keys.command(1), keys.bid_request],
    }
    with zenoh.open(client_config([endpoint])) as session:

        def diag(role: str, pid: str) -> Diagnostics | None:
            return query_one(session, keys.diag(role, pid), Diagnostics, 1.0)

        for role, pid in subscribed:
            wait_until(lambda r=role, p=pid: diag(r, p), 60, f"{role}/{pid} diagnostics")
        truths: list[Truth] = []
        decode_truth = msgspec.msgpack.Decoder(Truth).decode
        session.declare_subscriber(
            keys.truth, lambda sample: truths.append(decode_truth(sample.payload.to_bytes()))
        )
        wait_until(lambda: len(truths) > 5, 60, "the sim to tick")
        before = {k: diag(*k) for k in subscribed}
        for targets in subscribed.values():
            for key in targets:
                for payload in GARBAGE + WRONG_TYPE:
                    session.put(key, payload)
        # a well-formed command for another vehicle on vehicle 1's key is also not accepted
        session.put(keys.command(1), encode(Hold(header=H, vehicle_id=2, command_id=99)))
        time.sleep(1.0)
        tick_after_garbage = truths[-1].tick
        for (role, pid), targets in subscribed.items():
            after = diag(role, pid)
            assert after is not None, f"{role}/{pid} stopped answering"
            for key in targets:
                rose = after.rejected.get(key, 0) - before[(role, pid)].rejected.get(key, 0)
                assert rose >= len(GARBAGE + WRONG_TYPE), (role, key, after.rejected)
        wait_until(lambda: truths[-1].tick > tick_after_garbage + 10, 30, "the sim to go on")
        status = query_one(session, keys.central_status, CentralStatus, 2.0)
        assert status is not None and {v.vehicle_id for v in status.vehicles} == {1, 2, 3, 4}
        assert all(v.alive for v in status.vehicles)
        assert next(v for v in status.vehicles if v.vehicle_id == 1).mode != Mode.HOLDING
    for process in [sim, central, *agents]:
        assert process.poll() is None, "a process died of bad input"
    _check_status_cli(endpoint, fleet)
    _check_operator_commands(endpoint, fleet)
    _check_lost_vehicle_in_status(endpoint, fleet, agents[2])


def _swarm(endpoint: str, fleet: str, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "central.cli", *args, "--connect", endpoint, "--fleet", fleet],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )


def _check_lost_vehicle_in_status(
    endpoint: str, fleet: str, agent3: subprocess.Popen[bytes]
) -> None:
    """Vehicle 3, given a point to go to, loses its agent (kill -9): `swarm status`'s tables
    show it lost and print central's warning that its target was taken back."""
    sent = _swarm(endpoint, fleet, "goto", "--vehicle", "3", "10.2", "7.0", "--id", "far")
    assert sent.returncode == 0, sent.stderr

    def vehicle3() -> dict:
        status = json.loads(_swarm(endpoint, fleet, "status", "--json").stdout)
        return next(v for v in status["vehicles"] if v["vehicle_id"] == 3) | status

    wait_until(lambda: vehicle3()["task_id"], 30, "vehicle 3 to have a task")
    agent3.kill()
    agent3.wait(timeout=10)
    # central waits out a vanished token (5 s, central/liveliness.py: a router restart drops
    # every token at once) before it takes the target back and says so
    warned = wait_until(
        lambda: [w for w in vehicle3()["warnings"] if "vehicle 3:" in w and "reassigned" in w],
        30,
        "a warning that its target was taken back",
    )
    table = _swarm(endpoint, fleet, "status")
    assert table.returncode == 0, table.stderr
    row = next(line for line in table.stdout.splitlines() if line.split()[1:2] == ["3"])
    assert " lost " in row and " ok " not in row
    assert str(warned[0]) in table.stdout  # type: ignore[index]


def _check_operator_commands(endpoint: str, fleet: str) -> None:
    """`swarm fault inject/list` and `swarm mode` against the running swarm."""
    connection = ["--connect", endpoint, "--fleet", fleet]

    def swarm(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "central.cli", *args, *connection],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )

    injected = swarm(
        "fault", "inject", "camera_bias", "--vehicle", "2", "--dx", "0.05", "--duration", "1"
    )
    assert injected.returncode == 0 and "injected camera_bias into vehicle 2" in injected.stdout
    # the sim refuses what it cannot do and says why; the CLI reports it (exit 2)
    unknown = swarm("fault", "inject", "wheel_blocked", "--vehicle", "9")
    assert unknown.returncode == 2
    assert "the sim refused it: vehicle 9 does not exist (the vehicles are 1, 2, 3, 4)" in (
        unknown.stderr
    )
    away = swarm("fault", "inject", "kidnap", "--vehicle", "1", "--dx", "50")  # map: 10.8 m
    assert away.returncode == 2 and "off the 10.8 x 7.6 m map" in away.stderr, away.stderr
    listing = swarm("fault", "list")
    assert listing.returncode == 0 and "camera_bias" in listing.stdout
    assert "refused: kidnap for vehicle 1" in listing.stdout
    assert "kidnap" not in listing.stdout.split("refused:")[0]  # not among the faults
    switched = swarm("mode", "auction", "--objective", "minmax")
    assert switched.returncode == 0, switched.stderr
    status = json.loads(swarm("status", "--json").stdout)
    assert (status["mode"], status["objective"]) == ("auction", "minmax")
    # the reaction to free agents alone: the coordination stays; zones need surveillance
    reacting = swarm("mode", "--reaction", "none")
    assert reacting.returncode == 0 and "reaction none" in reacting.stdout, reacting.stderr
    status = json.loads(swarm("status", "--json").stdout)
    assert (status["mode"], status["objective"], status["reaction"]) == (
        "auction",
        "minmax",
        "none",
    )
    zones = swarm("mode", "--reaction", "zones")
    assert zones.returncode == 1 and "needs [central] surveillance = true" in zones.stderr


def _check_status_cli(endpoint: str, fleet: str) -> None:
    """`swarm status` against the running swarm, as JSON and as tables."""
    base = [sys.executable, "-m", "central.cli", "status", "--connect", endpoint, "--fleet", fleet]
    result = subprocess.run([*base, "--json"], cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert result.returncode == 0, result.stderr
    status = json.loads(result.stdout)
    assert sorted(v["vehicle_id"] for v in status["vehicles"]) == [1, 2, 3, 4]
    table = subprocess.run(base, cwd=ROOT, capture_output=True, text=True, timeout=30)
    assert table.returncode == 0 and "vehicles" in table.stdout and "targets" in table.stdout
    wrong = subprocess.run(
        [*base[:-1], "nobody"], cwd=ROOT, capture_output=True, text=True, timeout=30
    )
    assert wrong.returncode == 1 and "did not answer" in wrong.stderr
