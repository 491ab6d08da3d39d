"""Vehicle-vehicle contacts from the sim's true poses (issue 8, item 1)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from messages.header import Header
from messages.keys import Keys
from messages.scenario import MapSpec, Scenario, VehicleSpec
from messages.sim import Actuation
from sim.config import SimConfig
from sim.contacts import ContactTracker, overlapping_pairs
from sim.monitor import RunMonitor
from sim.node import SimNode

KEYS = Keys("t")
H = Header(stamp_ns=0, sender="test/0", seq=0)


def brute_force_pairs(
    positions: np.ndarray, radii: np.ndarray, half_heights: np.ndarray
) -> set[tuple[int, int]]:
    """The oracle: two cylinders overlap iff the horizontal gap and the vertical gap are both
    negative, checked pair by pair with plain floats."""
    found = set()
    for i, j in itertools.combinations(range(len(positions)), 2):
        (xi, yi, zi), (xj, yj, zj) = positions[i], positions[j]
        horizontal_gap = math.hypot(xi - xj, yi - yj) - (radii[i] + radii[j])
        vertical_gap = abs(zi - zj) - (half_heights[i] + half_heights[j])
        if horizontal_gap < 0 and vertical_gap < 0:
            found.add((i, j))
    return found


@pytest.mark.parametrize("seed", range(20))
def test_overlapping_pairs_equal_a_brute_force_check(seed: int) -> None:
    rng = np.random.default_rng(seed)
    count = int(rng.integers(2, 30))
    positions = rng.uniform([0, 0, 0], [3, 3, 1], size=(count, 3))
    radii = rng.uniform(0.05, 0.3, size=count)
    half_heights = rng.uniform(0.02, 0.2, size=count)
    pairs = overlapping_pairs(positions, radii, half_heights)
    assert {(i, j) for i, j, _ in pairs} == brute_force_pairs(positions, radii, half_heights)
    for i, j, depth in pairs:
        gap = math.dist(positions[i][:2], positions[j][:2])
        assert depth == pytest.approx(radii[i] + radii[j] - gap)


def test_vertically_separated_bodies_do_not_touch() -> None:
    # one quadrotor right above another: horizontally coincident, 0.3 m apart vertically
    positions = np.array([[1.0, 1.0, 1.0], [1.0, 1.0, 1.3]])
    assert overlapping_pairs(positions, np.array([0.2, 0.2]), np.array([0.05, 0.05])) == []
    positions[1, 2] = 1.08
    assert len(overlapping_pairs(positions, np.array([0.2, 0.2]), np.array([0.05, 0.05]))) == 1


def test_a_contact_is_one_episode_with_its_deepest_overlap() -> None:
    tracker = ContactTracker()
    radii, heights = np.array([0.1, 0.1]), np.array([0.05, 0.05])
    started = []
    for step, gap in enumerate([0.25, 0.19, 0.15, 0.12, 0.17, 0.21, 0.18]):
        positions = np.array([[0.0, 0.0, 0.0], [gap, 0.0, 0.0]])
        started += tracker.observe(step * 0.1, [4, 2], positions, radii, heights)
    # touching at 0.19 .. 0.17, apart at 0.21, touching again at 0.18: two episodes
    assert len(started) == 2 and len(tracker.episodes) == 2
    first, second = tracker.episodes
    assert (first.vehicle_a, first.vehicle_b) == (2, 4)
    assert first.start_s == pytest.approx(0.1) and not first.ongoing
    assert first.depth_m == pytest.approx(0.2 - 0.12)
    assert second.start_s == pytest.approx(0.6) and second.ongoing


def head_on_scenario() -> Scenario:
    return Scenario(
        name="head-on",
        map=MapSpec(width_m=4.0, height_m=2.0),
        vehicles=(
            VehicleSpec(id=1, x_m=1.0, y_m=1.0, yaw_rad=0.0),
            VehicleSpec(id=2, x_m=3.0, y_m=1.0, yaw_rad=math.pi),
        ),
    )


def test_two_robots_driven_into_each_other_are_seen_touching_by_the_sim() -> None:
    """Both drive straight at each other at full duty: the sim reports one contact, starting
    no later than the first tick at which the true poses overlap (brute force on the truth),
    and the run's monitor fails the run."""
    scenario = head_on_scenario()
    sim = SimNode(scenario, SimConfig(camera_dropout=0.0), KEYS, np.random.default_rng(1))
    monitor = RunMonitor(scenario)
    first_overlap_s = None
    for _ in range(100):
        truth = sim.truth()
        monitor.feed(truth)
        a, b = truth.vehicles
        if first_overlap_s is None and math.hypot(a.x_m - b.x_m, a.y_m - b.y_m) < 0.18:
            first_overlap_s = truth.sim_time_ns / 1e9
        sim.advance(
            {
                v: Actuation(header=H, tick=sim.tick, vehicle_id=v, duty_left=1.0, duty_right=1.0)
                for v in (1, 2)
            }
        )
    assert first_overlap_s is not None
    truth = sim.truth()
    assert truth.vehicle_contact_count == 1
    (contact,) = truth.vehicle_contacts
    assert (contact.vehicle_a, contact.vehicle_b) == (1, 2)
    # checked at every sub-step: the start is within one tick before the first overlapping tick
    assert first_overlap_s - sim.config.dt_s <= contact.start_s <= first_overlap_s
    assert contact.depth_m > 0.0
    monitor.feed(truth)
    summary = monitor.summary()
    assert summary["vehicle_contact_count"] == 1
    assert summary["vehicle_contacts"][0]["pair"] == [1, 2]
    assert not monitor.safe and not monitor.success
    assert any("CONTACT vehicles 1 and 2" in e for e in monitor.events)
