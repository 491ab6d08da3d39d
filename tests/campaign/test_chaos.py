"""The chaos campaign (issue 11, "a chaos run, bounded"): 12 robots, a random fault every 20 s
of sim time for 10 min of sim time, central SIGKILLed twice; invariants checked at every event
(no double assignment, no target visited twice, zero contacts) and at the end (every target
done or reported failed); 3 seeds. Prints the figures of each seed. Deselected by default
(marker `campaign`); the short instance is tests/integration/test_chaos_short.py."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.integration.chaos import run_chaos
from tests.integration.chaos_scenario import ChaosPlan, chaos_plan

pytestmark = [pytest.mark.integration, pytest.mark.campaign]
SEEDS = (1, 2, 3)
# 600 s of sim time with 12 agents in lockstep: the bound stops a stuck run, it is no figure.
WALL_TIMEOUT_S = 5400.0


@pytest.mark.timeout(WALL_TIMEOUT_S + 600)  # above the run's own bound: its figures print
@pytest.mark.parametrize("seed", SEEDS)
def test_chaos_run_keeps_its_invariants(tmp_path: Path, seed: int) -> None:
    plan = chaos_plan(seed, vehicles=12, duration_s=600.0, central_kills=2)
    run = run_chaos(plan, tmp_path / "runs", WALL_TIMEOUT_S)
    print(f"\nchaos {run.figures()}")
    for window in run.verdict.windows:
        print(
            f"  t={window.t_s:6.1f} s {window.what:28s} ok={window.ok} "
            f"doubles={len(window.double_assignments)} claims={window.double_claims} "
            f"arrivals={window.double_arrivals} contacts={window.vehicle_contacts} "
            f"collisions={window.collisions}"
        )
    verdict = run.verdict
    assert run.summary["outcome"] in ("success", "time limit"), run.stdout[-2000:]
    assert len(run.live.kills) == 2
    assert [w for w in verdict.windows if not w.ok] == []
    assert verdict.final.ok, verdict.final
    assert verdict.journal_double == []
    run.check_lost()  # every target done or reported failed


REPRO = Path(__file__).parent / "chaos_released_on_target.toml"


@pytest.mark.timeout(1500)
def test_a_vehicle_released_on_its_target_does_not_block_it(tmp_path: Path) -> None:
    faults = [(20.0, "camera_bias", 1), (40.0, "battery_drain", 3), (60.0, "link_drop", 2)]
    plan = ChaosPlan(11, REPRO.read_text(), faults, [30.0], 90.0)
    run = run_chaos(plan, tmp_path / "runs", 900.0)
    print(f"\nreleased on its target: {run.figures()}")
    run.check_lost()  # bug B: central gives a target up that its unit cannot get onto
