"""Routes that come home, across real processes: 3 robots, 6 targets, `[central]
return_to_base = true` (closed min-max tours). Every target is reached once, every robot that
took targets ends landed at its start, and the route lengths central planned include the way
home."""

from __future__ import annotations

import json
import math

import pytest

from messages.scenario import load_scenario
from tests.integration.conftest import ROOT, run_up

pytestmark = pytest.mark.integration
SCENARIO = ROOT / "sim" / "scenarios" / "return_to_base.toml"


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, dict]:
    runs = tmp_path_factory.mktemp("runs")
    code, stdout, summary = run_up(SCENARIO, runs)
    assert code == 0, stdout[-3000:]
    (run_dir,) = [p for p in runs.iterdir() if p.is_dir() and not p.is_symlink()]
    return summary, json.loads((run_dir / "trace.json").read_text())


def test_every_target_is_reached_once(run: tuple[dict, dict]) -> None:
    summary, _ = run
    scenario, _ = load_scenario(SCENARIO)
    assert summary["success"]
    assert len(summary["targets"]) == len(scenario.targets)
    for target in summary["targets"]:
        assert len(target["vehicle_ids"]) == 1 and len(target["arrivals_s"]) == 1, target
        assert target["reach_error_m"] <= scenario.success.reach_radius_m


def test_every_vehicle_ends_landed_at_its_start(run: tuple[dict, dict]) -> None:
    summary, trace = run
    scenario, _ = load_scenario(SCENARIO)
    served = {v for t in summary["targets"] for v in t["vehicle_ids"]}
    assert len(served) >= 2  # min-max spreads 6 targets over the robots
    modes = {v["vehicle_id"]: v["mode"] for v in summary["vehicles"]}
    for vehicle in scenario.vehicles:
        _, x_m, y_m = trace["vehicles"][str(vehicle.id)]["true"][-1]
        # home is a route stop like the targets: reached within the same radius
        assert math.dist((x_m, y_m), (vehicle.x_m, vehicle.y_m)) <= scenario.success.reach_radius_m
        if vehicle.id in served:
            assert modes[vehicle.id] == "landed"


def test_planned_lengths_include_the_way_home(run: tuple[dict, dict]) -> None:
    """A closed tour is at least the straight-line polyline from where the unit was, through
    its targets, to its start (the triangle inequality: paths around obstacles are never
    shorter); an open path would lack the last leg."""
    summary, _ = run
    scenario, _ = load_scenario(SCENARIO)
    starts = {str(v.id): (v.x_m, v.y_m) for v in scenario.vehicles}
    final = [a for a in summary["assignments"] if a["method"] == "routes"][-1]
    targets = {t["target_id"]: (t["x_m"], t["y_m"]) for t in summary["targets"]}
    for unit, route in final["routes"].items():
        points = [tuple(final["unit_xy"][unit]), *(targets[t] for t in route), starts[unit]]
        polygon = sum(math.dist(a, b) for a, b in zip(points[:-1], points[1:], strict=True))
        assert final["route_lengths_m"][unit] >= polygon - 0.05  # 0.05 m: grid rounding
