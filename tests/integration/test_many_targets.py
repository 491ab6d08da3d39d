"""Many targets per unit across real processes (lockstep): 6 units, 12 targets appearing over
time, min-max routes by the improved auction from the agents' own bids. Every target is
visited, and the longest route central chose is within 10 % of what `swarm assign` computes
offline for the same snapshot."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.integration.conftest import ROOT, run_up

pytestmark = pytest.mark.integration
SCENARIO = ROOT / "sim" / "scenarios" / "many_targets.toml"


@pytest.fixture(scope="module")
def summary(tmp_path_factory: pytest.TempPathFactory) -> dict:
    code, stdout, summary = run_up(SCENARIO, tmp_path_factory.mktemp("runs"))
    assert code == 0, stdout[-3000:]
    assert summary["vehicle_contact_count"] == 0, summary["vehicle_contacts"]
    return summary


def test_every_target_is_visited_once_within_the_radius(summary: dict) -> None:
    targets = summary["targets"]
    assert len(targets) == 12
    for target in targets:
        assert len(target["vehicle_ids"]) == 1 and len(target["arrivals_s"]) == 1, target
        assert target["reach_error_m"] <= 0.2
    routes = [a for a in summary["assignments"] if a["method"] == "routes"]
    assert routes and all(a["objective"] == "minmax" for a in routes)
    assert any(len(r) > 1 for a in routes for r in a["routes"].values())  # several per unit


def test_longest_route_matches_the_offline_allocation(summary: dict, tmp_path: Path) -> None:
    checked = 0
    for snapshot in [a for a in summary["assignments"] if a["method"] == "routes"][-3:]:
        units = sorted(snapshot["unit_xy"], key=int)
        target_ids = list(snapshot["target_xy"])
        problem = {
            "units": [snapshot["unit_xy"][u] for u in units],
            "targets": [snapshot["target_xy"][t] for t in target_ids],
            "objective": "minmax",
            "map": str(SCENARIO),
        }
        path = tmp_path / f"round{snapshot['round_id']}.json"
        path.write_text(json.dumps(problem))
        offline = subprocess.run(
            [sys.executable, "-m", "central.cli", "assign", str(path), "--method", "multi-auction"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert offline.returncode == 0, offline.stderr
        longest_offline = json.loads(offline.stdout)["longest"]
        longest_online = max(snapshot["route_lengths_m"].values())
        assert longest_online <= 1.10 * longest_offline, (
            snapshot["round_id"],
            longest_online,
            longest_offline,
        )
        assert longest_offline <= 1.10 * longest_online
        checked += 1
    assert checked >= 1
