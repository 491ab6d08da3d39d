"""The follow stage (agent/pipeline/follow.py) in closed loop with the test's own unicycle,
and the mission's Follow transitions. The target's motion and the vehicle's kinematics are
integrated here (x += v cos(yaw) dt, ...), not by the sim or the stage."""

from __future__ import annotations

import math
from typing import Any

import pytest

from agent.mission import Effect, Mission
from agent.pipeline.follow import Following, FollowInput
from messages.command import Follow, Release
from messages.header import Header
from messages.scenario import Box, MapSpec
from messages.scenario_follow import FollowSpec
from messages.sightings import TargetSighting
from messages.sim import CameraFrame, Fix
from messages.vehicle import Mode

NS = 1_000_000_000
DT_S = 0.05  # the sim's tick
CAMERA_EVERY = 2  # ticks: the camera's 10 Hz
AXLE_M, MAX_WHEEL_MPS = 0.15, 0.45  # the default robot: 15 rad/s x 0.03 m
# the gains the follow scenario uses for this robot (tests/sim/follow_run.py)
SPEC = FollowSpec(d_trail_m=1.0, k_hd_per_s=0.5, k_hphi_mps_per_rad=0.1, d0_m=0.5, k_obst=0.02)
OPEN = MapSpec(width_m=40.0, height_m=20.0)


def frame(t_s: float, x: float, y: float, target: str = "F1", kind: str = "free_agent") -> Any:
    fix = Fix(object_kind=kind, object_id=target, x_m=x, y_m=y)  # type: ignore[arg-type]
    stamp = round(t_s * NS)
    header = Header(stamp_ns=stamp, sender="sim/0", seq=0)
    return CameraFrame(header=header, capture_ns=stamp, fixes=(fix,), position_std_m=0.01)


def closed_loop(
    stage: Following,
    pose: tuple[float, float, float],
    target_xy: tuple[float, float],
    target_v: tuple[float, float],
    seconds: float,
) -> list[float]:
    """Drive the stage's commands on a unicycle; the target moves at target_v (m/s). Returns
    D at every tick."""
    x, y, yaw = pose
    tx, ty = target_xy
    distances = []
    for k in range(round(seconds / DT_S)):
        t = k * DT_S
        if k % CAMERA_EVERY == 0:
            stage.add_frame(frame(t, tx, ty))
        command = stage.step(FollowInput((x, y, yaw), t))
        v, w = (command.speed_mps, command.turn_rate_radps) if command else (0.0, 0.0)
        x, y, yaw = x + v * math.cos(yaw) * DT_S, y + v * math.sin(yaw) * DT_S, yaw + w * DT_S
        tx, ty = tx + target_v[0] * DT_S, ty + target_v[1] * DT_S
        distances.append(math.hypot(tx - x, ty - y))
    return distances


def stage(spec: FollowSpec = SPEC, world: MapSpec = OPEN) -> Following:
    following = Following(spec, world, AXLE_M, MAX_WHEEL_MPS)
    following.start("F1")
    return following


def test_a_target_driving_away_is_trailed_at_d_trail() -> None:
    # From D = 2 m behind a target driving straight on at 0.2 m/s. Along the axis the law
    # gives dD/dt = -k_hd (D - d_trail): after 30 s, 1 m x exp(-15) = 3e-7 m. The filter's
    # estimate of a constant velocity converges (no steady-state bias), so what remains is
    # its transient and the wheel limit at the start: 2 cm is 2 % of d_trail.
    distances = closed_loop(stage(), (1.0, 10.0, 0.0), (3.0, 10.0), (0.2, 0.0), 30.0)
    assert abs(distances[-1] - SPEC.d_trail_m) < 0.02
    assert min(distances) > 0.9  # it never overshoots into the target


def test_a_target_coming_back_is_given_way_by_driving_back() -> None:
    # The target drives at the vehicle at 0.15 m/s from d_trail. With V_free the velocity
    # along the axis (negative here) the law backs off; the filter needs a few fixes to learn
    # the velocity (it starts at 0): at 0.15 m/s for about 1 s, D may drop by 0.15 m.
    distances = closed_loop(stage(), (5.0, 10.0, 0.0), (6.0, 10.0), (-0.15, 0.0), 15.0)
    assert min(distances) > 0.8
    assert abs(distances[-1] - SPEC.d_trail_m) < 0.05


def test_without_reverse_it_waits_instead() -> None:
    no_reverse = stage(FollowSpec(**{**_fields(SPEC), "allow_reverse": False}))
    no_reverse.add_frame(frame(0.0, 5.5, 10.0))
    command = no_reverse.step(FollowInput((5.0, 10.0, 0.0), 0.0))
    assert command is not None and command.speed_mps == 0.0  # 0.5 m < d_trail: eq. 3 < 0


def _fields(spec: FollowSpec) -> dict[str, Any]:
    return {name: getattr(spec, name) for name in spec.__struct_fields__}


def test_it_turns_toward_a_target_to_its_left() -> None:
    following = stage()
    following.add_frame(frame(0.0, 5.0, 12.0))
    command = following.step(FollowInput((5.0, 10.0, 0.0), 0.0))
    assert command is not None and command.turn_rate_radps > 0.0  # CCW


def test_a_box_beside_it_turns_it_away() -> None:
    # A box 0.2 m to the left of a vehicle heading at its target straight ahead: the field
    # (eq. 5-7) turns it right (clockwise), where without the box it drives straight on.
    box = Box(xmin_m=4.0, ymin_m=10.2, xmax_m=6.0, ymax_m=11.0)
    walled = stage(world=MapSpec(width_m=40.0, height_m=20.0, obstacles=(box,)))
    free = stage()
    for following in (walled, free):
        following.add_frame(frame(0.0, 7.0, 10.0))
    pose = (5.0, 10.0, 0.0)
    beside = walled.step(FollowInput(pose, 0.0))
    alone = free.step(FollowInput(pose, 0.0))
    assert beside is not None and alone is not None
    assert alone.turn_rate_radps == pytest.approx(0.0, abs=1e-9)
    assert beside.turn_rate_radps < -0.1


def test_another_vehicle_ahead_turns_it_too() -> None:
    following = stage()
    following.add_frame(frame(0.0, 8.0, 10.0))
    pose = (5.0, 10.0, 0.0)
    command = following.step(FollowInput(pose, 0.0, others_xy=((5.3, 10.05),)))
    assert command is not None and abs(command.turn_rate_radps) > 0.1


def test_only_its_target_s_fixes_and_sightings_count() -> None:
    following = stage()
    following.add_frame(frame(0.0, 6.0, 10.0, target="F2"))
    following.add_frame(frame(0.0, 6.0, 10.0, kind="target", target="F1"))
    anonymous = TargetSighting(target_id="", x_m=6.0, y_m=10.0, stamp_ns=0, noise_std_m=0.05)
    following.add_sightings([anonymous])
    assert following.step(FollowInput((5.0, 10.0, 0.0), 0.0)) is None
    own = TargetSighting(target_id="F1", x_m=8.0, y_m=10.0, stamp_ns=0, noise_std_m=0.05)
    following.add_sightings([own])
    command = following.step(FollowInput((5.0, 10.0, 0.0), 0.0))
    assert command is not None and command.speed_mps > 0.0  # 3 m away: closing in


def test_it_coasts_then_stands_still_when_the_target_is_unseen() -> None:
    following = stage()
    following.add_frame(frame(0.0, 8.0, 10.0))
    pose = (5.0, 10.0, 0.0)
    assert following.step(FollowInput(pose, SPEC.coast_s - 0.05)) is not None
    assert following.step(FollowInput(pose, SPEC.coast_s + 0.05)) is None


def test_follow_makes_the_mission_following_and_release_ends_it() -> None:
    mission = Mission()
    header = Header(stamp_ns=0, sender="central/0", seq=0)
    effect = mission.command(Follow(header=header, vehicle_id=1, command_id=1, target_id="F1"))
    assert effect is Effect.START_FOLLOW
    assert mission.mode is Mode.FOLLOWING and mission.task_id == "F1"
    stale = Follow(header=header, vehicle_id=1, command_id=1, target_id="F9")
    assert mission.command(stale) is None and mission.task_id == "F1"
    mission.command(Release(header=header, vehicle_id=1, command_id=2))
    assert mission.mode is Mode.IDLE and mission.task_id == ""


def test_a_follower_with_a_keep_in_stops_at_its_zone_edge_and_keeps_facing_the_target() -> None:
    # Reaction mode (b): the zone is x < 5 m. The target drives on past it at 0.2 m/s; the
    # follower trails it up to the edge and no farther, then turns on the spot to face it.
    # Bounds: the stage cuts any speed whose look-ahead (speed x KEEP_IN_S + the margin)
    # leaves the zone, so the vehicle's centre never crosses x = 5; it gets to within that
    # look-ahead at the cruise the law asks near the edge (at most the wheel limit, 0.45 m/s):
    # x > 5 - (0.45 x 1 + 0.2) m. Without the keep-in it crosses (the law's own behaviour).
    edge_m = 5.0
    kept = stage()
    kept.inside = lambda x_m, y_m: x_m < edge_m
    free = stage()
    poses: dict[str, list[tuple[float, float, float]]] = {"kept": [], "free": []}
    for name, following in (("kept", kept), ("free", free)):
        x, y, yaw = 2.0, 10.0, 0.0
        tx, ty = 3.5, 10.0
        for k in range(round(40.0 / DT_S)):
            t = k * DT_S
            if k % CAMERA_EVERY == 0:
                following.add_frame(frame(t, tx, ty))
            command = following.step(FollowInput((x, y, yaw), t))
            v, w = (command.speed_mps, command.turn_rate_radps) if command else (0.0, 0.0)
            x, y, yaw = x + v * math.cos(yaw) * DT_S, y + v * math.sin(yaw) * DT_S, yaw + w * DT_S
            tx, ty = tx + 0.2 * DT_S, ty + 0.02 * math.sin(t) * DT_S
            poses[name].append((x, y, yaw))
    assert max(p[0] for p in poses["kept"]) < edge_m
    assert poses["kept"][-1][0] > edge_m - (MAX_WHEEL_MPS * 1.0 + 0.2)
    x, y, yaw = poses["kept"][-1]
    bearing = math.atan2(ty - y, tx - x)
    assert abs(math.atan2(math.sin(bearing - yaw), math.cos(bearing - yaw))) < math.radians(10)
    assert max(p[0] for p in poses["free"]) > edge_m + 3.0  # it trails the target on
