"""Repeated central faults on many_targets (issue 11): 10 SIGKILLs of central mid-mission,
10 agent freezes (5 s and 12 s), and three lockstep runs with one seed. Prints the figures.
Deselected by default (marker `campaign`); one short instance of each is in
tests/integration/test_central_restart.py."""

from __future__ import annotations

import math
import statistics
from pathlib import Path

import pytest

from tests.integration.central_faults import (
    SCENARIO,
    double_visits,
    freeze_agent_mid_mission,
    kill_central_mid_mission,
)
from tests.integration.conftest import run_up, sim_time_part

pytestmark = [pytest.mark.integration, pytest.mark.campaign]
TRIALS = 10


def test_ten_central_kills(tmp_path: Path) -> None:
    doubles, failures, service, why = 0, 0, [], []
    for trial in range(TRIALS):
        try:
            run = kill_central_mid_mission(tmp_path / f"runs{trial}", after_reached=2 + trial % 5)
        except AssertionError as error:  # one trial that went wrong: counted, the rest go on
            failures += 1
            why.append(f"trial {trial}: {error}")
            continue
        doubles += double_visits(run["summary"])
        failures += run["code"] != 0
        if math.isfinite(run["service_s"]):
            service.append(run["service_s"])
    print(
        f"central kills: {TRIALS} runs, {failures} failed {why}, {doubles} double visits, "
        f"restart to full service median {statistics.median(service or [math.nan]):.2f} s, "
        f"max {max(service or [math.nan]):.2f} s"
    )
    assert failures == 0 and doubles == 0


@pytest.mark.parametrize("freeze_s", [5.0, 12.0])
def test_ten_agent_freezes(tmp_path: Path, freeze_s: float) -> None:
    doubles, failures, why = 0, 0, []
    for trial in range(TRIALS):
        try:
            run = freeze_agent_mid_mission(
                tmp_path / f"runs{trial}", freeze_s, vehicle=1 + trial % 6
            )
        except AssertionError as error:  # one trial that went wrong: counted, the rest go on
            failures += 1
            why.append(f"trial {trial}: {error}")
            continue
        doubles += double_visits(run["summary"])
        failures += run["code"] != 0
    print(
        f"freezes of {freeze_s:g} s: {TRIALS} runs, {failures} failed {why}, "
        f"{doubles} double visits"
    )
    assert failures == 0 and doubles == 0


def test_three_lockstep_runs_with_one_seed_agree(tmp_path: Path) -> None:
    """The same summary.json apart from its wall-clock fields (WALL_CLOCK_FIELDS)."""
    runs = [run_up(SCENARIO, tmp_path / f"runs{i}", "--seed", "7") for i in range(3)]
    assert all(code == 0 for code, _out, _summary in runs)
    first = sim_time_part(runs[0][2])
    differing = [
        sorted(k for k in first.keys() | other.keys() if first.get(k) != other.get(k))
        for other in (sim_time_part(summary) for _code, _out, summary in runs[1:])
    ]
    print(f"determinism: fields of runs 2 and 3 that differ from run 1: {differing}")
    assert differing == [[], []]
