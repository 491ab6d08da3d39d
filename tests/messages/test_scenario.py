"""The scenario schema: the default scenario loads; bad input names the field and the line."""

from __future__ import annotations

from pathlib import Path

import pytest

from agent.config import agent_config
from central.config import central_config
from messages.scenario import ScenarioError, load_scenario, load_scenario_text
from sim.config import sim_config

DEFAULT = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "city_blocks.toml"
TEXT = DEFAULT.read_text()


def test_default_scenario_is_the_issue_s() -> None:
    scenario, _ = load_scenario(DEFAULT)
    assert len(scenario.vehicles) == 4
    assert [t.appear_at_s for t in scenario.targets] == [2.0, 5.0, 8.0]
    sim_config(scenario), agent_config(scenario), central_config(scenario)


@pytest.mark.parametrize(
    ("old", "new", "field", "line"),
    [
        ("x_m = 10.2", 'x_m = "east"', "vehicles[1].x_m", 34),
        ("appear_at_s = 5.0", "appear_at_s = -5.0", "targets[1].appear_at_s", 60),
        ("body_radius_m = 0.09", "body_radus_m = 0.09", "vehicle.body_radus_m", 24),
        ("cell_m = 0.1", "cell_m = 0", "map.cell_m", 10),
    ],
)
def test_errors_name_the_field_and_line(old: str, new: str, field: str, line: int) -> None:
    assert old in TEXT
    with pytest.raises(ScenarioError) as err:
        load_scenario_text(TEXT.replace(old, new, 1), "bad.toml")
    message = str(err.value)
    assert f"field `{field}`" in message
    assert f"(line {line})" in message
    assert message.startswith("bad.toml: ")


def test_process_sections_are_checked() -> None:
    scenario = load_scenario_text(TEXT + "\n[agent.pursuit]\nlookahed_m = 0.3\n", "s.toml")
    with pytest.raises(ScenarioError, match=r"field `agent.pursuit.lookahed_m`"):
        agent_config(scenario, TEXT, "s.toml")
    scenario = load_scenario_text(TEXT + "\n[sim]\ndt_s = -1\n", "s.toml")
    with pytest.raises(ScenarioError, match=r"field `sim.dt_s`"):
        sim_config(scenario, TEXT, "s.toml")


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("name = [", "not valid TOML"),
        (TEXT.replace("id = 3", "id = 2"), "vehicle ids must be unique"),
        (TEXT.replace('id = "T2"', 'id = "T1"'), "target ids must be unique"),
        (
            TEXT.replace("xmax_m = 6.4, ymax_m = 3.2", "xmax_m = 4.0, ymax_m = 3.2"),
            "xmax_m > xmin_m",
        ),
    ],
)
def test_malformed_scenarios_say_why(text: str, needle: str) -> None:
    with pytest.raises(ScenarioError, match=needle):
        load_scenario_text(text, "s.toml")


def test_missing_file_is_a_scenario_error(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="cannot read scenario"):
        load_scenario(tmp_path / "nope.toml")
