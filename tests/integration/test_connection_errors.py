"""A connection that cannot be made is one line on stderr naming the endpoint: no traceback,
no path into the Zenoh library's sources. No router runs in these tests."""

from __future__ import annotations

import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from sim.launcher import free_port
from tests.integration.conftest import DEFAULT_SCENARIO, ROOT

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


def test_an_endpoint_zenoh_cannot_parse_is_one_line() -> None:
    result = _swarm("status", "--connect", "tcp/127.0.0.1", "--connect-timeout-s", "0.5")
    assert result.returncode == 3
    assert "cannot reach a Zenoh router at tcp/127.0.0.1: " in _one_clean_line(result.stderr)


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
