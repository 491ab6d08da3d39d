"""`swarm up` leaves no child behind: not on SIGTERM, SIGINT, nor SIGKILL of the launcher."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.integration.conftest import ROOT, alive, children_of, wait_until

pytestmark = pytest.mark.integration
EXPECTED_CHILDREN = 7  # router, sim, central, 4 agents


def _start_up(
    runs: Path, processes_started: list[subprocess.Popen[bytes]]
) -> subprocess.Popen[bytes]:
    launcher = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "central.cli",
            "up",
            "--realtime",
            "--quiet",
            "--runs-dir",
            str(runs),
        ],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    processes_started.append(launcher)
    return launcher


@pytest.fixture
def started() -> Iterator[list[subprocess.Popen[bytes]]]:
    launched: list[subprocess.Popen[bytes]] = []
    yield launched
    for process in launched:
        try:  # the launcher leads its own session: this reaches any child it left
            os.killpg(process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        process.wait()


def _running_children(launcher: subprocess.Popen[bytes], runs: Path) -> list[int]:
    wait_until(lambda: list(runs.glob("*/connection.json")), 30, "the run folder")
    pids = wait_until(
        lambda: (lambda c: c if len(c) >= EXPECTED_CHILDREN else None)(children_of(launcher.pid)),
        30,
        "every child process",
    )
    assert isinstance(pids, list)
    info = json.loads(next(runs.glob("*/connection.json")).read_text())
    assert info["launcher_pid"] == launcher.pid
    return pids


@pytest.mark.parametrize(
    "how", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL], ids=["sigterm", "sigint", "sigkill"]
)
def test_no_child_outlives_the_launcher(
    how: signal.Signals, tmp_path: Path, started: list[subprocess.Popen[bytes]]
) -> None:
    launcher = _start_up(tmp_path, started)
    children = _running_children(launcher, tmp_path)
    launcher.send_signal(how)
    launcher.wait(timeout=30)
    wait_until(lambda: not any(alive(pid) for pid in children), 20, "children to exit")
    if how != signal.SIGKILL:
        assert launcher.returncode != 0  # interrupted is not success
        assert list(tmp_path.glob("*/summary.json")), "an interrupted run still writes its summary"
