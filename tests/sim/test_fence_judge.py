"""The sim judges the geofence from its true state: a body centre inside a keep-out zone
counts one violation per physics sub-step, and a run with any is not safe."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from messages.fence import GeofenceSpec, KeepOutZone
from messages.keys import Keys
from messages.scenario import load_scenario
from sim.config import sim_config
from sim.node import SimNode
from sim.verdict import Referee

SCENARIO = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "geofence.toml"


def test_a_body_centre_in_a_keep_out_zone_is_a_violation_at_every_substep() -> None:
    scenario, _ = load_scenario(SCENARIO)
    config = sim_config(scenario)
    sim = SimNode(scenario, config, Keys("fence"), np.random.default_rng(0))
    referee = Referee(scenario)
    sim.advance({})
    referee.observe(sim.truth())
    assert sim.truth().fence_violations == 0 and referee.safe
    vehicle = sim.vehicles[1]
    vehicle.state = replace(vehicle.state, x_m=3.5, y_m=2.2)  # the diamond's centre
    sim.advance({})
    truth = sim.truth()
    assert truth.fence_violations == config.physics_substeps  # standing still: every sub-step
    referee.observe(truth)
    assert not referee.safe and referee.verdict()["fence_violations"] == truth.fence_violations
    assert sim.fence.first[0][1:] == (1, 0)  # vehicle 1, zone 0


def test_a_run_time_fence_is_judged_from_when_it_comes() -> None:
    scenario, _ = load_scenario(SCENARIO)
    sim = SimNode(scenario, sim_config(scenario), Keys("fence"), np.random.default_rng(0))
    vehicle = sim.vehicles[2]  # at its start (0.9, 3.4): in no zone of the scenario
    sim.advance({})
    assert sim.truth().fence_violations == 0
    around = KeepOutZone(polygon_m=((0.5, 3.0), (1.3, 3.0), (1.3, 3.8), (0.5, 3.8)))
    assert sim.fence.replace(3, GeofenceSpec(keep_out=(around,)))
    assert not sim.fence.replace(3, scenario.geofence)  # a resend: nothing changes
    sim.advance({})
    assert sim.truth().fence_violations == sim_config(scenario).physics_substeps
    assert (vehicle.state.x_m, vehicle.state.y_m) == (0.9, 3.4)
