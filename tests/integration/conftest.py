"""Fixtures for tests that start real processes and a real Zenoh router on 127.0.0.1.

Every child is started in a process group of its own and killed in a finalizer, so a failing
test never leaves a process behind.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_SCENARIO = ROOT / "sim" / "scenarios" / "city_blocks.toml"


class Processes:
    """Starts `python -m MODULE ...` children and guarantees they are gone at the end."""

    def __init__(self, log_dir: Path) -> None:
        self.log_dir = log_dir
        self.started: list[subprocess.Popen[bytes]] = []

    def start(
        self, name: str, *args: str, stdin: int = subprocess.DEVNULL
    ) -> subprocess.Popen[bytes]:
        """stdin: the child's (a file descriptor, e.g. a pty's; default none)."""
        log = open(self.log_dir / f"{name}.log", "wb")  # noqa: SIM115 - child owns it
        process = subprocess.Popen(
            [sys.executable, *args],
            cwd=ROOT,
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=stdin,
            start_new_session=True,
            env=os.environ | {"PYTHONUNBUFFERED": "1"},
        )
        log.close()
        self.started.append(process)
        return process

    def log(self, name: str) -> str:
        return (self.log_dir / f"{name}.log").read_text(errors="replace")

    def cleanup(self) -> None:
        for process in self.started:
            if process.poll() is None:
                try:
                    os.killpg(process.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + 10
        for process in self.started:
            try:
                process.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()


@pytest.fixture
def processes(tmp_path: Path) -> Iterator[Processes]:
    procs = Processes(tmp_path)
    try:
        yield procs
    finally:
        procs.cleanup()


def wait_until(condition: Callable[[], object], timeout_s: float, what: str) -> object:
    """Poll `condition` until it returns something truthy; fail the test with `what` if not."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.1)
    pytest.fail(f"timed out after {timeout_s} s waiting for {what}")


def read_summary(run_dir: Path) -> dict[str, Any]:
    return json.loads((run_dir / "summary.json").read_text())


# summary.json's fields measured on the wall clock (or naming the run's folder): all the
# rest must repeat exactly in a lockstep run of one scenario and seed (issue 11)
WALL_CLOCK_FIELDS = ("run_dir", "realtime", "restarts")


def sim_time_part(summary: dict[str, Any]) -> dict[str, Any]:
    """A summary without its wall-clock fields."""
    return {k: v for k, v in summary.items() if k not in WALL_CLOCK_FIELDS}


def run_up(scenario: Path, runs: Path, *extra: str) -> tuple[int, str, dict[str, Any]]:
    """`swarm up SCENARIO --quiet` to the end: (exit code, stdout, the run's summary)."""
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "central.cli",
            "up",
            str(scenario),
            "--quiet",
            "--runs-dir",
            str(runs),
            *extra,
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        start_new_session=True,
    )
    run_dirs = [p for p in runs.iterdir() if p.is_dir() and not p.is_symlink()]
    assert len(run_dirs) == 1, result.stdout[-3000:] + result.stderr[-3000:]
    return result.returncode, result.stdout, read_summary(run_dirs[0])


def children_of(pid: int) -> list[int]:
    """Live (non-zombie) processes whose parent is `pid`, from /proc."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"
