"""The sim's free agents (issue 12 item 1): they stay on the map and out of every box, are
reproducible for a seed, are reported in a vehicle's Sensors exactly when that vehicle can see
them, and are on the camera from their first sighting on.

Oracles: the geometry here is the test's own (point in a closed box, distance to a box,
sampled lines of sight), not the cores' (sim/targets/).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from messages.keys import Keys
from messages.scenario import Scenario, load_scenario_text
from messages.sim import CameraFrame, Sensors, Truth
from sim.config import sim_config
from sim.free_agents import FreeAgents
from sim.node import SimNode

BOXES = [(4.0, 4.5, 5.0, 5.5), (7.0, 1.0, 8.0, 3.0), (8.5, 6.5, 10.0, 7.5)]
WIDTH_M, HEIGHT_M = 12.0, 10.0
CLEARANCE_M = 0.4  # the free agents' clearance_m (the default)
RANGE_M, FOV_DEG, NOISE_M = 6.0, 90.0, 0.05


def scenario_text(seed: int = 7, camera_dropout: float = 0.0) -> str:
    boxes = ", ".join(
        f"{{ xmin_m = {a}, ymin_m = {b}, xmax_m = {c}, ymax_m = {d} }}" for a, b, c, d in BOXES
    )
    return f"""
name = "free-sim"
seed = {seed}
[map]
width_m = {WIDTH_M}
height_m = {HEIGHT_M}
obstacles = [{boxes}]
[[vehicles]]
id = 1
x_m = 2.0
y_m = 5.0
[[free_agents]]
id = "F1"
x_m = 6.0
y_m = 3.0
yaw_rad = 1.0
[[free_agents]]
id = "F2"
x_m = 6.0
y_m = 7.5
yaw_rad = 3.0
max_speed_mps = 1.5
[[free_agents]]
id = "F3"
x_m = 10.5
y_m = 5.0
appear_at_s = 5.0
[detection.ground]
range_m = {RANGE_M}
fov_deg = {FOV_DEG}
noise_std_m = {NOISE_M}
[sim]
camera_dropout = {camera_dropout}
"""


def make_sim(scenario: Scenario, sim_seed: int = 0) -> SimNode:
    return SimNode(scenario, sim_config(scenario), Keys("t"), np.random.default_rng(sim_seed))


def run(sim: SimNode, ticks: int) -> list[list[tuple[str, Any]]]:
    """Every tick's outputs; no actuation (the vehicle stays parked)."""
    outs = []
    for _ in range(ticks):
        outs.append(sim.outputs())
        sim.advance({})
    return outs


def of_type(out: list[tuple[str, Any]], kind: type) -> list[Any]:
    return [m for _k, m in out if isinstance(m, kind)]


def gap_to_box_m(x: float, y: float, box: tuple[float, float, float, float]) -> float:
    """Distance from the point to the closed box (0 inside), written out here on purpose."""
    xmin, ymin, xmax, ymax = box
    dx = xmin - x if x < xmin else (x - xmax if x > xmax else 0.0)
    dy = ymin - y if y < ymin else (y - ymax if y > ymax else 0.0)
    return math.sqrt(dx * dx + dy * dy)


def test_free_agents_stay_on_the_map_and_out_of_every_box() -> None:
    """120 s of sim time (2400 ticks): every true position, and 20 points on every step
    between two of them, is on the map and outside every box; every position keeps the
    clearance_m / 2 that the model promises (sim/targets/free_agent.py, "Guard"), and no step
    is longer than max_speed_mps x dt_s (the model's speed bound)."""
    scenario = load_scenario_text(scenario_text())
    sim = make_sim(scenario)
    dt_s = sim.config.dt_s
    tracks: dict[str, list[tuple[float, float]]] = {}
    for out in run(sim, 2400):
        for agent in of_type(out, Truth)[0].free_agents:
            if agent.appeared:
                tracks.setdefault(agent.agent_id, []).append((agent.x_m, agent.y_m))
    assert sorted(tracks) == ["F1", "F2", "F3"]
    speeds = {a.id: a.max_speed_mps for a in scenario.free_agents}
    for agent_id, track in tracks.items():
        points = np.array(track)
        steps = np.hypot(*np.diff(points, axis=0).T)
        assert steps.max() <= speeds[agent_id] * dt_s + 1e-9, agent_id
        assert steps.sum() > 20.0, agent_id  # it moved (>= 0.2 m/s for most of 115 s)
        for (x0, y0), (x1, y1) in zip(track, track[1:], strict=False):
            for t in np.linspace(0.0, 1.0, 20):
                x, y = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
                assert 0.0 < x < WIDTH_M and 0.0 < y < HEIGHT_M, (agent_id, x, y)
                assert all(gap_to_box_m(x, y, box) > 0.0 for box in BOXES), (agent_id, x, y)
        for x, y in track:
            edge = min(x, y, WIDTH_M - x, HEIGHT_M - y)
            gap = min(gap_to_box_m(x, y, box) for box in BOXES)
            assert min(edge, gap) >= 0.5 * CLEARANCE_M - 1e-9, (agent_id, x, y)


def test_the_trajectories_are_the_seeds_alone() -> None:
    """Two sims of one scenario, even with different generators of their own (the sim's
    noise), give the free agents the same trajectories to the bit; another scenario seed, or
    a run's own seed (`swarm sim --seed`), gives others (so the comparison can fail)."""

    def trajectories(seed: int, sim_seed: int, free_seed: int | None = None) -> list[Any]:
        scenario = load_scenario_text(scenario_text(seed))
        sim = SimNode(
            scenario,
            sim_config(scenario),
            Keys("t"),
            np.random.default_rng(sim_seed),
            free_seed=free_seed,
        )
        return [
            tuple((a.x_m, a.y_m, a.yaw_rad) for a in of_type(out, Truth)[0].free_agents)
            for out in run(sim, 300)
        ]

    first = trajectories(7, 0)
    assert first == trajectories(7, 99)
    assert first == trajectories(7, 0, free_seed=7)
    assert first != trajectories(8, 0)
    assert first != trajectories(7, 0, free_seed=8)


def inside(x: float, y: float, box: tuple[float, float, float, float], grow_m: float) -> bool:
    xmin, ymin, xmax, ymax = box
    return xmin - grow_m <= x <= xmax + grow_m and ymin - grow_m <= y <= ymax + grow_m


def visibility(pose: tuple[float, float, float], x: float, y: float) -> bool | None:
    """Brute force: True when the point is in the sector and clearly in sight, False when it
    is out of the sector or clearly hidden, None when too close to call (within 1 mm of the
    range or the sector's edge, or a sight line within 1 cm of a box's corner).

    Sight line: samples every <= 5 mm. A sample inside a box shrunk by 1 cm: hidden. No sample
    inside any box grown by 1 cm: clear (a segment through a box passes within 2.5 mm of a
    sample, which then lies in the grown box). Else: undecided."""
    vx, vy, yaw = pose
    distance = math.hypot(x - vx, y - vy)
    off_axis_deg = math.degrees(
        abs((math.atan2(y - vy, x - vx) - yaw + math.pi) % math.tau - math.pi)
    )
    if abs(distance - RANGE_M) < 1e-3 or abs(off_axis_deg - FOV_DEG / 2) < 1e-3:
        return None
    if distance > RANGE_M or off_axis_deg > FOV_DEG / 2:
        return False
    samples = np.linspace(0.0, 1.0, max(2, int(distance / 0.005) + 2))
    xs, ys = vx + samples * (x - vx), vy + samples * (y - vy)
    if any(inside(px, py, b, -0.01) for px, py in zip(xs, ys, strict=True) for b in BOXES):
        return False
    if not any(inside(px, py, b, 0.01) for px, py in zip(xs, ys, strict=True) for b in BOXES):
        return True
    return None


def test_sensors_carry_a_sighting_exactly_when_the_agent_is_visible() -> None:
    """60 s, a reading every camera period (10 Hz): at each, the vehicle's Sensors hold a
    sighting of a free agent iff the brute-force check says it is visible (detection_prob 1),
    at most one per agent, named by its id, within 6 noise_std_m of the truth: the error's
    norm is Rayleigh(sigma), P(r > 6 sigma) = exp(-18) = 1.5e-8 per sighting."""
    scenario = load_scenario_text(scenario_text())
    sim = make_sim(scenario)
    pose = (2.0, 5.0, 0.0)  # the parked vehicle (scenario): it never moves without actuation
    seen = hidden = undecided = 0
    errors: list[float] = []
    truth_before: Truth | None = None
    for out in run(sim, 1200):
        sensors = of_type(out, Sensors)[0]
        truth = of_type(out, Truth)[0]
        assert math.hypot(truth.vehicles[0].x_m - pose[0], truth.vehicles[0].y_m - pose[1]) < 1e-9
        if sensors.tick % sim.camera_every:
            assert sensors.sightings == ()  # the sensor reads with the camera only
            continue
        by_id = {s.target_id: s for s in sensors.sightings}
        assert len(by_id) == len(sensors.sightings)
        assert set(by_id) <= {"F1", "F2", "F3"}
        for agent in truth.free_agents:
            verdict = visibility(pose, agent.x_m, agent.y_m) if agent.appeared else False
            if verdict is None:
                undecided += 1
                continue
            assert (agent.agent_id in by_id) == verdict, (sensors.tick, agent)
            if verdict:
                seen += 1
                sighting = by_id[agent.agent_id]
                assert sighting.stamp_ns == sensors.header.stamp_ns
                errors.append(math.hypot(sighting.x_m - agent.x_m, sighting.y_m - agent.y_m))
            else:
                hidden += 1
        truth_before = truth
    assert truth_before is not None
    assert seen > 50 and hidden > 50, (seen, hidden)  # both sides were exercised
    assert undecided < 0.02 * (seen + hidden), undecided
    assert max(errors) <= 6 * NOISE_M
    # the noise is there: the mean norm of a 2D Gaussian error is sigma sqrt(pi / 2); with
    # > 50 samples its standard error is < 0.07 sigma, so +-30 % is > 4 standard errors
    assert abs(np.mean(errors) / (NOISE_M * math.sqrt(math.pi / 2)) - 1.0) < 0.3


def test_the_camera_shows_a_free_agent_from_its_first_sighting_on() -> None:
    scenario = load_scenario_text(scenario_text())
    sim = make_sim(scenario)
    first: dict[str, int] = {}
    shown: dict[str, list[int]] = {}
    frames = 0
    for out in run(sim, 1200):
        for sensors in of_type(out, Sensors):
            for s in sensors.sightings:
                first.setdefault(s.target_id, sensors.tick)
        for frame in of_type(out, CameraFrame):
            frames += 1
            tick = round(frame.capture_ns / sim.dt_ns)
            for fix in frame.fixes:
                if fix.object_kind == "free_agent":
                    shown.setdefault(fix.object_id, []).append(tick)
        truth = of_type(out, Truth)[0]
        for agent in truth.free_agents:
            assert agent.spotted == (agent.agent_id in first), agent
    assert first, "no free agent was ever seen: the test shows nothing"
    assert set(shown) == set(first)
    for agent_id, ticks in shown.items():
        assert ticks[0] == first[agent_id]  # no fix before the first sighting
        # from then on in every frame (camera_dropout 0 here)
        assert len(ticks) == frames - first[agent_id] // sim.camera_every, agent_id


def test_a_quadrotor_sees_the_ground_within_its_footprint() -> None:
    """The downward cone: seen iff within z tan(half angle) of the point below (30 deg: at
    2 m, a 1.155 m disc), whatever the boxes (they do not hide the ground below)."""
    free = FreeAgents.of(load_scenario_text(scenario_text()))
    free.advance(0.0, 0.05)
    radius_m = 2.0 * math.tan(math.radians(30.0))
    rng = np.random.default_rng(1)
    for _ in range(200):
        agent = free.states[int(rng.integers(0, 2))]  # F1 or F2 (F3 appears at 5 s)
        offset = rng.uniform(-1.5, 1.5, 2)
        x, y = agent.x_m + offset[0], agent.y_m + offset[1]
        sightings = free.look([], [(5, x, y, 2.0)], 0).get(5, ())
        ids = {s.target_id for s in sightings}
        for index in (0, 1):
            state, spec = free.states[index], free.specs[index]
            gap = math.hypot(state.x_m - x, state.y_m - y)
            if abs(gap - radius_m) > 1e-6:
                assert (spec.id in ids) == (gap < radius_m), (gap, ids)


def test_a_flying_quadrotors_sensors_carry_what_its_cone_sees() -> None:
    """The sim's wiring of the downward cone: a quadrotor starting at z = 2 m (30 deg: a
    footprint of 2 tan 30 = 1.155 m) has, in its first Sensors, the free agent 0.6 m off the
    point below it and not the one 1.6 m off (both margins > 0.4 m, so the few cm the body
    has fallen by the first reading do not matter); only F1 is spotted."""
    text = """
name = "quad-free"
seed = 1
[map]
width_m = 10.0
height_m = 10.0
[[vehicles]]
id = 4
kind = "quadrotor"
x_m = 5.0
y_m = 5.0
z_m = 2.0
[[free_agents]]
id = "F1"
x_m = 5.6
y_m = 5.0
[[free_agents]]
id = "F2"
x_m = 5.0
y_m = 3.4
[sim]
camera_dropout = 0.0
"""
    sim = make_sim(load_scenario_text(text))
    out = sim.outputs()
    (sensors,) = of_type(out, Sensors)
    assert [s.target_id for s in sensors.sightings] == ["F1"]
    assert [a.spotted for a in of_type(out, Truth)[0].free_agents] == [True, False]
    (frame,) = of_type(out, CameraFrame)
    assert [f.object_id for f in frame.fixes if f.object_kind == "free_agent"] == ["F1"]


def test_a_scripted_free_agent_drives_its_route_at_its_speed_and_stops_at_the_end() -> None:
    # From (1, 1) to (3, 1), then to (3, 4): 5 m at 0.5 m/s. At every tick its true position
    # is the point of the polyline 0.5 m/s x t along it (written out here), and from 10 s on
    # it stands on the last waypoint.
    text = """
name = "scripted"
[map]
width_m = 6.0
height_m = 6.0
[[vehicles]]
id = 1
x_m = 5.0
y_m = 5.0
[[free_agents]]
id = "F1"
x_m = 1.0
y_m = 1.0
max_speed_mps = 0.5
route = [[3.0, 1.0], [3.0, 4.0]]
"""
    sim = make_sim(load_scenario_text(text))
    dt_s = sim.config.dt_s
    for k in range(1, round(12.0 / dt_s)):
        sim.outputs()
        sim.advance({})
        (agent,) = sim.truth().free_agents
        along_m = min(0.5 * k * dt_s, 5.0)
        expected = (1.0 + along_m, 1.0) if along_m <= 2.0 else (3.0, 1.0 + along_m - 2.0)
        assert (agent.x_m, agent.y_m) == pytest.approx(expected, abs=1e-9), k
