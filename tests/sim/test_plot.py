"""`swarm plot`: the deviation it reports, and a real PNG from a real (in-process) run."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from messages.scenario import load_scenario
from sim.batch import BatchRun
from sim.plot import deviation_from_paths, plot_trace

ROOT = Path(__file__).resolve().parents[2]


def test_deviation_is_the_distance_to_the_path_in_force() -> None:
    true = np.array([[0.0, 1.0, 0.5], [1.0, 2.0, -0.25], [2.0, 5.0, 1.0]])
    paths = [(0.0, [(0.0, 0.0), (4.0, 0.0)]), (1.5, [(5.0, 0.0), (5.0, 4.0)])]
    assert deviation_from_paths(true, paths) == pytest.approx([0.5, 0.25, 0.0])
    assert np.isnan(deviation_from_paths(true, [(10.0, [(0.0, 0.0), (1.0, 0.0)])])).all()


def test_a_run_is_drawn(tmp_path: Path) -> None:
    scenario, _ = load_scenario(ROOT / "sim" / "scenarios" / "city_blocks.toml")
    run = BatchRun(scenario)
    monitor = run.run()
    trace = json.loads(json.dumps(monitor.trace()))  # what the launcher writes
    (tmp_path / "trace.json").write_text(json.dumps(trace))
    worst = plot_trace(trace, tmp_path / "a.png")
    assert set(worst) == {1, 2, 3}  # vehicle 4 never moved on a plan
    assert all(0.0 < w < 0.2 for w in worst.values())
    assert (tmp_path / "a.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    result = subprocess.run(
        [sys.executable, "-m", "central.cli", "plot", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0 and (tmp_path / "plot.png").exists()
    assert "vehicle 1: max deviation" in result.stdout


def test_a_3d_run_gets_an_altitude_panel(tmp_path: Path) -> None:
    """One quadrotor of city3d to one target: the trace has its true altitude, which climbs
    to the 2 m cruise (within the 5 cm hover requirement), and the figure is drawn."""
    import msgspec

    scenario, _ = load_scenario(ROOT / "sim" / "scenarios" / "city3d.toml")
    scenario = msgspec.structs.replace(
        scenario, vehicles=scenario.vehicles[:1], targets=scenario.targets[:1]
    )
    monitor = BatchRun(scenario).run()
    trace = json.loads(json.dumps(monitor.trace()))
    altitude = np.asarray(trace["vehicles"]["1"]["altitude"])
    assert altitude[0, 1] == 0.0 and abs(altitude[-1, 1] - 2.0) < 0.05
    assert trace["obstacle_heights"][0] == 1.0
    worst = plot_trace(trace, tmp_path / "q.png")
    assert set(worst) == {1}
    assert (tmp_path / "q.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
