"""One short chaos run in the normal suite (the 3 seeds of 10 min are in
tests/campaign/test_chaos.py): 6 robots, 60 s of sim time, a random fault every 15 s, central
SIGKILLed once mid-mission and restarted by `swarm up` from its journal. Invariants at every
event, judged from the sim's truth, the agents' own claims and central's records
(tests/integration/chaos_judge.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.integration.chaos import run_chaos
from tests.integration.chaos_scenario import chaos_plan

pytestmark = pytest.mark.integration
SEED = 13
# 60 s of sim time in lockstep, startup and one restart of central: about 40 s on a quiet
# 2-core machine; the bound only keeps a stuck run from hanging the suite.
WALL_TIMEOUT_S = 600.0


@pytest.mark.timeout(WALL_TIMEOUT_S + 300)  # the run's own bound first, then ours
def test_a_short_chaos_run_keeps_its_invariants_at_every_event(tmp_path: Path) -> None:
    plan = chaos_plan(
        SEED,
        vehicles=6,
        duration_s=60.0,
        fault_every_s=15.0,
        central_kills=1,
        target_every_s=4.0,
        appear_until=0.6,
    )
    run = run_chaos(plan, tmp_path / "runs", WALL_TIMEOUT_S)
    print(run.figures())
    verdict = run.verdict
    assert run.summary["outcome"] in ("success", "time limit"), run.stdout[-2000:]
    assert len(run.live.kills) == 1, "central was not killed"
    assert "restored" in (run.run_dir / "central.log").read_text(errors="replace")
    assert verdict.windows, "no event happened"
    for window in verdict.windows:
        assert window.ok, window
    assert verdict.final.ok, verdict.final
    assert verdict.journal_double == []
    run.check_lost()  # every target done or reported failed
    assert len(verdict.done) + len(verdict.failed) == len(run.summary["targets"])
