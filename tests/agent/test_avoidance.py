"""DRCA on pairs and single steps: head-on, crossing, overtaking, 3D, priorities, stale data,
occupied cells, limits, deadlock reports.

Oracles: the simulated positions themselves (centre distances by scipy, never by the code under
test), the closed-form extrapolation of a stale state, the caller's own is_free, the params'
bounds. Time bounds: the issue's requirement, at most 1.3 x the free-flight time.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.distance import pdist

from agent.avoidance import AvoidanceParams, Drca, Neighbour, OwnVehicle
from agent.avoidance.geometry import path_frame
from agent.avoidance.pointmass import Scenario, SimSettings, simulate

RADIUS_M = 0.09
# Requirement of issue 8: every vehicle arrives within 1.3 x its free-flight time.
TIME_FACTOR = 1.3


def run(scenario: Scenario, params: AvoidanceParams | None = None, **settings: float):
    result = simulate(scenario, lambda i: Drca(params), SimSettings(**settings), record=True)
    assert result.positions_m is not None
    return result, result.positions_m


def min_distance_m(positions: np.ndarray) -> float:
    """Smallest centre-to-centre distance over all frames and pairs (scipy, not the sim)."""
    return min(float(pdist(frame).min()) for frame in positions)


def assert_safe_and_timely(result, positions: np.ndarray) -> None:
    # No overlap: centres never closer than r_i + r_j.
    assert min_distance_m(positions) >= 2 * RADIUS_M
    assert not np.isnan(result.arrival_s).any()
    assert np.all(result.arrival_s <= TIME_FACTOR * result.free_flight_s + 0.1)


def pair(start_a, goal_a, start_b, goal_b, **kw) -> Scenario:
    starts = np.array([start_a, start_b], float)
    goals = np.array([goal_a, goal_b], float)
    return Scenario("pair", starts, goals, RADIUS_M, **kw)


def test_head_on_pair_passes_on_the_right() -> None:
    result, positions = run(pair((-1, 0), (1, 0), (1, 0), (-1, 0)))
    assert_safe_and_timely(result, positions)
    # Right of +x is -y, right of -x is +y: both keep right, and do deviate.
    assert positions[:, 0, 1].min() < -0.02 and positions[:, 0, 1].max() < 0.01
    assert positions[:, 1, 1].max() > 0.02 and positions[:, 1, 1].min() > -0.01


def test_crossing_at_right_angles() -> None:
    result, positions = run(pair((-1, 0), (1, 0), (0, -1), (0, 1)))
    assert_safe_and_timely(result, positions)


def test_overtaking_a_slower_vehicle() -> None:
    scenario = pair((-1, 0), (3, 0), (-0.6, 0), (1.5, 0), cruise_mps=np.array([0.35, 0.12]))
    result, positions = run(scenario)
    assert_safe_and_timely(result, positions)
    passed = np.flatnonzero(positions[:, 0, 0] > positions[:, 1, 0])
    assert len(passed) > 0  # the fast one got ahead


def test_head_on_in_3d_at_the_same_altitude() -> None:
    result, positions = run(pair((-1, 0, 1), (1, 0, 1), (1, 0, 1), (-1, 0, 1)))
    assert_safe_and_timely(result, positions)


def test_3d_head_on_in_a_narrow_corridor_resolves_vertically() -> None:
    # A corridor 0.1 m wide (cells beyond |y| > 0.05 occupied): the only way is up or down.
    scenario = pair((-1, 0, 1), (1, 0, 1), (1, 0, 1), (-1, 0, 1))
    corridor = _free_in_corridor(0.05)
    result = simulate(scenario, lambda i: _CheckedFree(Drca(), corridor), record=True)
    assert result.positions_m is not None
    assert_safe_and_timely(result, result.positions_m)
    assert np.abs(result.positions_m[:, :, 1]).max() <= 0.05 + 1e-9
    assert np.abs(result.positions_m[:, :, 2] - 1.0).max() > 0.05  # went round vertically


def test_higher_priority_deviates_less() -> None:
    scenario = pair((-1, 0), (1, 0), (1, 0), (-1, 0), priority=np.array([1, 0]))
    result, positions = run(scenario)
    assert_safe_and_timely(result, positions)
    deviation = np.abs(positions[:, :, 1]).max(axis=0)
    assert deviation[0] < deviation[1]


def test_stale_neighbour_is_extrapolated_then_dropped() -> None:
    params = AvoidanceParams(horizon_s=1.0, stale_after_s=0.2, drop_after_s=1.5)
    own = OwnVehicle(0, np.zeros(2), np.array([0.35, 0.0]))
    carrot = np.array([0.3, 0.0])
    # Seen 1 s ago 2 m ahead, coming head on at 1 m/s. Closed form: now at (1, 0), so first
    # contact (0.21 m apart) at (1 - 0.21) / 1.35 = 0.59 s, inside the 1 s horizon; from where
    # it was seen, (2 - 0.21) / 1.35 = 1.33 s, outside it.
    seen = Neighbour(7, np.array([2.0, 0.0]), np.array([-1.0, 0.0]), stamp_s=9.0)
    now_position = seen.position_m + seen.velocity_mps * 1.0
    as_if_fresh = Neighbour(7, seen.position_m, seen.velocity_mps, stamp_s=10.0)
    fresh_at_now = Neighbour(7, now_position, seen.velocity_mps, stamp_s=10.0)
    stale = Drca(params).step(own, carrot, 0.35, [seen], now_s=10.0)
    fresh = Drca(params).step(own, carrot, 0.35, [fresh_at_now], now_s=10.0)
    unextrapolated = Drca(params).step(own, carrot, 0.35, [as_if_fresh], now_s=10.0)
    assert stale.conflicts == (7,) and fresh.conflicts == (7,) and unextrapolated.conflicts == ()
    assert np.allclose(stale.carrot_m, fresh.carrot_m) and stale.speed_mps == fresh.speed_mps
    # The same state 2 s old is older than drop_after_s: ignored.
    dropped = Drca(params).step(own, carrot, 0.35, [seen], now_s=11.0)
    assert dropped.conflicts == () and not dropped.active
    assert np.array_equal(dropped.carrot_m, carrot) and dropped.speed_mps == 0.35


def test_a_moved_carrot_never_lands_in_an_occupied_cell() -> None:
    # Right of the path (y < -0.02) is occupied, so the head-on pair cannot keep right.
    occupied_right = _CountingFree(lambda q: q[1] >= -0.02)
    scenario = pair((-1, 0), (1, 0), (1, 0.1), (-1, 0.1))
    result = simulate(scenario, lambda i: _CheckedFree(Drca(), occupied_right), record=True)
    assert occupied_right.calls > 0
    assert result.positions_m is not None
    assert result.positions_m[:, :, 1].min() >= -0.02 - 1e-9
    assert min_distance_m(result.positions_m) >= 2 * RADIUS_M


def test_nothing_free_but_the_input_carrot_keeps_it() -> None:
    own = OwnVehicle(0, np.zeros(2), np.array([0.35, 0.0]))
    blocker = Neighbour(1, np.array([0.5, 0.0]), np.array([-0.35, 0.0]), 0.0)
    carrot = np.array([0.3, 0.0])
    result = Drca().step(own, carrot, 0.35, [blocker], 0.0, is_free=lambda q: False)
    assert np.array_equal(result.carrot_m, carrot)
    assert result.conflicts == (1,)


@pytest.mark.parametrize("dim", [2, 3])
def test_limits_hold_on_random_encounters(dim: int) -> None:
    rng = np.random.default_rng(42)
    params = AvoidanceParams(max_speed_mps=0.3, max_lateral_offset_m=0.2)
    for _ in range(150):
        position = rng.uniform(-1, 1, dim)
        heading = rng.normal(size=dim)
        heading /= np.linalg.norm(heading)
        carrot = position + 0.3 * heading
        own = OwnVehicle(0, position, rng.uniform(-0.3, 0.3, dim))
        neighbours = [
            Neighbour(k + 1, position + rng.uniform(-1, 1, dim), rng.uniform(-0.3, 0.3, dim), 0.0)
            for k in range(int(rng.integers(1, 8)))
        ]
        preferred = float(rng.uniform(0, 0.5))
        result = Drca(params).step(own, carrot, preferred, neighbours, 0.0)
        assert 0.0 <= result.speed_mps <= min(preferred, 0.3) + 1e-12
        move = result.carrot_m - carrot
        lateral = path_frame(carrot - position) @ move
        along = float(move @ heading)
        # Lateral (and vertical) offset bounded; the carrot only slides back, never past the
        # vehicle: -0.3 <= along <= 0.
        assert np.linalg.norm(lateral) <= 0.2 + 1e-9
        assert -0.3 - 1e-9 <= along <= 1e-9


def test_a_blocked_vehicle_reports_stuck_after_the_bound() -> None:
    params = AvoidanceParams(stuck_after_s=2.0, stuck_progress_m=0.05)
    drca = Drca(params)
    own = OwnVehicle(0, np.zeros(2), np.zeros(2))
    flags = []
    for k in range(60):  # 0.05 s steps, not moving at all
        flags.append(drca.step(own, np.array([0.3, 0.0]), 0.35, [], k * 0.05).stuck)
    first = flags.index(True)
    # Stuck from the first step with now - 0 >= 2.0 s, i.e. step 40, and from then on.
    assert first == 40 and all(flags[first:])


def test_a_moving_vehicle_is_never_stuck() -> None:
    drca = Drca(AvoidanceParams(stuck_after_s=1.0))
    for k in range(100):
        position = np.array([0.35 * 0.05 * k, 0.0])
        own = OwnVehicle(0, position, np.array([0.35, 0.0]))
        assert not drca.step(own, position + [0.3, 0.0], 0.35, [], k * 0.05).stuck


def test_a_stuck_neighbour_is_given_way_to() -> None:
    # A neighbour sits on the path, reciprocal: i expects it to do half; stuck: i does all.
    own = OwnVehicle(0, np.zeros(2), np.array([0.35, 0.0]))
    carrot = np.array([0.3, 0.0])
    sitting = dict(vehicle_id=1, position_m=np.array([0.8, 0.0]), velocity_mps=np.zeros(2))
    shared = Drca().step(own, carrot, 0.35, [Neighbour(**sitting, stamp_s=0.0)], 0.0)
    given = Drca().step(own, carrot, 0.35, [Neighbour(**sitting, stamp_s=0.0, stuck=True)], 0.0)
    assert given.active
    turn = [float(np.linalg.norm(r.carrot_m - carrot)) for r in (shared, given)]
    assert turn[1] > turn[0]


class _CountingFree:
    def __init__(self, rule) -> None:
        self.rule, self.calls = rule, 0

    def __call__(self, point: np.ndarray) -> bool:
        self.calls += 1
        return bool(self.rule(point))


def _free_in_corridor(half_width_m: float):
    return _CountingFree(lambda q: abs(q[1]) <= half_width_m)


class _CheckedFree:
    """Wraps an avoider: passes is_free and checks every returned moved carrot against it."""

    def __init__(self, inner: Drca, is_free) -> None:
        self.inner, self.is_free = inner, is_free

    def step(self, own, carrot_m, preferred_speed_mps, neighbours, now_s, is_free=None):
        result = self.inner.step(
            own, carrot_m, preferred_speed_mps, neighbours, now_s, self.is_free
        )
        if not np.array_equal(result.carrot_m, carrot_m):
            assert self.is_free(result.carrot_m)
        return result


def _stuck_drca() -> Drca:
    """A Drca that has made no progress for stuck_after_s (1 s) and so reports stuck."""
    drca = Drca(AvoidanceParams(stuck_after_s=1.0))
    own = OwnVehicle(5, np.zeros(2), np.zeros(2))
    for k in range(21):
        result = drca.step(own, np.array([0.3, 0.0]), 0.35, [], k * 0.05)
    assert result.stuck
    return drca


def test_between_two_stuck_vehicles_the_higher_id_gives_way() -> None:
    # Both stuck, equal priority: the tie-break by id. Own id 5 against 3 (own gives way in
    # full) and against 9 (the other does): giving way turns further off the path.
    own = OwnVehicle(5, np.zeros(2), np.array([0.35, 0.0]))
    carrot = np.array([0.3, 0.0])
    turn = {}
    for other_id in (3, 9):
        other = Neighbour(other_id, np.array([1.0, 0.0]), np.array([-0.35, 0.0]), 1.05, stuck=True)
        result = _stuck_drca().step(own, carrot, 0.35, [other], 1.05)
        assert result.stuck and result.active
        turn[other_id] = float(np.linalg.norm(result.carrot_m - carrot))
    assert turn[3] > turn[9]
