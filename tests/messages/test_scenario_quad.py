"""The scenario's quadrotor fields: defaults keep old files meaning what they meant; bad values
name the field and the line."""

from __future__ import annotations

import dataclasses
import math

import msgspec
import pytest

from agent.config import agent_config
from messages.scenario import QuadrotorSpec, ScenarioError, load_scenario_text
from sim.vehicles.quad_sensors import BatteryParams
from sim.vehicles.quadrotor import QuadrotorParams

TEXT = """name = "q"
[map]
width_m = 10.0
height_m = 10.0
obstacles = [
  { xmin_m = 1.0, ymin_m = 1.0, xmax_m = 2.0, ymax_m = 2.0 },
  { xmin_m = 3.0, ymin_m = 1.0, xmax_m = 4.0, ymax_m = 2.0, height_m = 1.5 },
]
[[vehicles]]
id = 1
x_m = 5.0
y_m = 5.0
[[vehicles]]
id = 2
kind = "quadrotor"
x_m = 6.0
y_m = 5.0
[[targets]]
id = "T1"
x_m = 8.0
y_m = 8.0
[quadrotor]
mass_kg = 0.53
"""


def test_defaults_ground_robots_walls_and_the_models_params() -> None:
    scenario = load_scenario_text(TEXT)
    ground, flying = scenario.vehicles
    assert (ground.kind, ground.z_m, flying.kind, flying.z_m) == ("ground", 0.0, "quadrotor", 0.0)
    wall, building = scenario.map.obstacles
    assert wall.top_m == math.inf and building.top_m == 1.5
    assert scenario.targets[0].z_m is None
    # the section's defaults are the model's own (one source of truth each side)
    spec = msgspec.structs.asdict(QuadrotorSpec())
    battery = msgspec.structs.asdict(spec.pop("battery"))
    assert spec == dataclasses.asdict(QuadrotorParams())
    pack = dataclasses.asdict(BatteryParams())
    battery.pop("reserve_fraction")  # a planning margin, not the pack's
    assert battery == {k: v for k, v in pack.items() if k in battery}
    assert set(pack) - set(battery) == {"voltage_noise_std_v"}  # the sensor's, not the pack's
    assert agent_config(scenario).flight.cruise_altitude_m == 2.0


@pytest.mark.parametrize(
    ("old", "new", "field", "line"),
    [
        ('kind = "quadrotor"', 'kind = "blimp"', "vehicles[1].kind", 15),
        ("mass_kg = 0.53", "mass_kg = -1", "quadrotor.mass_kg", 23),
        # a field of an inline table is found at its array's line (the finder is line based)
        ("height_m = 1.5 }", "height_m = 0.0 }", "map.obstacles[1].height_m", 5),
    ],
)
def test_errors_name_the_field_and_line(old: str, new: str, field: str, line: int) -> None:
    with pytest.raises(ScenarioError) as err:
        load_scenario_text(TEXT.replace(old, new, 1), "bad.toml")
    assert f"field `{field}`" in str(err.value)
    assert f"(line {line})" in str(err.value)


@pytest.mark.parametrize(
    ("old", "new", "needle"),
    [
        ("id = 1\nx_m = 5.0", "id = 1\nz_m = 1.0\nx_m = 5.0", "ground robot starts on the ground"),
        ("mass_kg = 0.53", "mass_kg = 5.0", "cannot lift"),
    ],
)
def test_inconsistent_values_say_why(old: str, new: str, needle: str) -> None:
    with pytest.raises(ScenarioError, match=needle):
        load_scenario_text(TEXT.replace(old, new, 1), "bad.toml")
