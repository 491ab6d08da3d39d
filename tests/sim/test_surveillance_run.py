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

from messages.scenario import TargetSpec, load_scenario
from sim.batch import BatchRun

SCENARIO = Path(__file__).resolve().parents[2] / "sim" / "scenarios" / "surveillance.toml"
CRUISE_MPS = 0.35  # [agent.pursuit] max_speed_mps's default (agent/guidance/pure_pursuit.py)
# Pure pursuit slows in turns (its turn-rate limit) and a city loop turns every few metres:
# a lap is driven at no less than half the cruise speed on average (measured: 0.25-0.32 m/s
# over whole runs, tests/campaign/test_surveillance_scenario.py).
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


LONE = """
name = "lone-patrol"
seed = 3
[map]
width_m = 3.0
height_m = 2.0
cell_m = 0.1
obstacles = [{ xmin_m = 1.2, ymin_m = 0.8, xmax_m = 1.8, ymax_m = 1.2 }]
[vehicle]
wheel_radius_m = 0.03
axle_length_m = 0.15
max_wheel_speed_radps = 15.0
body_radius_m = 0.09
[[vehicles]]
id = 1
x_m = 0.4
y_m = 0.4
[detection.ground]
range_m = 0.8
fov_deg = 90.0
[central]
surveillance = true
[success]
reach_radius_m = 0.2
time_limit_s = 200.0
"""


def test_a_lone_unit_drives_its_loop_lap_after_lap_and_sees_its_whole_zone(
    tmp_path: Path,
) -> None:
    """One robot, a 3 m x 2 m yard round one box: its zone is the whole yard. Oracles from
    the sim's truth: the distance it truly drove (at least its way onto the loop and two laps,
    and still patrolling: the loop was started again), and every free cell's centre within
    the lane radius (0.8 sin 45 deg = 0.57 m) of its true track at some tick, with 0.1 m of
    slack for the pursuit's tracking error (the disc the loop is planned for: the box's
    shadow on the sector is not modelled, agent/patrol.py)."""
    path = tmp_path / "lone.toml"
    path.write_text(LONE)
    scenario, _ = load_scenario(path)
    batch = BatchRun(scenario)
    positions: list[tuple[float, float]] = []
    laps_s = 0.0
    while batch.sim.time_s < scenario.success.time_limit_s:
        batch.step()
        pose = batch.sim.truth().vehicles[0]
        positions.append((pose.x_m, pose.y_m))
        patrol = batch.agents[1].patrol
        if patrol is not None and not laps_s:
            # two laps and the way on, at half the cruise speed (LAP_SPEED_MPS's reason)
            laps_s = batch.sim.time_s + (patrol.lead_m + 2 * patrol.coverage.length_m) / (
                LAP_SPEED_MPS
            )
        if laps_s and batch.sim.time_s >= laps_s:
            break
    agent = batch.agents[1]
    assert agent.patrol is not None and agent.patrol.coverage.uncovered_cells == 0
    travelled_m = batch.monitor.travelled_m[1]
    print(
        f"loop {agent.patrol.coverage.length_m:.1f} m, travelled {travelled_m:.1f} m "
        f"in {batch.sim.time_s:.1f} s"
    )
    assert travelled_m >= agent.patrol.lead_m + 2 * agent.patrol.coverage.length_m
    assert agent.mode.value == "patrolling"
    grid = agent.grid
    spec = grid.spec
    rows, cols = np.nonzero(~grid.blocked)
    centres = np.column_stack(
        [spec.origin_x_m + (cols + 0.5) * spec.cell_m, spec.origin_y_m + (rows + 0.5) * spec.cell_m]
    )
    track = np.array(positions)
    radius_m = 0.8 * math.sin(math.radians(45.0))
    # the truth's track may run up to a tracking error off the loop: 0.1 m of slack, stated
    nearest = np.min(
        np.hypot(*(centres[:, None, :] - track[None, ::5, :]).transpose(2, 0, 1)), axis=1
    )
    assert np.all(nearest <= radius_m + 0.1), (
        f"{int(np.sum(nearest > radius_m + 0.1))} cells unseen"
    )
    truth = batch.sim.truth()
    assert truth.collisions == 0 and truth.vehicle_contact_count == 0


def test_a_unit_that_takes_a_target_leaves_the_pool_and_rejoins_it_when_it_arrives() -> None:
    """The surveillance city with one fixed target at 3 s and no free agent: the closest unit
    goes (central's closest mode), the three others share the whole free area meanwhile, and
    once it has arrived the four divide again; the target is truly reached (the monitor)."""
    scenario, _ = load_scenario(SCENARIO)
    target = TargetSpec(id="T1", x_m=3.8, y_m=1.8, appear_at_s=3.0)
    scenario = msgspec.structs.replace(scenario, targets=(target,), free_agents=())
    batch = BatchRun(scenario)
    policy = batch.central.patrols.policy  # type: ignore[union-attr]
    pools: list[tuple[int, ...]] = []
    seen_zones = None
    reached_s = None
    while batch.sim.time_s < 60.0:
        batch.step()
        if policy.zones is not seen_zones and policy.zones is not None:
            seen_zones = policy.zones
            pools.append(seen_zones.unit_ids)
            covered = np.sum([seen_zones.zone(u) for u in seen_zones.unit_ids], axis=0)
            assert np.all(covered[~policy.grid.blocked] == 1)  # every free cell, once
        if reached_s is None and batch.monitor.complete:
            reached_s = batch.sim.time_s
        if reached_s is not None and batch.sim.time_s > reached_s + 2.0:
            break
    assert reached_s is not None
    unit = batch.monitor.targets["T1"].vehicle_id
    others = tuple(u for u in (1, 2, 3, 4) if u != unit)
    print(f"T1 to unit {unit}, reached at {reached_s:.1f} s; pools {pools}")
    assert pools == [(1, 2, 3, 4), others, (1, 2, 3, 4)]
    assert batch.agents[unit].mode.value == "patrolling"  # back on patrol after arriving
