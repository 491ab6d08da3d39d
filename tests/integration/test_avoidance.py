"""Vehicles never touch (issue 8), across real processes over the router, in lockstep.

Each run is judged by the sim's true poses (contacts checked at every physics sub-step):
zero vehicle contacts, zero obstacle contacts, every robot reaches the target named for it.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from messages.scenario import load_scenario
from tests.integration.conftest import ROOT, run_up

pytestmark = pytest.mark.integration
SCENARIOS = ROOT / "sim" / "scenarios"


def _check(code: int, stdout: str, summary: dict, vehicles: int) -> None:
    assert code == 0, stdout[-3000:]
    assert summary["vehicle_contact_count"] == 0, summary["vehicle_contacts"]
    assert summary["collisions"] == 0
    targets = summary["targets"]
    assert len(targets) == vehicles
    for target in targets:  # each robot reached the target named for it
        assert len(target["arrivals_s"]) == 1 and target["reach_error_m"] <= 0.2, target


@pytest.mark.parametrize(("name", "vehicles"), [("crossing", 4), ("street", 2)])
def test_symmetric_encounters_resolve_without_contact(
    name: str, vehicles: int, tmp_path: Path
) -> None:
    """4 robots meeting head-on at a crossing of the city map, 2 passing head-on in a 1.2 m
    street. The 8-robot ring runs across processes below with its neighbour links degraded
    (the harder case) and with clean links in one process (tests/sim/test_shipped_scenarios.py),
    so it is not run a third time here."""
    code, stdout, summary = run_up(SCENARIOS / f"{name}.toml", tmp_path / "runs")
    _check(code, stdout, summary, vehicles)


def test_the_ring_resolves_with_neighbour_messages_late_and_lost(tmp_path: Path) -> None:
    """The same ring with every robot's neighbour traffic 200 ms late and 20 % lost."""
    path = SCENARIOS / "ring_swap.toml"
    scenario, text = load_scenario(path)
    faults = "".join(
        f'\n[[faults]]\nkind = "neighbour_link"\nvehicle = {v.id}\nat_s = 0.0\n'
        "delay_s = 0.2\ndrop_fraction = 0.2\n"
        for v in scenario.vehicles
    )
    degraded = tmp_path / "ring_degraded.toml"
    degraded.write_text(text + faults)
    code, stdout, summary = run_up(degraded, tmp_path / "runs")
    _check(code, stdout, summary, len(scenario.vehicles))
