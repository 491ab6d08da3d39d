"""Point-mass multi-vehicle runs of DRCA, judged by an oracle that is not DRCA.

Oracle: the centre distances of the recorded positions, by scipy (>= r_i + r_j: no overlap),
and arrival times against free-flight times (distance / speed, closed form). Bounds: every
agent within LIVENESS_FACTOR x its own free-flight time (no deadlock, no agent starved; loose
on purpose, a test of liveness, not of tuning); and for the symmetric encounters also the
issue's goal, the last arrival within 1.3 x the longest free-flight time. The right-hand rule
is judged on the trajectories too: the bearing of p_j - p_i, unwrapped over the run.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import pdist

from agent.avoidance import Drca, NoAvoidance
from agent.avoidance.pointmass import RunResult, Scenario, circle, crossing, simulate

TIME_FACTOR = 1.3
LIVENESS_FACTOR = 2.0


def _check(scenario: Scenario, makespan: bool = True) -> RunResult:
    result = simulate(scenario, lambda i: Drca(), record=True)
    assert result.positions_m is not None
    closest = min(float(pdist(frame).min()) for frame in result.positions_m)
    assert closest >= 2 * scenario.radius_m
    free = np.linalg.norm(scenario.goals_m - scenario.starts_m, axis=1) / scenario.max_speed_mps
    assert not np.isnan(result.arrival_s).any()
    assert np.all(result.arrival_s <= LIVENESS_FACTOR * free + scenario.dt_s)
    if makespan:
        assert result.arrival_s.max() <= TIME_FACTOR * free.max() + scenario.dt_s
    return result


def test_four_meet_at_a_crossing() -> None:
    starts = np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 0.0], [0.0, 1.0]])
    _check(Scenario("four", starts, -starts))


def test_a_ring_of_eight_swaps_to_the_antipodes() -> None:
    _check(circle(8, circle_m=1.5))


def test_a_ring_of_twelve_passes_everyone_on_the_right() -> None:
    """A roundabout: in the antipodal swap the bearing of p_j - p_i ends reversed, so it turns
    by an odd multiple of pi; passing on the right (each sees the other go round it
    counterclockwise) is +pi for every pair, passing on the left -pi."""
    result = _check(circle(12))
    assert result.positions_m is not None
    d = result.positions_m[:, None, :, :] - result.positions_m[:, :, None, :]
    bearing = np.unwrap(np.arctan2(d[..., 1], d[..., 0]), axis=0)
    turn = (bearing[-1] - bearing[0])[np.triu_indices(12, k=1)]
    # Arrival within 0.01 m of antipodal goals on a 2.6 m circle: the end bearing is pi off
    # the start to within a few mrad; 0.1 rad separates +pi from any other odd multiple.
    np.testing.assert_allclose(turn, np.pi, atol=0.1)


def test_a_ring_of_six_in_3d_swaps_to_the_antipodes() -> None:
    _check(circle(6, dim=3, circle_m=1.2))


@pytest.mark.parametrize("seed", [3, 4])
def test_random_crossing_of_a_square(seed: int) -> None:
    # 12 agents crossing a 4 m square: starts and goals 3 radii apart, so some cross the
    # goals where others already park; the makespan is not held to the 1.3 goal here.
    _check(crossing(12, np.random.default_rng(seed), side_m=4.0), makespan=False)


def test_the_oracle_sees_overlap_without_avoidance() -> None:
    """The same check fails for the pass-through: head-on discs go through each other."""
    starts = np.array([[-1.0, 0.0], [1.0, 0.0]])
    result = simulate(Scenario("pair", starts, -starts), lambda i: NoAvoidance(), record=True)
    assert result.positions_m is not None
    assert min(float(pdist(f).min()) for f in result.positions_m) < 2 * 0.09
