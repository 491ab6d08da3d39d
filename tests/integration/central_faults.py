"""Shared by the central-restart, freeze and determinism tests (one short instance each in
tests/integration, repeated in tests/campaign): run many_targets under `swarm up`, act on a
child mid-mission, and judge the run from the sim's truth (summary.json)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from tests.integration.conftest import ROOT, children_of, read_summary

SCENARIO = ROOT / "sim" / "scenarios" / "many_targets.toml"
LOG_TIME = re.compile(r"^(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d{3})")


def start_up(runs: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "central.cli",
            "up",
            str(SCENARIO),
            "--quiet",
            "--runs-dir",
            str(runs),
            *extra,
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )


def run_dir_of(runs: Path) -> Path | None:
    dirs = [p for p in runs.iterdir() if p.is_dir() and not p.is_symlink()] if runs.exists() else []
    return dirs[0] if dirs else None


def child_pid(launcher: int, module: str, vehicle: int | None = None) -> int | None:
    for pid in children_of(launcher):
        try:
            # NUL-separated, or one line of words (a child forked by sim/zygote.py, titled)
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").split()
        except OSError:
            continue
        words = [a.decode() for a in argv]
        if "-m" in words and words[words.index("-m") + 1] == module:
            if vehicle is None or (
                "--id" in words and words[words.index("--id") + 1] == str(vehicle)
            ):
                return pid
    return None


def reached_count(run_dir: Path) -> int:
    log = run_dir / "central.log"
    return log.read_text(errors="replace").count(" reached at ") if log.exists() else 0


def wait_for(condition: Any, timeout_s: float) -> Any:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    return None


def finish(launcher: subprocess.Popen[str], timeout_s: float = 240.0) -> tuple[int, str]:
    try:
        stdout, _ = launcher.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(launcher.pid, signal.SIGTERM)
        stdout, _ = launcher.communicate(timeout=30)
    return launcher.returncode, stdout


def stop(launcher: subprocess.Popen[str]) -> None:
    if launcher.poll() is None:
        os.killpg(launcher.pid, signal.SIGTERM)
        try:
            launcher.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(launcher.pid, signal.SIGKILL)


def double_visits(summary: dict[str, Any]) -> int:
    """Targets reached by more than one arrival (the sim's truth), and targets missing."""
    extra = sum(max(0, len(t["arrivals_s"]) - 1) for t in summary["targets"])
    return extra


def kill_central_mid_mission(runs: Path, after_reached: int = 3) -> dict[str, Any]:
    """SIGKILL central once `after_reached` targets are reached; `swarm up` restarts it from
    its journal. Returns the summary and the restart-to-full-service wall time (s): from the
    kill to the restarted central having settled (every vehicle heard again)."""
    launcher = start_up(runs)
    try:
        run_dir = wait_for(lambda: run_dir_of(runs), 30)
        assert run_dir is not None
        assert wait_for(lambda: reached_count(run_dir) >= after_reached, 150), "no progress"
        pid = child_pid(launcher.pid, "central")
        assert pid is not None
        os.kill(pid, signal.SIGKILL)
        killed_at = time.time()
        settled = wait_for(
            lambda: (
                "settled after the restart" in (run_dir / "central.log").read_text(errors="replace")
            ),
            60,
        )
        service_s = time.time() - killed_at if settled else float("nan")
        code, stdout = finish(launcher)
    finally:
        stop(launcher)
    return {
        "code": code,
        "stdout": stdout,
        "summary": read_summary(run_dir),
        "service_s": service_s,
        "log": (run_dir / "central.log").read_text(errors="replace"),
    }


def freeze_agent_mid_mission(runs: Path, freeze_s: float, vehicle: int = 3) -> dict[str, Any]:
    """SIGSTOP one agent for freeze_s of wall time once 2 targets are reached, then SIGCONT."""
    launcher = start_up(runs)
    try:
        run_dir = wait_for(lambda: run_dir_of(runs), 30)
        assert run_dir is not None
        assert wait_for(lambda: reached_count(run_dir) >= 2, 150), "no progress"
        pid = child_pid(launcher.pid, "agent", vehicle)
        assert pid is not None
        os.kill(pid, signal.SIGSTOP)
        time.sleep(freeze_s)
        os.kill(pid, signal.SIGCONT)
        code, stdout = finish(launcher)
    finally:
        stop(launcher)
    return {"code": code, "stdout": stdout, "summary": read_summary(run_dir)}
