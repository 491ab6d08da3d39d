"""The follow scenario (issue 12) run in one process, and what the truth says of it.

Shared by tests/sim/test_follow_batch.py (one seed, 120 s of sim time) and the campaign
(tests/campaign/test_follow_campaign.py, many seeds). Every figure is computed here from the
sim's true poses with the test's own geometry (no code of the stage under test): the
distance D, the contacts the sim counted, and whether any vehicle's detection sensor could
see the target (range, field of view and line of sight, from the [detection] parameters).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from messages.scenario import Scenario, load_scenario_text
from messages.vehicle import Mode
from sim.batch import BatchRun

BOXES = [(4.0, 4.5, 5.0, 5.5), (7.0, 1.0, 8.0, 3.0), (8.5, 6.5, 10.0, 7.5), (2.0, 7.5, 3.0, 8.5)]
WIDTH_M, HEIGHT_M = 12.0, 10.0
D_TRAIL_M = 1.0
RANGE_M, FOV_DEG = 5.0, 120.0
BODY_RADIUS_M = 0.09  # [vehicle] body_radius_m, the default


def scenario_text(seed: int) -> str:
    boxes = ", ".join(
        f"{{ xmin_m = {a}, ymin_m = {b}, xmax_m = {c}, ymax_m = {d} }}" for a, b, c, d in BOXES
    )
    # The target is slower than the robots (0.45 m/s wheels, 0.35 m/s cruise) so that they
    # can keep up: 0.25 m/s at most. It starts 2 m ahead of vehicle 1, inside its sector.
    return f"""
name = "follow"
seed = {seed}
[map]
width_m = {WIDTH_M}
height_m = {HEIGHT_M}
obstacles = [{boxes}]
[[vehicles]]
id = 1
x_m = 1.5
y_m = 3.0
[[vehicles]]
id = 2
x_m = 10.5
y_m = 9.0
yaw_rad = 3.14
[[free_agents]]
id = "F1"
x_m = 3.5
y_m = 3.0
yaw_rad = 0.3
min_speed_mps = 0.1
max_speed_mps = 0.25
max_accel_mps2 = 0.2
arc_turn_rate_radps = 0.2
max_turn_rate_radps = 0.6
clearance_m = 0.6
[detection.ground]
range_m = {RANGE_M}
fov_deg = {FOV_DEG}
noise_std_m = 0.05
[follow]
d_trail_m = {D_TRAIL_M}
k_hd_per_s = 0.5
k_hphi_mps_per_rad = 0.1
d0_m = 0.5
k_obst = 0.02
allow_reverse = true
[success]
time_limit_s = 200.0
"""


def follow_scenario(seed: int) -> Scenario:
    return load_scenario_text(scenario_text(seed))


def segment_hits_box(
    a: tuple[float, float], b: tuple[float, float], box: tuple[float, float, float, float]
) -> bool:
    """Liang-Barsky clipping of the segment a-b against the box: True if they meet."""
    (x0, y0), (x1, y1) = a, b
    dx, dy = x1 - x0, y1 - y0
    t0, t1 = 0.0, 1.0
    for p, q in ((-dx, x0 - box[0]), (dx, box[2] - x0), (-dy, y0 - box[1]), (dy, box[3] - y0)):
        if p == 0.0:
            if q < 0.0:
                return False
            continue
        t = q / p
        if p < 0.0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return False
    return True


def visible(pose: tuple[float, float, float], target: tuple[float, float]) -> bool:
    """The ground sensor's rule, written out here: within RANGE_M, within FOV_DEG / 2 of the
    heading, and no box on the line of sight."""
    x, y, yaw = pose
    dx, dy = target[0] - x, target[1] - y
    if math.hypot(dx, dy) > RANGE_M:
        return False
    off = math.atan2(math.sin(math.atan2(dy, dx) - yaw), math.cos(math.atan2(dy, dx) - yaw))
    if abs(off) > math.radians(FOV_DEG) / 2:
        return False
    return not any(segment_hits_box((x, y), target, box) for box in BOXES)


@dataclass
class FollowFigures:
    """What the run showed: the follower and when it first reported following; D's
    error |D - d_trail| after settle_s, its mean and max; the closest D; the contacts; the
    longest time the target was out of every vehicle's sensor (s)."""

    follower: int | None = None
    following_s: float | None = None
    errors_m: list[float] = field(default_factory=list)
    min_distance_m: float = math.inf
    collisions: int = 0
    vehicle_contacts: int = 0
    crashes: int = 0
    longest_unseen_s: float = 0.0
    end_s: float = 0.0
    start_distance_m: float = 0.0
    end_mode: Mode | None = None

    @property
    def mean_error_m(self) -> float:
        return sum(self.errors_m) / len(self.errors_m)

    @property
    def max_error_m(self) -> float:
        return max(self.errors_m)


def run_follow(seed: int, sim_s: float, settle_s: float) -> FollowFigures:
    """Run the scenario for sim_s of sim time; D's errors count from settle_s after the
    vehicle first reports following (the approach from 2 m is not trailing yet)."""
    batch = BatchRun(follow_scenario(seed))
    figures = FollowFigures()
    unseen_since: float | None = None
    dt_s = batch.sim.config.dt_s
    while batch.sim.time_s < sim_s:
        batch.step()
        truth = batch.sim.truth()
        now_s = truth.sim_time_ns / 1e9
        poses = {v.vehicle_id: (v.x_m, v.y_m, v.yaw_rad) for v in truth.vehicles}
        (target,) = truth.free_agents
        txy = (target.x_m, target.y_m)
        if figures.start_distance_m == 0.0:
            figures.start_distance_m = math.dist(poses[1][:2], txy)
        if any(visible(p, txy) for p in poses.values()):
            unseen_since = None
        else:
            unseen_since = now_s - dt_s if unseen_since is None else unseen_since
            figures.longest_unseen_s = max(figures.longest_unseen_s, now_s - unseen_since)
        if figures.follower is None:
            following = [v for v, a in batch.agents.items() if a.mode == Mode.FOLLOWING]
            if following:
                figures.follower, figures.following_s = following[0], now_s
        follower = figures.follower
        if follower is not None:
            distance = math.dist(poses[follower][:2], txy)
            figures.min_distance_m = min(figures.min_distance_m, distance)
            if figures.following_s is not None and now_s >= figures.following_s + settle_s:
                figures.errors_m.append(abs(distance - D_TRAIL_M))
        figures.collisions = truth.collisions
        figures.vehicle_contacts = truth.vehicle_contact_count
        figures.crashes = len(truth.crashes)
        figures.end_s = now_s
    if figures.follower is not None:
        figures.end_mode = batch.agents[figures.follower].mode
    return figures
