"""Issue 12's handoff test, reaction mode (b), in one process (sim/batch.py, lockstep by
construction): three ground robots divide a 12 x 6 m map into fixed zones and patrol them; a
scripted free agent ([[free_agents]] route) drives along the bottom from the left edge to
the right one, across the three zones. Central sends the owner of the zone it is in, and
hands it over at each border; each follower stays in its zone (its Follow's keep-in).

Judged from the sim's truth with the test's own geometry: the sensor rule of
tests/sim/follow_run.py (range, field of view, line of sight), the zones central divided
(read once, after they are sent), and the contacts the sim counted.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy import ndimage

from messages.scenario import Scenario, load_scenario_text
from messages.vehicle import Mode
from sim.batch import BatchRun
from sim.plot import plot_trace, zone_masks

pytestmark = pytest.mark.slow

WIDTH_M, HEIGHT_M = 12.0, 6.0
RANGE_M, FOV_DEG = 5.0, 120.0
TARGET_MPS = 0.25
ROUTE = ((0.8, 1.2), (11.2, 1.2))
CRUISE_MPS = 0.35  # [agent.pursuit] max_speed_mps's default
# The target is out of every sensor at a handoff for as long as the new owner needs to bring
# it into its sector: a zone here is about 4 x 6 m, so the owner is at most its diagonal, 7.2
# m, from the border where the target enters, and must close to the sensor's 5 m and face it:
# 2.2 m at the cruise speed (6.3 s) plus a half turn on the spot (pi at 0.45 m/s wheels on a
# 0.16 m axle's worth of turn rate, 5.6 rad/s: under a second). 8 s, stated.
GAP_S = 8.0
# Between the handoff's two commands (the old follower's Release, the owner's Follow: one
# central tick) and the owner's acknowledgement: nobody follows for at most a few ticks of
# 0.1 s; 1 s stated.
NOBODY_FOLLOWS_S = 1.0
# A unit's true position may leave its zone by the patrol loop's own steps out (coverage.py:
# a corner seen from just outside) and the pure pursuit's corner cutting: the band of
# tests/sim/test_surveillance_run.py (0.3 m) counts as in it. A follower's keep-in stops it
# KEEP_IN_MARGIN_M (0.2 m) plus a second of its speed before the edge.
ZONE_BAND_M = 0.3


def scenario_text(seed: int) -> str:
    (x0, y0), *rest = ROUTE
    route = ", ".join(f"[{x}, {y}]" for x, y in rest)
    return f"""
name = "zone-handoff"
seed = {seed}
[map]
width_m = {WIDTH_M}
height_m = {HEIGHT_M}
[[vehicles]]
id = 1
x_m = 2.0
y_m = 3.0
yaw_rad = -2.2
[[vehicles]]
id = 2
x_m = 6.0
y_m = 3.0
[[vehicles]]
id = 3
x_m = 10.0
y_m = 3.0
[[free_agents]]
id = "F1"
x_m = {x0}
y_m = {y0}
max_speed_mps = {TARGET_MPS}
clearance_m = 0.6
route = [{route}]
[detection.ground]
range_m = {RANGE_M}
fov_deg = {FOV_DEG}
noise_std_m = 0.05
[follow]
d_trail_m = 1.0
k_hd_per_s = 0.5
k_hphi_mps_per_rad = 0.1
d0_m = 0.5
k_obst = 0.02
allow_reverse = true
[central]
surveillance = true
reaction = "zones"
[success]
time_limit_s = 200.0
"""


def sees(pose: tuple[float, float, float], target: tuple[float, float]) -> bool:
    """The ground sensor's rule, written out (no boxes on this map)."""
    x, y, yaw = pose
    dx, dy = target[0] - x, target[1] - y
    if math.hypot(dx, dy) > RANGE_M:
        return False
    off = math.atan2(dy, dx) - yaw
    return abs(math.atan2(math.sin(off), math.cos(off))) <= math.radians(FOV_DEG) / 2


@dataclass
class HandoffFigures:
    followers: list[int] = field(default_factory=list)  # in order, from the agents' modes
    longest_unseen_s: float = 0.0
    longest_nobody_s: float = 0.0
    outside_m: dict[int, float] = field(default_factory=dict)  # farthest out of its zone
    contacts: int = 0
    divisions: int = 0
    handoffs: list[tuple[int, int]] = field(default_factory=list)
    log: list[str] = field(default_factory=list)
    end_x_m: float = 0.0
    trace: dict[str, Any] = field(default_factory=dict)  # the monitor's, for swarm plot
    health: list[dict[str, Any]] = field(default_factory=list)  # every change any reported
    zones: dict[int, np.ndarray] = field(default_factory=dict)  # central's, per unit


class _Lines(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.lines: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.lines.append(record.getMessage())


def run_handoff(seed: int) -> HandoffFigures:
    scenario: Scenario = load_scenario_text(scenario_text(seed))
    batch = BatchRun(scenario)
    figures = HandoffFigures()
    policy = batch.central.patrols.policy  # type: ignore[union-attr]
    outside: dict[int, np.ndarray] = {}
    dt_s = batch.sim.config.dt_s
    unseen_since: float | None = None
    nobody_since: float | None = None
    route_s = math.dist(*ROUTE) / TARGET_MPS
    logger, lines = logging.getLogger("zenswarm.central"), _Lines()
    level = logger.level
    logger.setLevel(logging.INFO)  # (setLevel, not .level: the logger caches its checks)
    logger.addHandler(lines)
    try:
        while batch.sim.time_s < route_s + 5.0:
            batch.step()
            truth = batch.sim.truth()
            now_s = truth.sim_time_ns / 1e9
            poses = {v.vehicle_id: (v.x_m, v.y_m, v.yaw_rad) for v in truth.vehicles}
            (target,) = truth.free_agents
            txy = (target.x_m, target.y_m)
            zones = policy.zones
            if zones is not None and not outside:
                cell_m = policy.grid.spec.cell_m
                for unit in zones.unit_ids:  # distance (m) from each cell to the unit's zone
                    outside[unit] = ndimage.distance_transform_edt(~zones.zone(unit)) * cell_m
            spec = policy.grid.spec
            for unit, distance in outside.items():
                row, col = spec.world_to_cell(*poses[unit][:2])
                gone_m = float(distance[row, col])
                figures.outside_m[unit] = max(figures.outside_m.get(unit, 0.0), gone_m)
            following = [v for v, a in sorted(batch.agents.items()) if a.mode == Mode.FOLLOWING]
            if following and (not figures.followers or figures.followers[-1] != following[-1]):
                figures.followers.append(following[-1])
            if figures.followers:  # from the first follow on
                if any(sees(p, txy) for p in poses.values()):
                    unseen_since = None
                else:
                    unseen_since = now_s - dt_s if unseen_since is None else unseen_since
                    figures.longest_unseen_s = max(figures.longest_unseen_s, now_s - unseen_since)
                if following:
                    nobody_since = None
                else:
                    nobody_since = now_s - dt_s if nobody_since is None else nobody_since
                    figures.longest_nobody_s = max(figures.longest_nobody_s, now_s - nobody_since)
            figures.contacts = truth.collisions + truth.vehicle_contact_count + len(truth.crashes)
            figures.end_x_m = target.x_m
    finally:
        logger.removeHandler(lines)
        logger.setLevel(level)
    follow = batch.central.follow
    assert follow is not None
    figures.handoffs = [(h.from_id, h.to_id) for h in follow.handoffs]
    figures.divisions = policy.divisions
    figures.log = [line for line in lines.lines if "handoff" in line]
    figures.trace = json.loads(json.dumps(batch.monitor.trace()))  # as trace.json holds it
    figures.health = batch.monitor.health_events
    assert policy.zones is not None
    figures.zones = {unit: policy.zones.zone(unit) for unit in policy.zones.unit_ids}
    return figures


@pytest.fixture(scope="module")
def figures() -> HandoffFigures:
    return run_handoff(1)


def test_the_target_is_handed_from_zone_to_zone(figures: HandoffFigures) -> None:
    print(
        f"\nfollowers {figures.followers}, handoffs {figures.handoffs}, longest unseen "
        f"{figures.longest_unseen_s:.2f} s, nobody following {figures.longest_nobody_s:.2f} s, "
        f"farthest out of a zone {figures.outside_m}, target ends at x = {figures.end_x_m:.2f}"
    )
    assert figures.end_x_m == pytest.approx(ROUTE[-1][0])  # it drove the whole route
    assert figures.followers == [1, 2, 3]  # left to right, the zones' owners in turn
    assert figures.handoffs == [(1, 2), (2, 3)]
    assert len(figures.log) == 2 and "handoff from vehicle 1" in figures.log[0]


def test_no_gap_longer_than_the_bound(figures: HandoffFigures) -> None:
    assert figures.longest_nobody_s <= NOBODY_FOLLOWS_S
    assert figures.longest_unseen_s <= GAP_S


def test_every_unit_stays_in_its_zone(figures: HandoffFigures) -> None:
    assert figures.divisions == 1  # the zones are fixed: divided once, never again
    assert set(figures.outside_m) == {1, 2, 3}
    assert max(figures.outside_m.values()) <= ZONE_BAND_M


def test_no_contact_and_no_vehicle_ever_reports_a_fault(figures: HandoffFigures) -> None:
    assert figures.contacts == 0
    assert [e for e in figures.health if e["level"] != "ok"] == []


def test_swarm_plot_draws_the_zones_the_track_and_who_followed(
    figures: HandoffFigures, tmp_path: Path
) -> None:
    """The run's trace (what the monitor heard on the bus and the sim's truth) holds the zones
    central divided, cell for cell, the free agent's true track to the route's end, and the
    three followers' stretches in the order of the handoffs; the plot shades the zones."""
    import matplotlib.image

    trace = figures.trace
    masks = zone_masks(trace)
    assert set(masks) == set(figures.zones)
    assert all(np.array_equal(masks[unit], figures.zones[unit]) for unit in masks)
    track = trace["free_agents"]["F1"]
    assert track[-1][1:] == pytest.approx(list(ROUTE[-1]))
    following = trace["following"].items()
    starts = sorted((s[0], int(v)) for v, stretches in following for s in stretches)
    assert [v for _t, v in starts] == [1, 2, 3]
    plot_trace(trace, tmp_path / "zones.png")
    plot_trace({k: v for k, v in trace.items() if k != "zones"}, tmp_path / "plain.png")
    shaded = matplotlib.image.imread(tmp_path / "zones.png")
    plain = matplotlib.image.imread(tmp_path / "plain.png")
    assert shaded.shape == plain.shape and not np.array_equal(shaded, plain)
