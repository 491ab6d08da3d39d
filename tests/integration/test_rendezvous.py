"""Rendezvous across real processes (lockstep): three units at different distances reach a
target together, at the time central fixed."""

from __future__ import annotations

import itertools
import math

import pytest

from tests.integration.conftest import ROOT, run_up

pytestmark = pytest.mark.integration
SCENARIO = ROOT / "sim" / "scenarios" / "rendezvous.toml"


def test_three_units_arrive_together_on_time(tmp_path_factory: pytest.TempPathFactory) -> None:
    code, stdout, summary = run_up(SCENARIO, tmp_path_factory.mktemp("runs"))
    assert code == 0, stdout[-3000:]
    (target,) = summary["targets"]
    assert sorted(target["vehicle_ids"]) == [1, 2, 3]
    arrivals = {int(v): t for v, t in target["arrivals_s"].items()}
    scheduled = {int(v): t for v, t in target["scheduled_s"].items()}
    lengths = sorted(target["bids_m"].values())
    assert lengths[-1] - lengths[0] > 1.5, "the units must start at clearly different distances"
    assert max(arrivals.values()) - min(arrivals.values()) <= 0.2
    for vehicle, arrived in arrivals.items():
        assert abs(arrived - scheduled[vehicle]) <= 0.2
    assert max(target["arrival_errors_m"].values()) <= 0.2  # each to its own slot
    assert summary["vehicle_contact_count"] == 0, summary["vehicle_contacts"]
    slots = [tuple(xy) for xy in target["slots_xy"].values()]
    assert len(slots) == 3
    spacing = 2 * 0.09 + 0.15  # two body radii plus the slot margin (central.assignment.slots)
    assert min(math.dist(a, b) for a, b in itertools.combinations(slots, 2)) >= spacing - 1e-6
