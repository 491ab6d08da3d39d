"""Impossible scenarios are refused before anything starts, with the field and the line named.

Each case edits the default scenario (city_blocks.toml: map 10.8 x 7.6 m, first block
1.2..3.2 x 1.2..3.2 m, body_radius_m 0.09) and expects the field it edited and the line of
that edit, found here by searching the edited text, not by the code under test.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import msgspec
import pytest

from agent.config import agent_config
from messages.scenario import Scenario, ScenarioError, load_scenario, load_scenario_text
from messages.validate import check_scenario, distance_to_box_m, scenario_problems
from sim.launcher import validate

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "sim" / "scenarios"
TEXT = (SCENARIOS / "city_blocks.toml").read_text()
# Binary-exact radii, so that a point exactly at the inflation distance is exactly there:
BODY_M, MARGIN_M = 0.125, 0.125
INFLATION_M = BODY_M + MARGIN_M  # 0.25 m

CASES = [
    # (what, old text, new text, the edited field, the line of `new` it is on, words)
    ("start in a block", "x_m = 0.6\ny_m = 0.6", "x_m = 2.0\ny_m = 2.0", "vehicles[0].x_m", 0,
     "inside map.obstacles[0]"),
    ("start off the map", "x_m = 0.6\ny_m = 0.6", "x_m = 57.0\ny_m = 0.6", "vehicles[0].x_m", 0,
     "off the map"),
    ("start at the edge", "x_m = 10.2\ny_m = 0.6", "x_m = 10.2\ny_m = 0.1", "vehicles[1].y_m", 1,
     "too close to the map's edge"),
    ("starts overlapping", "x_m = 10.2\ny_m = 0.6", "x_m = 0.7\ny_m = 0.6", "vehicles[1].x_m", 0,
     "overlapping vehicle 1"),
    ("target in a block", "x_m = 3.8\ny_m = 1.8", "x_m = 2.0\ny_m = 2.0", "targets[0].x_m", 0,
     "target T1 at (2, 2) is inside map.obstacles[0]"),
    ("target off the map", "x_m = 9.0\ny_m = 3.8", "x_m = 9.0\ny_m = -1.0", "targets[1].y_m", 1,
     "off the map"),
    ("rendezvous too big", "appear_at_s = 2.0", "appear_at_s = 2.0\nunits = 5", "targets[0].units",
     1, "rendezvous of 5 units but 4 vehicles run"),
    ("target named as a vehicle", 'id = "T1"', 'id = "3"', "targets[0].id", 0,
     "also a vehicle's id"),
]  # fmt: skip


def _edited(old: str, new: str) -> str:
    assert TEXT.count(old) >= 1
    return TEXT.replace(old, new, 1)


def _line_of_edit(text: str, new: str, line_in_new: int) -> int:
    return text[: text.index(new)].count("\n") + 1 + line_in_new


@pytest.mark.parametrize(
    ("old", "new", "field", "line_in_new", "words"),
    [case[1:] for case in CASES],
    ids=[case[0] for case in CASES],
)
def test_impossible_scenarios_name_the_field_and_line(
    tmp_path: Path, old: str, new: str, field: str, line_in_new: int, words: str
) -> None:
    text = _edited(old, new)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as err:
        validate(str(path), None)  # what `swarm up` runs before starting anything
    message = str(err.value)
    line = _line_of_edit(text, new, line_in_new)
    assert message.startswith(f"{path}: field `{field}` (line {line})")
    assert words in message


def test_every_shipped_scenario_is_possible() -> None:
    for path in sorted(SCENARIOS.glob("*.toml")):
        scenario, text = load_scenario(path)
        margin_m = agent_config(scenario, text, str(path)).inflation_margin_m
        assert scenario_problems(scenario, margin_m) == [], path.name


def _one_vehicle_at(x_m: float, y_m: float) -> Scenario:
    return msgspec.convert(
        {
            "name": "edge",
            "map": {"width_m": 10.0, "height_m": 10.0, "obstacles": [
                {"xmin_m": 4.0, "ymin_m": 4.0, "xmax_m": 6.0, "ymax_m": 6.0, "known": False}
            ]},
            "vehicle": {"body_radius_m": BODY_M},
            "vehicles": [{"id": 1, "x_m": x_m, "y_m": y_m}],
        },
        Scenario,
    )  # fmt: skip


@pytest.mark.parametrize(
    ("x_m", "y_m", "possible"),
    [
        (INFLATION_M, 1.0, True),  # exactly the inflation from the left edge: allowed
        (INFLATION_M - 0.01, 1.0, False),
        (10.0 - INFLATION_M, 1.0, True),
        (4.0 - INFLATION_M, 5.0, True),  # exactly the inflation from the (unknown) box's side
        (4.0 - INFLATION_M + 0.01, 5.0, False),
        (4.0 - 0.18, 4.0 - 0.18, True),  # off its corner by 0.18 * sqrt(2) = 0.255 m > 0.25
        (4.0 - 0.17, 4.0 - 0.17, False),  # 0.17 * sqrt(2) = 0.240 m < 0.25
        (math.nan, 1.0, False),
    ],
)
def test_the_clearance_is_the_inflation(x_m: float, y_m: float, possible: bool) -> None:
    problems = scenario_problems(_one_vehicle_at(x_m, y_m), MARGIN_M)
    assert (problems == []) is possible, problems


def test_distance_to_a_box_is_euclidean_outside_and_zero_inside() -> None:
    box = _one_vehicle_at(1.0, 1.0).map.obstacles[0]
    assert distance_to_box_m(5.0, 5.0, box) == 0.0
    assert distance_to_box_m(1.0, 5.0, box) == pytest.approx(3.0)
    assert distance_to_box_m(7.0, 8.0, box) == pytest.approx(math.hypot(1.0, 2.0))


def test_a_smaller_fleet_cannot_hold_the_rendezvous() -> None:
    path = SCENARIOS / "rendezvous.toml"  # target R1: units = 3, three vehicles
    text = path.read_text()
    validate(str(path), 3)
    with pytest.raises(ScenarioError) as err:
        validate(str(path), 2)
    line = text[: text.index("units = 3")].count("\n") + 1
    assert f"field `targets[0].units` (line {line})" in str(err.value)
    assert "rendezvous of 3 units but 2 vehicles run" in str(err.value)


def test_every_problem_is_counted_in_the_message() -> None:
    text = _edited("x_m = 3.8\ny_m = 1.8", "x_m = 2.0\ny_m = 2.0").replace("x_m = 10.2", "x_m = 99")
    scenario = load_scenario_text(text, "two.toml")
    with pytest.raises(ScenarioError, match=r"vehicles\[1\]\.x_m.*\(and 1 more problems\)"):
        check_scenario(scenario, text, "two.toml", 0.11)


def test_the_sim_refuses_an_impossible_scenario_before_connecting(tmp_path: Path) -> None:
    path = tmp_path / "in_block.toml"
    path.write_text(_edited("x_m = 0.6\ny_m = 0.6", "x_m = 2.0\ny_m = 2.0"))
    # a port nothing listens on: had the sim tried to connect, it would say so (exit 3)
    result = subprocess.run(
        [sys.executable, "-m", "sim", str(path), "--connect", "tcp/127.0.0.1:9",
         "--connect-timeout-s", "30"],
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [result.stderr.strip()]  # one line
    assert "field `vehicles[0].x_m`" in result.stderr and "inside map.obstacles[0]" in result.stderr


def test_a_negative_seed_in_the_file_names_its_line() -> None:
    text = TEXT.replace("seed = 7", "seed = -1", 1)
    line = text[: text.index("seed = -1")].count("\n") + 1
    with pytest.raises(ScenarioError, match=rf"field `seed` \(line {line}\): Expected `int` >= 0"):
        load_scenario_text(text, "seed.toml")
