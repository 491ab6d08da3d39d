"""The geofence across real processes (`swarm up --realtime`: router, sim, central, two agents),
judged from the sim's true state (issue 13, item 4). Real time: the operator's `swarm fence`
commands must land at known sim times (before T2 appears; vehicle 2 still where it waits);
in lockstep the sim ran 4 x faster than the commands on a quiet machine, and T2 was reached
before the test's last command.

sim/scenarios/geofence.toml: a keep-out diamond across vehicle 1's straight line to T1, inside a
keep-in; here vehicle 2 is also kidnapped 0.65 m up at 1 s (the keep-in's top edge is 0.4 m
above its start: it lands 0.25 m outside) and its target T2 appears at 16 s. While the swarm
runs, `swarm fence set` adds a second zone across vehicle 2's straight line to T2. What must
show: both targets reached and the run a success; the sim counts 0 fence violations; no true
position (trace.json: every tick) inside either zone, by matplotlib's Path, not our geometry;
vehicle 2 truly outside the keep-in after the kidnap, then inside again for good, and the
breach in central's status warnings naming vehicle 2 at a point outside the keep-in.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.path import Path as MplPath

from tests.integration.conftest import ROOT, Processes, read_summary, wait_until

pytestmark = pytest.mark.integration

SHIPPED = ROOT / "sim" / "scenarios" / "geofence.toml"
KIDNAP = '\n[[faults]]\nkind = "kidnap"\nvehicle = 2\nat_s = 1.0\ndy_m = 0.65\n'
KEEP_IN = [(0.4, 0.4), (6.6, 0.4), (6.6, 3.8), (3.5, 3.8), (0.4, 3.8)]  # as in the scenario
DIAMOND = [(3.5, 1.2), (4.3, 2.2), (3.5, 3.2), (2.7, 2.2)]
# across vehicle 2's straight line from (0.9, 3.4) to T2 (2.0, 3.3), up to the keep-in's top:
# it must drive down and round it; 0.4 m from its start and its target (the clearance central
# and the agents need is the inflation 0.2 m and a cell's diagonal 0.14 m)
NEW_ZONE = [(1.3, 2.9), (1.6, 2.9), (1.6, 3.8), (1.3, 3.8)]
# wall time for the whole run: swarm up's own bound in real time is the time limit (60 s)
# + 60 s; the run itself takes about 25 s
RUN_WALL_S = 60 + 60
T2_APPEARS_S = 16.0  # after the fences below are set and refused (about 5 s of sim time here)


def _swarm(*args: str) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-m", "central.cli", *args]
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=120)


def _vertices(polygon: list[tuple[float, float]]) -> list[str]:
    return [f"{x},{y}" for x, y in polygon]


def test_keep_out_kept_kidnapped_vehicle_comes_back_and_a_new_zone_is_kept(
    processes: Processes, tmp_path: Path
) -> None:
    scenario = tmp_path / "geofence.toml"
    text = SHIPPED.read_text().replace("appear_at_s = 6.0", f"appear_at_s = {T2_APPEARS_S}")
    scenario.write_text(text + KIDNAP)
    runs = tmp_path / "runs"
    up = processes.start(
        "up", "-m", "central.cli", "up", str(scenario), "--realtime", "--quiet",
        "--runs-dir", str(runs),
    )  # fmt: skip
    found = wait_until(lambda: list(runs.glob("*/connection.json")), 120, "the run's folder")
    run_dir = found[0].parent  # type: ignore[index]

    def placed() -> bool:  # central knows where both vehicles are (it checks a fence on them)
        status = _swarm("status", "--json", "--run", str(run_dir))
        rows = json.loads(status.stdout)["vehicles"] if status.returncode == 0 else []
        # a vehicle with no state yet has no position: NaN, written as null in JSON
        return len([v for v in rows if v["alive"] and v["x_m"] is not None]) == 2

    wait_until(placed, 120, "both vehicles in central's status")
    fence = ["--keep-in", *_vertices(KEEP_IN)]
    fence += ["--keep-out", *_vertices(DIAMOND), "--keep-out", *_vertices(NEW_ZONE)]
    result = _swarm("fence", "set", *fence, "--run", str(run_dir))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "geofence version " in result.stdout and "acknowledged by [1, 2]" in result.stdout
    # refused (exit code 2, central's reason): a zone round vehicle 2, which stays within
    # x 0.85..1.0, y 3.4..4.1 until T2 appears (kidnapped up 0.65 m and back down)
    around_2 = [(0.5, 3.0), (1.3, 3.0), (1.3, 4.3), (0.5, 4.3)]
    refused = _swarm("fence", "set", "--keep-out", *_vertices(around_2), "--run", str(run_dir))
    assert refused.returncode == 2, refused.stdout + refused.stderr
    assert "central refused it: vehicle 2 at (" in refused.stderr
    off = _swarm("fence", "set", "--keep-out", "6,1", "8,1", "6,2", "--run", str(run_dir))
    assert off.returncode == 2 and "off the map" in off.stderr, off.stderr

    def breach() -> list[str]:
        status = _swarm("status", "--json", "--run", str(run_dir))
        if status.returncode != 0:
            return []
        warnings = json.loads(status.stdout)["warnings"]
        return [w for w in warnings if "geofence breach by vehicle 2" in w]

    warned = wait_until(breach, 120, "central's warning of vehicle 2's breach")
    at = re.search(r"at \(([-\d.]+), ([-\d.]+)\)", warned[0])  # type: ignore[index]
    assert at is not None
    assert not MplPath(np.array(KEEP_IN)).contains_point((float(at[1]), float(at[2])))

    assert up.wait(timeout=RUN_WALL_S) == 0, processes.log("up")[-3000:]
    summary = read_summary(run_dir)
    assert summary["success"] and summary["fence_violations"] == 0
    assert all(t["reached_s"] is not None for t in summary["targets"])
    trace = json.loads((run_dir / "trace.json").read_text())
    for vehicle in ("1", "2"):
        track = np.array(trace["vehicles"][vehicle]["true"])  # (t_s, x_m, y_m) every tick
        for zone in (DIAMOND, NEW_ZONE):
            assert not MplPath(np.array(zone)).contains_points(track[:, 1:]).any()
    track = np.array(trace["vehicles"]["2"]["true"])
    inside = MplPath(np.array(KEEP_IN)).contains_points(track[:, 1:])
    outside_s = track[~inside, 0]
    assert outside_s.size and outside_s.min() >= 1.0  # the kidnap, at 1 s, put it outside
    back_s = outside_s.max()
    assert inside[track[:, 0] > back_s].all()  # back inside, and it stayed in
    t2 = next(t for t in summary["targets"] if t["target_id"] == "T2")
    assert back_s < t2["reached_s"]
    # vehicle 2 went round the new zone, under its bottom edge (y = 2.9 m): above it, between
    # the zone's x, lies the zone itself (up to the keep-in's top); the straight line to T2
    # from anywhere it came back to (y > 3.3) never comes below y = 3.3
    leg = track[(track[:, 0] >= T2_APPEARS_S) & (track[:, 0] <= t2["reached_s"])]
    under = leg[(leg[:, 1] >= 1.3) & (leg[:, 1] <= 1.6)]
    assert under.size and (under[:, 2] < 2.9).all()
