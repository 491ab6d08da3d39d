"""The launcher's pure parts: scenario checks before anything starts, trimming, free ports."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from messages.scenario import ScenarioError, load_scenario_text
from sim.launcher import DEFAULT_SCENARIO, free_port, trimmed, validate


def test_vehicles_option_keeps_the_first_n_and_everything_else() -> None:
    scenario, text = validate(str(DEFAULT_SCENARIO), 3)
    smaller, smaller_text = trimmed(scenario, text, 3)
    assert [v.id for v in smaller.vehicles] == [1, 2, 3]
    again = load_scenario_text(smaller_text, "trimmed")
    assert again == smaller
    assert again.targets == scenario.targets and again.map == scenario.map


@pytest.mark.parametrize("count", [0, 5])
def test_vehicles_option_out_of_range_is_refused(count: int) -> None:
    with pytest.raises(ScenarioError, match="has 4 vehicles"):
        validate(str(DEFAULT_SCENARIO), count)


def test_a_bad_process_section_is_refused_before_start(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    text = DEFAULT_SCENARIO.read_text()
    assert "\n[central]\n" in text
    bad.write_text(text.replace("\n[central]\n", "\n[central]\nbid_deadline_s = 0\n"))
    with pytest.raises(ScenarioError, match="central.bid_deadline_s"):
        validate(str(bad), None)


def test_free_port_is_bindable() -> None:
    port = free_port()
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", port))
