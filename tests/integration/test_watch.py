"""`swarm watch` across real processes (issue 13, item 2a), judged against the sim's truth:
a lockstep `swarm up` of two robots, one box and three targets; `swarm watch --once
--no-color` draws each vehicle's arrow within one cell of the cell of its TRUE position at the
sim time of the state it drew, and each target central lists at the cell of its true
position; once the run has ended, watch says so and where the summary is (exit 1); with no
router, one line naming the endpoint (exit 3, as every `swarm` command); with a router and
no swarm, one line naming the key nobody answered on (exit 1)."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import msgspec
import pytest
import zenoh

from central.watch import UNBOUNDED_ROWS
from central.watch_frame import MAP_FIRST_LINE
from messages.keys import Keys
from messages.scenario import load_scenario_text
from messages.sim import Truth
from messages.transport import client_config
from sim.children import wait_for_port
from sim.config import SimConfig
from sim.launcher import free_port
from tests.integration.conftest import (  # noqa: F401 - processes is a fixture
    ROOT,
    Processes,
    processes,
    wait_until,
)

pytestmark = pytest.mark.integration

SCENARIO = """
name = "watch"
seed = 4
[map]
width_m = 12.0
height_m = 4.0
obstacles = [{ xmin_m = 5.5, ymin_m = 1.5, xmax_m = 6.5, ymax_m = 2.5 }]
[[vehicles]]
id = 1
x_m = 0.5
y_m = 0.5
[[vehicles]]
id = 2
x_m = 0.5
y_m = 3.5
[[targets]]
id = "A"
x_m = 11.5
y_m = 3.5
[[targets]]
id = "B"
x_m = 11.5
y_m = 0.5
[[targets]]
id = "C"
x_m = 3.0
y_m = 0.5
appear_at_s = 200.0
[success]
time_limit_s = 400.0
"""
# C appears long after the test is done: the run is still going when the watch draws it
MAP_COLS = 60  # --width 62: the map's columns inside its border
ARROWS = "→↗↑↖←↙↓↘"
MARKS = {"pending": "o", "bidding": "?", "assigned": "@", "reached": "+", "removed": "x"}
UNDER_WAY_M = 0.3  # the watch draws once a vehicle has truly left its start


def _swarm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "central.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)  # fmt: skip


@pytest.fixture
def up(tmp_path: Path) -> Iterator[tuple[subprocess.Popen[str], Path, str]]:
    """`swarm up --lockstep` of SCENARIO in a process group killed at the end: (its process,
    its run folder once connection.json is there, its endpoint)."""
    scenario, runs, port = tmp_path / "watch.toml", tmp_path / "runs", free_port()
    scenario.write_text(SCENARIO)
    process = subprocess.Popen(
        [sys.executable, "-m", "central.cli", "up", str(scenario), "--quiet", "--lockstep",
         "--runs-dir", str(runs), "--port", str(port), "--fleet", "watch"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        start_new_session=True,
    )  # fmt: skip
    try:
        connection = runs / "latest" / "connection.json"
        wait_until(connection.exists, 60, "swarm up's connection.json")
        yield process, (runs / "latest").resolve(), f"tcp/127.0.0.1:{port}"
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGTERM)
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()


def cell(x_m: float, y_m: float, s: float, cols: int, rows: int) -> tuple[int, int]:
    """The documented scaling (central/watch_view.py), computed here: (row, col)."""
    return rows - 1 - min(math.floor(y_m / (2 * s)), rows - 1), min(math.floor(x_m / s), cols - 1)


def test_watch_draws_each_vehicle_within_a_cell_of_its_truth(
    up: tuple[subprocess.Popen[str], Path, str],
) -> None:
    launcher, run_dir, endpoint = up
    scenario = load_scenario_text(SCENARIO)
    truths: dict[int, Truth] = {}  # sim time (ns) -> the truth of that tick
    decoder = msgspec.msgpack.Decoder(Truth)
    with zenoh.open(client_config([endpoint])) as session:

        def keep(sample: zenoh.Sample) -> None:
            truth = decoder.decode(sample.payload.to_bytes())
            truths[truth.sim_time_ns] = truth

        session.declare_subscriber(Keys("watch").truth, keep)

        def under_way() -> bool:
            newest = truths[max(truths)] if truths else None
            starts = {v.id: (v.x_m, v.y_m) for v in scenario.vehicles}
            return newest is not None and any(
                math.dist((p.x_m, p.y_m), starts[p.vehicle_id]) > UNDER_WAY_M
                for p in newest.vehicles
            )

        wait_until(under_way, 90, "a vehicle under way")
        result = _swarm("watch", "--once", "--no-color", "--run", str(run_dir), "--width",
                        str(MAP_COLS + 2))  # fmt: skip
    assert launcher.poll() is None, "the run ended before the watch drew: the test proves nothing"
    assert result.returncode == 0, result.stdout + result.stderr
    lines = result.stdout.splitlines()
    # the map's size by the documented scaling; not on a terminal and without --height, the
    # watch gives the map up to UNBOUNDED_ROWS lines: the width decides
    s = max(scenario.map.width_m / MAP_COLS, scenario.map.height_m / (2 * UNBOUNDED_ROWS))
    cols, rows = MAP_COLS, math.ceil(round(scenario.map.height_m / (2 * s), 9))
    grid = [line[1 : 1 + cols] for line in lines[MAP_FIRST_LINE : MAP_FIRST_LINE + rows]]
    assert lines[MAP_FIRST_LINE + rows].startswith("└"), result.stdout
    drawn = {(r, c): ch for r, line in enumerate(grid) for c, ch in enumerate(line)}
    arrows = {rc: ch for rc, ch in drawn.items() if ch in ARROWS}
    assert len(arrows) == len(scenario.vehicles), result.stdout

    # the vehicles' rows: id, arrow, x, y, yaw, the state's sim time, its std, health, ...
    row_re = re.compile(r"^\s*(\d+)\s+(\S)\s+(\S+)\s+(\S+)\s+(\S+)\s+(\d+\.\d\d)\s+(\d\.\d{3})\s")
    table = {int(m[1]): m for line in lines if (m := row_re.match(line))}
    assert sorted(table) == [v.id for v in scenario.vehicles], result.stdout
    # the most one tick can move a robot: both wheels at full speed (15 rad/s x 0.03 m)
    v_max_mps = scenario.vehicle.max_wheel_speed_radps * scenario.vehicle.wheel_radius_m
    dt_s = SimConfig().dt_s
    for vid, m in table.items():
        stamp_ns = round(float(m[6]) * 1e9)
        truth = min(truths.values(), key=lambda t: abs(t.sim_time_ns - stamp_ns))
        assert abs(truth.sim_time_ns - stamp_ns) <= dt_s * 1e9 / 2  # that very tick
        pose = next(p for p in truth.vehicles if p.vehicle_id == vid)
        # where the state may stand from the truth: 3 sigma of its own estimate (std printed
        # to 3 decimals: + 0.0005 m), and one tick of motion (the estimate of the tick before
        # or after the truth's); below one cell, it is in the truth's cell or the next one
        slack_m = 3 * (float(m[7]) + 0.0005) + v_max_mps * dt_s
        assert slack_m < s, f"slack {slack_m:.3f} m: a cell of {s} m cannot hold it"
        true_row, true_col = cell(pose.x_m, pose.y_m, s, cols, rows)
        near = [rc for rc in arrows if abs(rc[0] - true_row) <= 1 and abs(rc[1] - true_col) <= 1]
        assert len(near) == 1 and arrows[near[0]] == m[2], (vid, pose, result.stdout)

    # the targets central lists, each at the cell of its true position (central's position is
    # a camera fix: within 5 sigma of camera_std_m, below one cell), or under a vehicle
    target_re = re.compile(r"(\S) (\w+) (\w+)(?:\s+->\s+\d+)?\s+\(")
    start = max(k for k, x in enumerate(lines) if x.startswith("targets: "))  # not the legend's
    listed = {m[2]: m[3] for m in target_re.finditer(" ".join(lines[start:]))}  # it wraps
    assert {"A", "B"} <= set(listed), result.stdout
    assert 5 * SimConfig().camera_std_m < s
    for target in scenario.targets:
        if target.id not in listed:
            continue
        row, col = cell(target.x_m, target.y_m, s, cols, rows)
        around = {drawn[(r, c)] for r in range(row - 1, row + 2) for c in range(col - 1, col + 2)
                  if (r, c) in drawn}  # fmt: skip
        assert MARKS[listed[target.id]] in around or around & set(ARROWS), (target, result.stdout)

    # the box's corners, at the documented cells
    box = scenario.map.obstacles[0]
    for x, y in [(box.xmin_m, box.ymin_m), (box.xmax_m - 1e-9, box.ymax_m - 1e-9)]:
        assert drawn[cell(x, y, s, cols, rows)] == "█"

    # the run ended: the watch says so at once, and where its summary is
    os.killpg(launcher.pid, signal.SIGTERM)
    launcher.wait(timeout=30)
    ended = _swarm("watch", "--once", "--run", str(run_dir))
    assert ended.returncode == 1 and "has ended" in ended.stderr, ended.stderr
    assert len(ended.stderr.strip().splitlines()) == 1 and "Traceback" not in ended.stderr


def test_watch_with_no_router_is_one_line_naming_the_endpoint() -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"  # nothing listens there
    result = _swarm("watch", "--once", "--connect", endpoint, "--connect-timeout-s", "0.5")
    assert result.returncode == 3, result.stderr
    lines = result.stderr.strip().splitlines()
    assert lines == [f"swarm watch: cannot reach a Zenoh router at {endpoint}: "
                     "no router answered within 0.5 s"]  # fmt: skip


def test_watch_with_a_router_and_no_swarm_is_one_line_naming_the_key(
    processes: Processes,  # noqa: F811 - the fixture
) -> None:
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    processes.start("router", "-m", "central.router", "--listen", endpoint, "--fleet", "none")
    assert wait_for_port(port, 30.0), processes.log("router")
    result = _swarm("watch", "--once", "--connect", endpoint, "--fleet", "none",
                    "--timeout-s", "1")  # fmt: skip
    assert result.returncode == 1, result.stderr
    assert result.stderr.strip().splitlines() == [
        "swarm watch: the sim did not answer on zs/none/sim/scenario (fleet 'none') in 1 s; "
        "is the swarm running?"
    ]
