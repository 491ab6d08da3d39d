"""Quadrotors on surveillance (issue 12), every node in one process (sim/batch.py): two
quadrotors take off and patrol their zones at the cruise altitude; a free agent appears in
the zone of one; its downward cone spots it, central sends the closest idle unit by path
(checked against scipy's Dijkstra, tests/oracles.py) and that unit trails it from above
(agent/quad_tasks.py) while the other takes the whole area. Judged from the sim's truth.

The full shipped scenario (sim/scenarios/surveillance3d.toml: four quadrotors, three free
agents) is tests/campaign/test_surveillance3d_scenario.py; it costs minutes of wall time."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest

from agent.config import agent_config
from agent.quad_tasks import footprint_radius_m
from messages.scenario import Scenario, load_scenario_text
from messages.vehicle import Mode
from sim.batch import BatchRun
from tests.oracles import closest_unit_by_dijkstra

pytestmark = pytest.mark.slow

CRUISE_M = 3.0
SIM_S = 20.0
SETTLE_S = 3.0  # from the first report of following: the climb-out is done, the gap closed
TEXT = f"""
name = "quad-surveillance"
seed = 2
[map]
width_m = 10.0
height_m = 8.0
cell_m = 0.1
obstacles = [{{ xmin_m = 4.0, ymin_m = 3.0, xmax_m = 6.0, ymax_m = 5.0, height_m = 1.0 }}]
[[vehicles]]
id = 1
kind = "quadrotor"
x_m = 1.0
y_m = 1.0
[[vehicles]]
id = 2
kind = "quadrotor"
x_m = 9.0
y_m = 7.0
[[free_agents]]
id = "F1"
x_m = 2.6
y_m = 1.8
appear_at_s = 4.0
min_speed_mps = 0.1
max_speed_mps = 0.15
clearance_m = 0.6
[detection.quadrotor]
half_angle_deg = 40.0
[agent.flight]
cruise_altitude_m = {CRUISE_M}
[central]
surveillance = true
[success]
time_limit_s = 60.0
[sim]
dt_s = 0.01
camera_rate_hz = 25.0
camera_std_m = 0.01
range_radius_m = 0.0
"""


@dataclass
class QuadFigures:
    follower: int | None = None
    following_s: float | None = None
    at_follow_xy: dict[int, tuple[float, float]] = field(default_factory=dict)  # true, then
    distances_m: list[float] = field(default_factory=list)  # follower to target, horizontal
    patrol_heights_m: list[float] = field(default_factory=list)  # the other, patrolling
    modes: dict[int, set[Mode]] = field(default_factory=dict)
    contacts: int = 0
    raised: list[dict] = field(default_factory=list)


@pytest.fixture(scope="module")
def figures() -> QuadFigures:
    scenario: Scenario = load_scenario_text(TEXT)
    batch = BatchRun(scenario)
    out = QuadFigures(modes={v: set() for v in batch.agents})
    while batch.sim.time_s < SIM_S:
        batch.step()
        truth = batch.sim.truth()
        now_s = truth.sim_time_ns / 1e9
        poses = {p.vehicle_id: p for p in truth.vehicles}
        for vid, agent in batch.agents.items():
            out.modes[vid].add(agent.mode)
            if out.follower is None and agent.mode == Mode.FOLLOWING:
                out.follower, out.following_s = vid, now_s
                out.at_follow_xy = {v: (p.x_m, p.y_m) for v, p in poses.items()}
        (target,) = truth.free_agents
        if out.follower is not None and out.following_s is not None:
            if now_s >= out.following_s + SETTLE_S:
                pose = poses[out.follower]
                out.distances_m.append(math.hypot(pose.x_m - target.x_m, pose.y_m - target.y_m))
                other = poses[3 - out.follower]
                out.patrol_heights_m.append(other.z_m)
        out.contacts = truth.collisions + truth.vehicle_contact_count + len(truth.crashes)
    out.raised = [e for e in batch.monitor.health_events if e["level"] != "ok"]
    return out


def test_the_closest_idle_unit_by_path_follows_from_above(figures: QuadFigures) -> None:
    scenario = load_scenario_text(TEXT)
    (agent,) = scenario.free_agents
    margin_m = agent_config(scenario).flight.inflation_margin_m
    inflation_m = scenario.quadrotor.body_radius_m + margin_m
    # where they were when the follower took the task (a tick after central chose it)
    where = figures.at_follow_xy
    ranked = closest_unit_by_dijkstra(scenario, inflation_m, where, (agent.x_m, agent.y_m))
    radius_m = footprint_radius_m(CRUISE_M, scenario.detection.quadrotor)
    print(
        f"\nfollower {figures.follower} from {figures.following_s} s; horizontal distance "
        f"mean {sum(figures.distances_m) / max(1, len(figures.distances_m)):.2f} m, max "
        f"{max(figures.distances_m, default=math.nan):.2f} m (the cone's radius {radius_m:.2f} m)"
    )
    assert figures.follower == ranked[0][1]
    assert figures.distances_m, "nobody followed"
    # the target never leaves the follower's downward cone (its radius on the ground)
    assert max(figures.distances_m) < radius_m


def test_the_other_patrols_at_the_cruise_altitude(figures: QuadFigures) -> None:
    assert figures.follower is not None
    other = 3 - figures.follower
    assert Mode.PATROLLING in figures.modes[other]
    assert Mode.PATROLLING in figures.modes[figures.follower]
    # the cascade holds the height within 0.3 m in level flight (tests/sim/test_batch_quad.py)
    assert all(abs(z - CRUISE_M) < 0.3 for z in figures.patrol_heights_m)


def test_no_contact_no_crash_no_alarm(figures: QuadFigures) -> None:
    assert figures.contacts == 0
    assert figures.raised == []
