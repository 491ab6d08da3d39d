"""Issue 12's follow test, in one process (sim/batch.py, lockstep by construction): one free
agent driving in seeded random arcs among four boxes for 120 s of sim time, two ground
robots. Central tracks it from the sightings and the camera, sends the closest idle unit by
path, and that unit trails it (agent/pipeline/follow.py: eq. 3-8, then DRCA and the shield).

Everything is judged from the sim's truth with the test's own geometry (tests/sim/follow_run.py).
A real-process run of 120 s of sim time costs minutes of wall time on 2 cores, hence the
batch runner here; tests/integration/test_follow_process.py checks the real processes for a
few seconds, and tests/campaign/test_follow_campaign.py repeats this over seeds.

Figures at seed 1 (the commit that added this test): mean |D - d_trail| 0.037 m, max 0.137 m,
closest D 0.86 m, no contact, the target never out of every sensor (0.0 s). Over seeds 1-10
(the campaign): mean 0.033-0.063 m, max 0.114-0.405 m (seeds 4 and 10: 0.405, 0.369 m),
closest D 0.60-0.96 m, no contact, never out of sight.
"""

from __future__ import annotations

import pytest

from agent.config import agent_config
from tests.oracles import closest_unit_by_dijkstra
from tests.sim.follow_run import (
    BODY_RADIUS_M,
    D_TRAIL_M,
    FollowFigures,
    follow_scenario,
    run_follow,
)

pytestmark = pytest.mark.slow
SEED = 1
SIM_S = 120.0
SETTLE_S = 10.0  # the approach from 2 m to d_trail: the error decays as exp(-k_hd t), k_hd 0.5/s
# Bounds. Max: the law holds D's error to first order with rate k_hd = 0.5 /s, so a target
# that accelerates along the axis at its max_accel_mps2 (0.2 m/s^2) for long leaves a lag of
# a / k_hd = 0.4 m; 0.1 m more for the filter's noise and the wheel loops' delay.
MAX_ERROR_M = 0.5
# Mean: the issue sets no number; 10 % of d_trail (measured: 0.04-0.05 m over 4 seeds).
MEAN_ERROR_M = 0.1 * D_TRAIL_M
# Out of sight: the follower drives on its own prediction for [follow] coast_s (2 s, the
# default) before it stops; the target must never be out of every sensor longer than that.
UNSEEN_S = 2.0


@pytest.fixture(scope="module")
def figures() -> FollowFigures:
    return run_follow(SEED, SIM_S, SETTLE_S)


def test_the_closest_idle_unit_by_path_follows(figures: FollowFigures) -> None:
    scenario = follow_scenario(SEED)
    starts = {v.id: (v.x_m, v.y_m) for v in scenario.vehicles}
    (agent,) = scenario.free_agents
    inflation_m = scenario.vehicle.body_radius_m + agent_config(scenario).inflation_margin_m
    ranked = closest_unit_by_dijkstra(scenario, inflation_m, starts, (agent.x_m, agent.y_m))
    assert figures.follower == ranked[0][1]
    # confirmed after 3 of the first 5 camera scans (TrackerParams M/N, 10 Hz): the Follow
    # goes out then and the agent takes it on its next tick
    assert figures.following_s is not None and figures.following_s <= 1.0
    assert figures.end_mode is not None and figures.end_mode.value == "following"


def test_it_trails_at_d_trail(figures: FollowFigures) -> None:
    assert figures.end_s >= SIM_S - 0.1
    print(
        f"follow seed {SEED}: mean |D - d_trail| {figures.mean_error_m:.3f} m, max "
        f"{figures.max_error_m:.3f} m, closest D {figures.min_distance_m:.2f} m, longest "
        f"unseen {figures.longest_unseen_s:.2f} s"
    )
    assert figures.mean_error_m <= MEAN_ERROR_M
    assert figures.max_error_m <= MAX_ERROR_M


def test_no_contact_of_any_kind(figures: FollowFigures) -> None:
    assert figures.collisions == 0  # a body into a box or the map's edge (the sim's count)
    assert figures.vehicle_contacts == 0
    assert figures.crashes == 0
    # nor with the target: a free agent has no body in the sim; taken as one like a robot's,
    # two bodies' radii apart
    assert figures.min_distance_m > 2 * BODY_RADIUS_M


def test_the_target_stays_in_some_sensor(figures: FollowFigures) -> None:
    assert figures.longest_unseen_s <= UNSEEN_S
