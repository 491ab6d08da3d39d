"""An agent forwards its detection sensor's sightings (issue 12): every reading with any
becomes one Sightings on its own key, before its actuation, and central hears them all."""

from __future__ import annotations

from typing import Any

from messages.scenario import load_scenario_text
from messages.sightings import Sightings
from messages.sim import Actuation, Sensors
from sim.batch import BatchRun
from tests.sim.test_free_agents_sim import scenario_text


def test_every_reading_with_sightings_is_forwarded_once_and_heard_by_central() -> None:
    batch = BatchRun(load_scenario_text(scenario_text()))
    readings: list[Sensors] = []
    forwarded: list[tuple[str, Sightings]] = []
    sim_outputs, agent_step = batch.sim.outputs, batch.agents[1].step

    def outputs() -> list[tuple[str, Any]]:
        out = sim_outputs()
        readings.extend(m for _k, m in out if isinstance(m, Sensors) and m.sightings)
        return out

    def step(inbox: list[Any]) -> list[tuple[str, Any]]:
        out = agent_step(inbox)
        kinds = [type(m) for _k, m in out]
        if Sightings in kinds and Actuation in kinds:  # heard before the tick's answer
            assert kinds.index(Sightings) < kinds.index(Actuation)
        forwarded.extend((k, m) for k, m in out if isinstance(m, Sightings))
        return out

    batch.sim.outputs = outputs  # type: ignore[method-assign]
    batch.agents[1].step = step  # type: ignore[method-assign]
    for _ in range(600):  # 30 s (no targets: run() would count the run complete at once)
        batch.step()
    assert len(readings) > 10  # the parked vehicle saw free agents passing by
    assert [m.sightings for _k, m in forwarded] == [r.sightings for r in readings]
    assert [m.header.stamp_ns for _k, m in forwarded] == [r.header.stamp_ns for r in readings]
    assert {k for k, _m in forwarded} == {batch.sim.keys.sightings(1)}
    assert [m.header.seq for _k, m in forwarded] == list(range(len(readings)))
    assert batch.central.sightings_heard == {1: len(readings)}
