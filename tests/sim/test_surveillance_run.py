"""Surveillance with every node in one process (sim/batch.py): the shipped surveillance
scenario, its idle robots patrolling the zones central gave them, and a free agent that
appears in a patrolled zone spotted in time. Judged from the sim's truth only.

A short run: only the scenario's first free agent (F1, at 5 s), slowed to at most 0.05 m/s
so that it stands for "a target appearing in a zone"; the run ends when it is spotted (the
full scenario is tests/campaign/test_surveillance_scenario.py)."""

from __future__ import annotations

import math
from pathlib import Path

import msgspec
import numpy as np
import pytest
from scipy import ndimage

from messages.scenario import load_scenario
from sim.batch import BatchRun

SCENARIO = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "surveillance.toml"
CRUISE_MPS = 0.35  # [agent.pursuit] max_speed_mps's default (agent/guidance/pure_pursuit.py)
# Pure pursuit slows in turns (its turn-rate limit) and a city loop turns every few metres:
# a lap is driven at no less than half the cruise speed on average (measured here: see the
# printed figure, about 0.3 m/s).
LAP_SPEED_MPS = 0.5 * CRUISE_MPS
# A unit's true position may leave its zone by the loop's own steps out (coverage.py: a
# corner seen from just outside), the pure pursuit's corner cutting and the estimate's error:
# a band of this width (m) around the zone counts as in it.
ZONE_BAND_M = 0.3
IN_ZONE_FRACTION = 0.9  # of every unit's samples after the division, stated


@pytest.fixture(scope="module")
def run() -> tuple[BatchRun, dict[int, list[tuple[float, float]]], float]:
    scenario, _ = load_scenario(SCENARIO)
    first = msgspec.structs.replace(scenario.free_agents[0], min_speed_mps=0.02, max_speed_mps=0.05)
    scenario = msgspec.structs.replace(scenario, free_agents=(first,))
    batch = BatchRun(scenario)
    poses: dict[int, list[tuple[float, float]]] = {v.id: [] for v in scenario.vehicles}
    bound_s = math.inf
    while batch.sim.time_s < min(bound_s, scenario.success.time_limit_s):
        batch.step()
        truth = batch.sim.truth()
        if batch.central.patrols and batch.central.patrols.policy.zones is not None:
            for pose in truth.vehicles:
                poses[pose.vehicle_id].append((pose.x_m, pose.y_m))
        if truth.free_agents[0].spotted:
            break
        if math.isinf(bound_s) and truth.free_agents[0].appeared:
            bound_s = _detection_bound_s(batch, first.appear_at_s, first.x_m, first.y_m)
    return batch, poses, bound_s


def _detection_bound_s(batch: BatchRun, appear_s: float, x_m: float, y_m: float) -> float:
    """A target standing in zone i, within the sensor's lane radius of i's loop, is seen
    within one lap of i's unit once it is on its loop: by appear_s + (lead-in + lap) /
    LAP_SPEED_MPS (the lead-in bounded by the path it was given)."""
    zones = batch.central.patrols.policy.zones  # type: ignore[union-attr]
    assert zones is not None
    spec = batch.central.patrols.policy.grid.spec  # type: ignore[union-attr]
    owner = zones.unit_ids[int(zones.labels[spec.world_to_cell(x_m, y_m)])]
    patrol = batch.agents[owner].patrol
    assert patrol is not None, f"the owner {owner} of the target's zone has no patrol"
    return appear_s + (patrol.lead_m + patrol.coverage.length_m) / LAP_SPEED_MPS


def test_a_free_agent_appearing_in_a_patrolled_zone_is_spotted_in_time(run) -> None:
    batch, _, bound_s = run
    truth = batch.sim.truth()
    spotted_s = batch.monitor.spotting.spotted_s.get("F1")
    print(f"F1 spotted at {spotted_s} s (bound {bound_s:.1f} s)")
    assert spotted_s is not None and spotted_s <= bound_s
    assert truth.collisions == 0 and truth.vehicle_contact_count == 0
    assert batch.monitor.success  # the scenario's own verdict: every free agent spotted
    raised = [e for e in batch.monitor.health_events if e["level"] != "ok"]
    assert raised == [], raised  # no fault injected: any report is a false alarm


def test_every_idle_unit_patrols_its_own_zone(run) -> None:
    batch, poses, _ = run
    policy = batch.central.patrols.policy  # type: ignore[union-attr]
    zones = policy.zones
    assert zones is not None and zones.unit_ids == (1, 2, 3, 4)  # no target: all idle
    assert policy.divisions == 1  # the pool never changed
    spec = policy.grid.spec
    band = math.ceil(ZONE_BAND_M / spec.cell_m)
    travelled = batch.monitor.travelled_m
    for unit, samples in poses.items():
        near = ndimage.binary_dilation(zones.zone(unit), iterations=band)
        inside = [near[spec.world_to_cell(x, y)] for x, y in samples]
        fraction = float(np.mean(inside))
        speed = travelled[unit] / batch.sim.time_s
        print(f"unit {unit}: {fraction:.3f} of {len(samples)} samples in its zone, {speed:.3f} m/s")
        assert fraction >= IN_ZONE_FRACTION
        assert batch.agents[unit].mode.value == "patrolling"
