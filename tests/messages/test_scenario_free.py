"""The scenario's [[free_agents]] and [detection] sections: defaults, the model's parameters,
and bad input named by field and line."""

from __future__ import annotations

import dataclasses
import math

import pytest

from messages.scenario import ScenarioError, load_scenario_text
from messages.validate import check_scenario
from sim.targets.detection import DownwardSensor, GroundSensor
from sim.targets.free_agent import FreeAgentParams

BASE = """\
name = "free"
seed = 3

[map]
width_m = 10.0
height_m = 8.0
obstacles = [{ xmin_m = 4.0, ymin_m = 3.0, xmax_m = 6.0, ymax_m = 5.0 }]

[[vehicles]]
id = 1
x_m = 1.0
y_m = 1.0

[[targets]]
id = "T1"
x_m = 8.0
y_m = 1.0
"""

AGENTS = """
[[free_agents]]
id = "F1"
x_m = 2.0
y_m = 6.0
yaw_rad = 0.5
appear_at_s = 4.0

[[free_agents]]
id = "F2"
x_m = 8.0
y_m = 6.0
max_speed_mps = 0.6
min_speed_mps = 0.3
"""

DETECTION = """
[detection.ground]
range_m = 3.0
fov_deg = 60.0
noise_std_m = 0.1
detection_prob = 0.5
report_ids = false

[detection.quadrotor]
half_angle_deg = 20.0
"""


def test_the_sections_decode_with_their_defaults() -> None:
    scenario = load_scenario_text(BASE + AGENTS + DETECTION)
    first, second = scenario.free_agents
    assert (first.id, first.x_m, first.y_m, first.yaw_rad, first.appear_at_s) == (
        "F1",
        2.0,
        6.0,
        0.5,
        4.0,
    )
    assert (second.min_speed_mps, second.max_speed_mps, second.appear_at_s) == (0.3, 0.6, 0.0)
    ground = scenario.detection.ground
    assert (ground.range_m, ground.fov_deg, ground.noise_std_m) == (3.0, 60.0, 0.1)
    assert (ground.detection_prob, ground.report_ids) == (0.5, False)
    assert scenario.detection.quadrotor.half_angle_deg == 20.0
    check_scenario(scenario, BASE + AGENTS + DETECTION, "s.toml", 0.1)  # possible


def test_the_defaults_are_the_models_defaults() -> None:
    """The scenario's defaults and the pure cores' (sim/targets/) must not drift apart: an
    agent with only an id and a position moves as FreeAgentParams() says."""
    scenario = load_scenario_text(BASE + AGENTS)
    spec = scenario.free_agents[0]
    for field in dataclasses.fields(FreeAgentParams):
        assert getattr(spec, field.name) == field.default, field.name
    ground, down = scenario.detection.ground, scenario.detection.quadrotor
    assert math.radians(ground.fov_deg) == pytest.approx(GroundSensor().fov_rad)
    assert (ground.range_m, ground.noise_std_m) == (GroundSensor().range_m, 0.05)
    assert math.radians(down.half_angle_deg) == pytest.approx(DownwardSensor().half_angle_rad)
    assert load_scenario_text(BASE).free_agents == ()  # old scenarios: none


def _line_of(text: str, needle: str) -> int:
    return text.splitlines().index(needle) + 1


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("x_m = 8.0\ny_m = 6.0\nmax", 'x_m = "east"\ny_m = 6.0\nmax', "free_agents[1].x_m"),
        ("appear_at_s = 4.0", "appear_at_s = -1.0", "free_agents[0].appear_at_s"),
        ("max_speed_mps = 0.6", "max_speed_mps = inf", "free_agents[1].max_speed_mps"),
        ("max_speed_mps = 0.6", "max_sped_mps = 0.6", "free_agents[1].max_sped_mps"),
        ('id = "F1"', 'id = "F 1"', "free_agents[0].id"),
        ("fov_deg = 60.0", "fov_deg = 400.0", "detection.ground.fov_deg"),
        ("detection_prob = 0.5", "detection_prob = 1.5", "detection.ground.detection_prob"),
        ("noise_std_m = 0.1", "noise_std_m = nan", "detection.ground.noise_std_m"),
        ("half_angle_deg = 20.0", "half_angle_deg = 90.0", "detection.quadrotor.half_angle_deg"),
        ("range_m = 3.0", "rnage_m = 3.0", "detection.ground.rnage_m"),
    ],
)
def test_bad_fields_are_named_with_their_line(old: str, new: str, field: str) -> None:
    text = BASE + AGENTS + DETECTION
    assert old in text
    bad = text.replace(old, new, 1)
    with pytest.raises(ScenarioError) as err:
        load_scenario_text(bad, "bad.toml")
    message = str(err.value)
    assert f"field `{field}`" in message, message
    wanted = _line_of(bad, new.split("\n")[0])  # the line of the field, found independently
    assert f"(line {wanted})" in message, message


def test_speed_bounds_that_contradict_are_refused() -> None:
    text = (BASE + AGENTS).replace("min_speed_mps = 0.3", "min_speed_mps = 0.9")
    with pytest.raises(ScenarioError, match=r"free_agents\[1\].*min_speed_mps.*max_speed_mps"):
        load_scenario_text(text, "bad.toml")


@pytest.mark.parametrize(
    ("old", "new", "field", "needle"),
    [
        ('id = "F2"', 'id = "T1"', "free_agents[1].id", "also a target's id"),
        ('id = "F2"', 'id = "1"', "free_agents[1].id", "also a vehicle's id"),
        ('id = "F2"', 'id = "F1"', "free_agents[1].id", "also another free agent's id"),
        # inside the box 4..6 x 3..5
        ("x_m = 2.0\ny_m = 6.0", "x_m = 5.0\ny_m = 4.0", "free_agents[0].x_m", "inside"),
        # 0.1 m from the edge: closer than clearance_m / 2 = 0.2 m (the model's guarantee)
        ("x_m = 2.0\ny_m = 6.0", "x_m = 0.1\ny_m = 6.0", "free_agents[0].x_m", "edge"),
        # a scripted route whose leg from (2, 6) to (8, 3.5) cuts the box (at x = 5, y = 4.75)
        (
            "appear_at_s = 4.0",
            "appear_at_s = 4.0\nroute = [[2.0, 7.0], [8.0, 3.5]]",
            "free_agents[0].route[1].x_m",
            "leg to waypoint 1",
        ),
    ],
)
def test_impossible_free_agents_name_the_field(old: str, new: str, field: str, needle: str) -> None:
    text = (BASE + AGENTS).replace(old, new, 1)
    scenario = load_scenario_text(text, "bad.toml")
    with pytest.raises(ScenarioError) as err:
        check_scenario(scenario, text, "bad.toml", 0.1)
    message = str(err.value)
    assert f"field `{field}`" in message and needle in message, message
