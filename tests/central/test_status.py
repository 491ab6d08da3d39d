"""`swarm status`'s tables: central's warnings are printed, a vehicle whose liveliness is gone
shows as lost; a run that has ended is said at once, with where its summary is."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from rich.console import Console

from central.status import main, render, run_ended
from messages.central import CentralStatus, VehicleEntry
from messages.header import Header
from messages.vehicle import HealthLevel, Mode

ROOT = Path(__file__).resolve().parents[2]


def _vehicle(vehicle_id: int, alive: bool) -> VehicleEntry:
    return VehicleEntry(
        vehicle_id=vehicle_id,
        alive=alive,
        x_m=1.0,
        y_m=2.0,
        yaw_rad=0.0,
        mode=Mode.IDLE,
        task_id="",
        health=HealthLevel.OK,  # what central last heard before the agent went
        last_seen_ns=0,
    )


def _rows(status: CentralStatus) -> str:
    console = Console(record=True, width=200)
    render(status, console)
    return console.export_text()


def test_warnings_and_lost_vehicles_are_in_the_tables() -> None:
    warning = "t=12.3 s: vehicle 2: its liveliness token is gone; targets ['T1'] reassigned"
    status = CentralStatus(
        header=Header(stamp_ns=12_300_000_000, sender="central/0", seq=0),
        vehicles=(_vehicle(1, True), _vehicle(2, False)),
        targets=(),
        warnings=(warning,),
    )
    text = _rows(status)
    cells = [line.split() for line in text.splitlines()]
    row = {c[1]: " ".join(c) + " " for c in cells if c[1:2] in (["1"], ["2"])}
    assert " ok " in row["1"] and "lost" not in row["1"]
    assert " lost " in row["2"] and " ok " not in row["2"]
    assert warning in text


def test_no_warnings_no_warnings_line() -> None:
    status = CentralStatus(
        header=Header(stamp_ns=0, sender="central/0", seq=0), vehicles=(), targets=()
    )
    assert "warnings" not in _rows(status)


def _run_folder(tmp_path: Path, launcher_pid: int, outcome: str | None) -> Path:
    run = tmp_path / "run"
    run.mkdir()
    (run / "connection.json").write_text(
        json.dumps({"endpoint": "tcp/127.0.0.1:9", "fleet": "f", "launcher_pid": launcher_pid})
    )
    if outcome is not None:
        (run / "summary.json").write_text(json.dumps({"outcome": outcome}))
    return run


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()  # reaped: the pid names no process
    return child.pid


def test_a_run_with_a_summary_has_ended(tmp_path: Path) -> None:
    run = _run_folder(tmp_path, _dead_pid(), "time limit")
    said = run_ended(run, _dead_pid())
    assert said is not None and "(outcome: time limit)" in said
    assert str(run / "summary.json") in said


def test_a_run_whose_launcher_is_gone_has_ended(tmp_path: Path) -> None:
    pid = _dead_pid()
    run = _run_folder(tmp_path, pid, None)
    said = run_ended(run, pid)
    assert said is not None and "without a summary" in said
    assert run_ended(run, None) is None  # an older run folder without the launcher's pid


def test_a_running_run_has_not_ended(tmp_path: Path) -> None:
    assert run_ended(_run_folder(tmp_path, os.getpid(), None), os.getpid()) is None


@pytest.mark.parametrize("argv", [["--json"], []])
def test_status_of_an_ended_run_exits_at_once(tmp_path: Path, argv: list[str]) -> None:
    run = _run_folder(tmp_path, _dead_pid(), "success")
    # the endpoint in connection.json has no router: had status tried it, it would wait
    with pytest.raises(SystemExit) as stopped:
        main(["--run", str(run), *argv])
    assert isinstance(stopped.value.code, str)  # printed on stderr, exit status 1
    assert "has ended (outcome: success)" in stopped.value.code
