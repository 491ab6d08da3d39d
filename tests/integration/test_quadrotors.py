"""`swarm up` on the mixed fleet of the 3D city (sim/scenarios/city3d_mixed.toml: six
quadrotors and two ground robots), lockstep, across real processes and a real router."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.integration.conftest import ROOT, run_up

pytestmark = [pytest.mark.integration, pytest.mark.slow]  # ~60 s of wall time

MIXED = ROOT / "sim" / "scenarios" / "city3d_mixed.toml"


@pytest.fixture(scope="module")
def mixed_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, str, dict]:
    return run_up(MIXED, tmp_path_factory.mktemp("runs"), "--lockstep")


def test_every_target_reached_without_contact_or_crash(mixed_run: tuple[int, str, dict]) -> None:
    code, stdout, summary = mixed_run
    assert code == 0, stdout
    assert summary["success"] is True
    assert "success: 8/8 targets reached" in stdout
    assert summary["late_ticks"] == 0
    assert summary["collisions"] == 0
    assert summary["vehicle_contact_count"] == 0, summary["vehicle_contacts"]
    assert summary["crashes"] == []
    for target in summary["targets"]:
        assert target["reach_error_m"] <= 0.2, target


def test_quadrotors_and_ground_robots_each_took_their_targets(
    mixed_run: tuple[int, str, dict],
) -> None:
    """G7 and G8 are for the ground robots 7 and 8; the six T targets went to quadrotors
    (one each: six free quadrotors for six targets, the ground robots being busy)."""
    _, _, summary = mixed_run
    by_target = {t["target_id"]: t["vehicle_id"] for t in summary["targets"]}
    assert by_target["G7"] == 7 and by_target["G8"] == 8
    quads = [by_target[f"T{i}"] for i in range(1, 7)]
    assert sorted(quads) == [1, 2, 3, 4, 5, 6]
    modes = {v["vehicle_id"]: v["mode"] for v in summary["vehicles"]}
    assert all(mode == "arrived" for mode in modes.values()), modes
    logs = {p.name for p in Path(summary["run_dir"]).glob("*.log")}
    assert {f"agent{i}.log" for i in range(1, 9)} <= logs
