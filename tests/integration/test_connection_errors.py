"""A connection that cannot be made is one line on stderr naming the endpoint: no traceback,
no path into the Zenoh library's sources. No router runs in these tests, but in the last two
(a process that asks a sim for its scenario: it waits for one, or says there is none)."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import msgspec
import pytest
import zenoh

from messages.keys import Keys
from messages.transport import client_config
from sim.children import wait_for_port
from sim.launcher import free_port
from tests.integration.conftest import (  # noqa: F401 - processes is a fixture
    DEFAULT_SCENARIO,
    ROOT,
    Processes,
    processes,
    wait_until,
)

pytestmark = pytest.mark.integration


def _swarm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "central.cli", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )


def _one_clean_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr and ".rs:" not in stderr and ".cargo" not in stderr
    return lines[0]


@pytest.fixture
def held_port() -> Iterator[int]:
    """A port of 127.0.0.1 held by another program (this test) for the test's duration."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        yield int(sock.getsockname()[1])


@pytest.mark.parametrize(
    "command",
    [["status"], ["mode", "auto"], ["fault", "list"], ["central"]],
    ids=lambda c: c[0],
)
def test_no_router_is_one_line_naming_the_endpoint(command: list[str]) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"  # nothing listens there
    result = _swarm(*command, "--connect", endpoint, "--connect-timeout-s", "0.5")
    assert result.returncode == 3
    line = _one_clean_line(result.stderr)
    assert line == f"swarm {command[0]}: cannot reach a Zenoh router at {endpoint}: " + (
        "no router answered within 0.5 s"
    )


def test_an_endpoint_without_a_port_is_refused_before_connecting() -> None:
    result = _swarm("status", "--connect", "tcp/127.0.0.1", "--connect-timeout-s", "0.5")
    assert result.returncode == 2  # bad input, said by argparse: no wait for a router
    assert "'tcp/127.0.0.1' names no port" in result.stderr.strip().splitlines()[-1]


def test_a_host_that_does_not_resolve_is_one_line() -> None:
    endpoint = "tcp/host.invalid:7447"  # RFC 2606: .invalid never resolves
    result = _swarm("status", "--connect", endpoint, "--connect-timeout-s", "0.5")
    assert result.returncode == 3
    assert f"cannot reach a Zenoh router at {endpoint}: " in _one_clean_line(result.stderr)


def test_swarm_up_on_a_held_port_refuses_before_any_run(tmp_path: Path, held_port: int) -> None:
    runs = tmp_path / "runs"
    result = _swarm("up", str(DEFAULT_SCENARIO), "--port", str(held_port), "--runs-dir", str(runs))
    assert result.returncode == 2
    line = _one_clean_line(result.stderr)
    assert f"port {held_port} on 127.0.0.1 is in use by another program" in line
    assert not runs.exists() or list(runs.iterdir()) == []  # no run folder, no runs/latest


def test_the_router_on_a_held_port_is_one_line(held_port: int) -> None:
    endpoint = f"tcp/127.0.0.1:{held_port}"
    result = _swarm("router", "--listen", endpoint)
    assert result.returncode == 3
    assert "Address already in use" in _one_clean_line(result.stderr)


def test_a_process_started_before_the_sim_waits_for_its_scenario(
    processes: Processes,  # noqa: F811 - the fixture
) -> None:
    """No --scenario: the agent asks the sim for it until --connect-timeout-s. A query that
    no queryable matches ends at once, so an agent asking once, before the sim had declared
    its queryable, gave up in milliseconds (seen under load: the sim still importing)."""
    port = free_port()
    endpoint, fleet = f"tcp/127.0.0.1:{port}", "early"
    common = ["--connect", endpoint, "--fleet", fleet]
    processes.start("router", "-m", "central.router", "--listen", endpoint, "--fleet", fleet)
    assert wait_for_port(port, 30.0), processes.log("router")
    timeout = ["--connect-timeout-s", "30"]
    agent = processes.start("agent1", "-m", "agent", "--id", "1", *common, *timeout)
    with zenoh.open(client_config([endpoint])) as session:
        key = Keys(fleet).alive("agent", 1)

        def token_up() -> bool:
            return any(r.ok is not None for r in session.liveliness().get(key, timeout=1.0))

        time.sleep(3.0)  # the agent has asked, and nobody answered yet
        assert agent.poll() is None, processes.log("agent1")
        text = msgspec.msgpack.encode(DEFAULT_SCENARIO.read_bytes())  # as the sim serves it
        queryable = session.declare_queryable(
            Keys(fleet).scenario, lambda query: query.reply(Keys(fleet).scenario, text)
        )
        try:
            wait_until(token_up, 60, "the agent up on the scenario it was answered")
        finally:
            queryable.undeclare()


def test_no_sim_to_ask_is_one_line_after_the_timeout(
    processes: Processes,  # noqa: F811 - the fixture
) -> None:
    """A router but no sim: after --connect-timeout-s the agent exits 2, with one line."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    processes.start("router", "-m", "central.router", "--listen", endpoint)
    assert wait_for_port(port, 30.0), processes.log("router")
    result = _swarm("agent", "--id", "1", "--connect", endpoint, "--connect-timeout-s", "2")
    assert result.returncode == 2
    line = _one_clean_line(result.stderr)
    assert "no scenario file given and no simulator answered" in line and "in 2 s" in line
