"""Fuzzed samples into a running `swarm up` (the short instance of tests/campaign/test_fuzz.py):
every process alive, every sample counted as rejected, the mission still succeeds."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.integration.conftest import Processes
from tests.integration.test_forged_input import late_scenario, run_fuzzed

pytestmark = pytest.mark.integration


def test_fuzzed_samples_are_rejected_and_the_mission_succeeds(
    processes: Processes, tmp_path: Path
) -> None:
    # the default scenario with its last target late: the run outlasts the fuzz and its count
    run_fuzzed(processes, tmp_path, count=2_000, max_s=20.0, scenario=late_scenario(tmp_path))
