"""Central's follow policy (central/follow_policy.py) through CentralNode: a free agent's
track from the camera's fixes or a vehicle's sightings, its confirmation, the closest idle unit
by path sent a Follow (checked against scipy's Dijkstra on the test's own grid graph,
tests/oracles.py, not against the planner), and the Release when nobody sees it any more."""

from __future__ import annotations

from typing import Any

import pytest

from agent.planning.grid import scenario_grid
from central.config import CentralConfig
from central.follow_policy import FollowPolicy
from central.node import CentralNode
from central.tracking.tracker import TrackerParams
from messages.command import Follow, Release
from messages.header import Header
from messages.keys import Keys
from messages.scenario import Scenario, load_scenario_text
from messages.scenario_follow import FollowSpec
from messages.sightings import Sightings, TargetSighting
from messages.sim import CameraFrame, Fix
from messages.vehicle import Mode, VehicleState
from tests.oracles import closest_unit_by_dijkstra

KEYS = Keys("t")
NS = 1_000_000_000
INFLATION_M = 0.2  # body 0.09 + margin 0.11, the defaults
CAMERA_DT_S = 0.1
CONFIRM_SCANS = TrackerParams().confirm_hits  # M of M-of-N: confirmed on the M-th scan
# A wall from the bottom to y = 8 with a gap above: unit 1 is 2 m from the target in a
# straight line but must go round the wall's top (about 13 m); unit 2 is about 7 m away by
# path, unit 3 about 10 m. The closest by path is not the closest in a straight line.
SCENARIO = """
name = "follow-policy"
[map]
width_m = 10.0
height_m = 10.0
obstacles = [{ xmin_m = 4.8, ymin_m = 0.0, xmax_m = 5.2, ymax_m = 8.0 }]
[[vehicles]]
id = 1
x_m = 4.0
y_m = 2.0
[[vehicles]]
id = 2
x_m = 8.5
y_m = 8.5
[[vehicles]]
id = 3
x_m = 1.0
y_m = 9.0
"""
TARGET_XY = (6.0, 2.0)


def header(stamp_ns: int, sender: str) -> Header:
    return Header(stamp_ns=stamp_ns, sender=sender, seq=0)


def state(vid: int, xy: tuple[float, float], mode: Mode = Mode.IDLE, acked: int = -1) -> Any:
    return VehicleState(
        header=header(0, f"agent/{vid}"),
        vehicle_id=vid,
        x_m=xy[0],
        y_m=xy[1],
        yaw_rad=0.0,
        speed_mps=0.0,
        turn_rate_radps=0.0,
        position_std_m=0.01,
        carrot_x_m=xy[0],
        carrot_y_m=xy[1],
        mode=mode,
        task_id="",
        last_command_id=acked,
    )


def frame(t_s: float, with_target: bool = True) -> CameraFrame:
    fixes = (Fix(object_kind="free_agent", object_id="F1", x_m=TARGET_XY[0], y_m=TARGET_XY[1]),)
    stamp = round(t_s * NS)
    return CameraFrame(
        header=header(stamp, "sim/0"),
        capture_ns=stamp,
        fixes=fixes if with_target else (),
        position_std_m=0.01,
    )


def of_type(out: list[tuple[str, Any]], kind: type) -> list[Any]:
    return [m for _k, m in out if isinstance(m, kind)]


def make(
    reaction: str = "closest",
    spec: FollowSpec | None = None,
    followers: tuple[int, ...] = (1, 2, 3),
) -> tuple[CentralNode, Scenario]:
    spec = spec or FollowSpec()
    scenario = load_scenario_text(SCENARIO)
    policy = FollowPolicy(reaction, spec, scenario_grid(scenario.map, INFLATION_M), followers)
    node = CentralNode(CentralConfig(), KEYS, follow=policy)
    for v in scenario.vehicles:
        node.on_alive(v.id, True)
        node.handle(0.0, state(v.id, (v.x_m, v.y_m)))
    return node, scenario


def follows_per_frame(node: CentralNode, frames: int, start_s: float = 0.1) -> list[list[Any]]:
    out = []
    for k in range(frames):
        t = start_s + k * CAMERA_DT_S
        out.append(of_type(node.handle(t, frame(t)), Follow))
    return out


def test_the_closest_idle_unit_by_path_is_sent_once_the_track_is_confirmed() -> None:
    node, scenario = make()
    sent = follows_per_frame(node, CONFIRM_SCANS + 3)
    assert not any(sent[: CONFIRM_SCANS - 1])  # tentative: nobody goes yet
    (follow,) = sent[CONFIRM_SCANS - 1]
    starts = {v.id: (v.x_m, v.y_m) for v in scenario.vehicles}
    ranked = closest_unit_by_dijkstra(scenario, INFLATION_M, starts, TARGET_XY)
    assert ranked[1][0] - ranked[0][0] > 1.0  # no near tie
    assert follow.vehicle_id == ranked[0][1] == 2  # not unit 1, the closest in a line
    assert follow.target_id == "F1"
    assert not any(sent[CONFIRM_SCANS:])  # one follower per target (its resends aside)


def test_sightings_alone_make_a_track_too() -> None:
    node, _ = make()
    sent = []
    for k in range(CONFIRM_SCANS):
        t = 0.1 + k * CAMERA_DT_S
        seen = TargetSighting(
            target_id="F1",
            x_m=TARGET_XY[0],
            y_m=TARGET_XY[1],
            stamp_ns=round(t * NS),
            noise_std_m=0.05,
        )
        node.handle(
            t, Sightings(header=header(round(t * NS), "agent/3"), vehicle_id=3, sightings=(seen,))
        )
        sent += of_type(node.handle(t, frame(t, with_target=False)), Follow)
    assert [f.vehicle_id for f in sent] == [2]


def test_a_busy_unit_or_one_that_cannot_follow_is_not_sent() -> None:
    node, scenario = make(followers=(1, 3))  # 2 is not a ground unit here
    node.handle(0.0, state(3, (1.0, 9.0), Mode.GOING))  # busy
    (follow,) = [f for fs in follows_per_frame(node, CONFIRM_SCANS) for f in fs]
    assert follow.vehicle_id == 1  # the only idle one left, the long way round


def test_reaction_none_sends_nobody() -> None:
    node, _ = make("none")
    assert not any(follows_per_frame(node, 10))


def test_the_follower_is_released_once_the_target_is_unseen_for_release_after_s() -> None:
    release_after_s = 4.0
    node, _ = make(spec=FollowSpec(release_after_s=release_after_s))
    sent = follows_per_frame(node, CONFIRM_SCANS)
    (follow,) = sent[-1]
    last_seen_s = 0.1 + (CONFIRM_SCANS - 1) * CAMERA_DT_S
    node.handle(0.0, state(2, (8.5, 8.5), Mode.FOLLOWING, acked=follow.command_id))
    released_at = None
    for k in range(1, 80):
        t = last_seen_s + k * CAMERA_DT_S
        releases = of_type(node.handle(t, frame(t, with_target=False)), Release)
        if releases:
            assert releases[0].vehicle_id == 2
            released_at = t
            break
    assert released_at is not None
    # the first frame after release_after_s of sim time without the target, not earlier
    assert last_seen_s + release_after_s < released_at <= last_seen_s + release_after_s + 0.11


def test_a_follower_that_goes_silent_is_replaced() -> None:
    node, _ = make()
    sent = follows_per_frame(node, CONFIRM_SCANS)
    assert sent[-1][0].vehicle_id == 2
    node.on_alive(2, False)
    t = 0.1 + CONFIRM_SCANS * CAMERA_DT_S
    (again,) = of_type(node.handle(t, frame(t)), Follow)
    ranked = closest_unit_by_dijkstra(
        load_scenario_text(SCENARIO), INFLATION_M, {1: (4.0, 2.0), 3: (1.0, 9.0)}, TARGET_XY
    )
    assert again.vehicle_id == ranked[0][1]


@pytest.mark.parametrize("field", ["d_trail_m", "release_after_s", "k_obst"])
def test_a_bad_follow_field_is_named(field: str) -> None:
    from messages.scenario import ScenarioError

    with pytest.raises(ScenarioError, match=f"follow.{field}"):
        load_scenario_text(SCENARIO + f"[follow]\n{field} = -1.0\n")


def test_a_unit_sent_to_follow_keeps_its_follow_beside_the_surveillance_zones() -> None:
    """Mode (a) with surveillance on: the follower leaves the idle pool at once (it still
    reports itself free until it acknowledges), so the zones are not sent to it again and its
    Follow is never replaced by a Patrol; the other units are divided among themselves."""
    from central.surveillance.policy import SETTLE_S, SurveillancePolicy
    from messages.command import Patrol

    scenario = load_scenario_text(SCENARIO)
    grid = scenario_grid(scenario.map, INFLATION_M)
    policy = FollowPolicy("closest", FollowSpec(), grid, (1, 2, 3))
    node = CentralNode(CentralConfig(), KEYS, follow=policy, surveillance=SurveillancePolicy(grid))
    for v in scenario.vehicles:
        node.on_alive(v.id, True)
        node.handle(0.0, state(v.id, (v.x_m, v.y_m)))
    patrols: dict[int, list[Any]] = {1: [], 2: [], 3: []}
    follows: list[Any] = []
    frames = CONFIRM_SCANS + round(5 * SETTLE_S / CAMERA_DT_S) + 5
    for k in range(frames):
        t = 0.1 + k * CAMERA_DT_S
        out = node.handle(t, frame(t)) + node.tick(t)
        follows += of_type(out, Follow)
        for p in of_type(out, Patrol):
            patrols[p.vehicle_id].append((t, p))
    assert follows and {f.vehicle_id for f in follows} == {2}  # the closest by path, as above
    sent_at = 0.1 + (CONFIRM_SCANS - 1) * CAMERA_DT_S
    assert [t for t, _p in patrols[2] if t > sent_at + 1e-9] == []
    record = node.board.vehicles[2]
    assert isinstance(record.command, Follow) and record.command.target_id == "F1"
    assert patrols[1] and patrols[3]  # the two others patrol zones of their own
    last_1, last_3 = patrols[1][-1][1], patrols[3][-1][1]
    assert last_1.zone_runs != last_3.zone_runs


def test_the_reaction_switches_at_run_time_and_zones_needs_surveillance() -> None:
    """SetMode.reaction (`swarm mode --reaction`): "none" stops sending followers, "closest"
    sends one again; "zones" without surveillance is refused with a warning, and the status
    says the reaction in force; `[central] reaction = "zones"` alone is refused, naming it."""
    from central.config import central_config
    from messages.central import SetMode
    from messages.scenario import ScenarioError

    node, _ = make()
    switch = lambda reaction: node.handle(  # noqa: E731
        0.05, SetMode(header=header(0, "operator/mode"), mode="auto", reaction=reaction)
    )
    switch("none")
    assert node.status().reaction == "none"
    assert all(f == [] for f in follows_per_frame(node, CONFIRM_SCANS + 2))
    switch("zones")
    assert node.status().reaction == "none"
    assert any("reaction zones refused" in w for w in node.status().warnings)
    switch("closest")
    assert node.status().reaction == "closest"
    follows = [f for fs in follows_per_frame(node, 3, start_s=1.0) for f in fs]
    assert [f.vehicle_id for f in follows] == [2]  # the closest by path, as above
    text = SCENARIO + '[central]\nreaction = "zones"\n'
    with pytest.raises(ScenarioError, match=r"central.*surveillance = true"):
        central_config(load_scenario_text(text), text, "zones.toml")
