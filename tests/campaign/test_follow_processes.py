"""Issue 12's follow test across real processes: the follow scenario of
tests/sim/follow_run.py (seed 1: one free agent in random arcs among four boxes, two robots)
run by `swarm up --lockstep` for 120 s of sim time, judged from the run's trace (the sim's
true positions of the follower and the free agent, sim/surveillance_trace.py) and summary
(contacts of every kind), against the same bounds as the one-process test
(tests/sim/test_follow_batch.py). The same seed in one process gives the same figures when
the processes reproduce it; both are printed.

To keep `swarm up` going for 120 s (its success is every target reached and every free agent
spotted), a fixed target appears at 120 s, far from the follower; robot 2, idle, drives to it.

Run: `pytest -q -s -m campaign tests/campaign/test_follow_processes.py` (about 2 minutes).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from tests.integration.conftest import run_up
from tests.sim.follow_run import D_TRAIL_M, run_follow, scenario_text

pytestmark = [pytest.mark.campaign, pytest.mark.integration, pytest.mark.timeout(900)]
SEED, SIM_S, SETTLE_S = 1, 120.0, 10.0
MAX_ERROR_M, MEAN_ERROR_M = 0.5, 0.1 * D_TRAIL_M  # tests/sim/test_follow_batch.py, derived there


def test_the_follow_run_across_processes(tmp_path: Path) -> None:
    text = scenario_text(SEED) + (
        '\n[[targets]]\nid = "T_END"\nx_m = 11.0\ny_m = 1.0\nappear_at_s = 120.0\n'
    )
    text = text.replace("time_limit_s = 200.0", "time_limit_s = 180.0")
    scenario = tmp_path / "follow.toml"
    scenario.write_text(text)
    code, stdout, summary = run_up(scenario, tmp_path / "runs", "--lockstep")
    (run_dir,) = [p for p in (tmp_path / "runs").iterdir() if p.is_dir() and not p.is_symlink()]
    trace = json.loads((run_dir / "trace.json").read_text())
    ((follower, stretches),) = trace["following"].items()
    start_s = stretches[0][0]
    track = np.asarray(trace["free_agents"]["F1"], dtype=float)
    true = np.asarray(trace["vehicles"][follower]["true"], dtype=float)
    at = {round(t, 3): (x, y) for t, x, y in track}
    errors = [
        abs(math.dist((x, y), at[round(t, 3)]) - D_TRAIL_M)
        for t, x, y in true
        if start_s + SETTLE_S <= t <= SIM_S and round(t, 3) in at
    ]
    batch = run_follow(SEED, SIM_S, SETTLE_S)
    print(
        f"\nprocesses: follower {follower} from {start_s:.2f} s, |D - d_trail| mean "
        f"{np.mean(errors):.3f} m, max {np.max(errors):.3f} m over {len(errors)} samples; "
        f"one process: follower {batch.follower}, mean {batch.mean_error_m:.3f} m, max "
        f"{batch.max_error_m:.3f} m"
    )
    assert code == 0, stdout[-2000:]
    assert int(follower) == batch.follower
    dt_s = float(np.median(np.diff(true[:, 0])))  # the sim's tick: a Truth every tick
    assert len(errors) > 0.9 * (SIM_S - start_s - SETTLE_S) / dt_s  # (nearly) every tick judged
    assert np.mean(errors) <= MEAN_ERROR_M and np.max(errors) <= MAX_ERROR_M
    assert summary["vehicle_contact_count"] == 0 and summary["collisions"] == 0
