"""`swarm assign` with closed tours, ranges and min_targets_per_unit: lengths recomputed here
with math.dist (closed: back to each unit's start), the out-of-range target reported."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from central.assign_cli import main

UNITS = [[0.0, 0.0], [10.0, 0.0], [5.0, 8.0]]
TARGETS = [[1.0, 1.0], [2.0, 0.5], [9.0, 1.0], [8.0, 2.0], [5.0, 7.0], [60.0, 60.0]]


def run(tmp_path: Path, capsys: pytest.CaptureFixture[str], **problem: object) -> dict:
    path = tmp_path / "problem.json"
    path.write_text(json.dumps({"units": UNITS, "targets": TARGETS, **problem}))
    return solve(path, capsys)


def solve(path: Path, capsys: pytest.CaptureFixture[str]) -> dict:
    assert main([str(path), "--method", "multi-auction"]) == 0
    return json.loads(capsys.readouterr().out)


def tour_m(unit: int, route: list[int], closed: bool) -> float:
    points = [UNITS[unit], *(TARGETS[t] for t in route), *([UNITS[unit]] if closed else [])]
    return sum(math.dist(a, b) for a, b in zip(points[:-1], points[1:], strict=True))


def test_closed_tours_with_ranges(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    result = run(tmp_path, capsys, closed=True, max_route_m=[30.0, 30.0, 30.0])
    assert result["unassigned"] == [5]  # the shortest round trip to (60, 60) is ~ 150 m
    assert "range" in result["unassigned_reasons"]["5"]
    for unit, route in enumerate(result["routes"]):
        assert result["route_lengths"][unit] == pytest.approx(tour_m(unit, route, True))
        assert result["route_lengths"][unit] <= 30.0
    assert sorted(t for r in result["routes"] for t in r) == [0, 1, 2, 3, 4]


def test_every_unit_takes_a_target(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Two units side by side at the origin, targets at 1-2 m: one tour serves both (two
    would each pay the way out and back: 6.2 m against at least 8.2 m), so one unit stays at
    base unless each must fly."""
    path = tmp_path / "pair.json"
    problem = {"units": [[0, 0], [0.5, 0]], "targets": [[1, 1], [2, 0.5], [1.5, 2]]}
    path.write_text(json.dumps(problem | {"closed": True}))
    assert sum(1 for r in solve(path, capsys)["routes"] if r) == 1
    path.write_text(json.dumps(problem | {"closed": True, "min_targets_per_unit": 1}))
    assert all(solve(path, capsys)["routes"])


def test_a_range_list_of_the_wrong_length_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "problem.json"
    path.write_text(json.dumps({"units": UNITS, "targets": TARGETS, "max_route_m": [1.0]}))
    assert main([str(path)]) == 2
    assert "max_route_m" in capsys.readouterr().err
