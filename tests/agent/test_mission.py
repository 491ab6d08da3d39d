"""The mission's mode table (agent/mission.py) against the rules the agent followed before
the table existed (agent/node.py at ca565e1: its `self.mode = ...` assignments), written out
here by hand."""

from __future__ import annotations

import pytest

from agent.mission import TRANSITIONS, Effect, Event, Mission
from messages.command import FollowRoute, GoTo, Hold, Land, RouteStop
from messages.header import Header
from messages.vehicle import Mode

H = Header(stamp_ns=0, sender="central/0", seq=0)
COMMANDS = (Event.GO_TO, Event.ALL_VISITED, Event.HOLD, Event.LAND, Event.RELEASE)
ARRIVALS = (Event.ARRIVED, Event.STOP_REACHED, Event.STOP_REACHED_CENTRAL_LOST)


@pytest.mark.parametrize("mode", list(Mode))
def test_a_command_is_taken_in_every_mode(mode: Mode) -> None:
    expected = {  # the mode each command leads to; None: the leg's plan decides
        Event.GO_TO: None,
        Event.ALL_VISITED: Mode.IDLE,
        Event.HOLD: Mode.HOLDING,
        Event.LAND: Mode.LANDED,
        Event.RELEASE: Mode.IDLE,
    }
    for event in COMMANDS:
        assert TRANSITIONS[(mode, event)].next_mode == expected[event]


@pytest.mark.parametrize("mode", list(Mode))
def test_arrivals_only_while_going_and_a_critical_fault_lands(mode: Mode) -> None:
    for event in ARRIVALS:
        assert ((mode, event) in TRANSITIONS) == (mode is Mode.GOING)
    landing = TRANSITIONS.get((mode, Event.CRITICAL_FAULT))
    if mode is Mode.LANDED:
        assert landing is None  # already down: nothing to do
    else:
        assert landing is not None and landing.next_mode is Mode.LANDED
        assert landing.effect is Effect.DROP_TASK


def test_a_resend_is_ignored_and_land_drops_the_task() -> None:
    mission = Mission()
    goto = GoTo(header=H, vehicle_id=1, command_id=3, target_id="T", x_m=1.0, y_m=2.0)
    assert mission.command(goto) is Effect.START_LEG
    assert (mission.task_id, mission.goal_xy) == ("T", (1.0, 2.0))
    assert mission.command(Hold(header=H, vehicle_id=1, command_id=3)) is None  # a resend
    assert mission.on(Event.PATH_OK) is Effect.FOLLOW and mission.mode is Mode.GOING
    assert mission.command(Hold(header=H, vehicle_id=1, command_id=4)) is Effect.STOP
    assert mission.mode is Mode.HOLDING and mission.task_id == "T"  # holding keeps the task
    assert mission.command(Land(header=H, vehicle_id=1, command_id=5)) is Effect.DROP_TASK
    assert (mission.mode, mission.task_id, mission.goal_xy) == (Mode.LANDED, "", None)


@pytest.mark.parametrize("central_lost", [False, True])
def test_a_stop_reached_goes_on_unless_central_is_lost(central_lost: bool) -> None:
    stops = (RouteStop(target_id="A", x_m=1.0, y_m=0.0), RouteStop(target_id="B", x_m=2.0, y_m=0.0))
    mission = Mission()
    mission.command(FollowRoute(header=H, vehicle_id=1, command_id=1, stops=stops))
    mission.on(Event.PATH_OK)
    effect = mission.arrived(central_lost)
    assert mission.visited == ["A"]
    if central_lost:  # failsafe: hold at A rather than go on alone
        assert (effect, mission.mode, mission.route) == (Effect.DROP_TASK, Mode.HOLDING, [])
    else:
        assert effect is Effect.START_LEG and mission.goal_xy == (2.0, 0.0)
        assert mission.on(Event.PATH_OK) is Effect.FOLLOW
        assert mission.arrived(central_lost) is Effect.STOP and mission.mode is Mode.ARRIVED
        assert mission.task_id == "B"  # arrived: the task is reported until the next one
    again = FollowRoute(header=H, vehicle_id=1, command_id=2, stops=stops[:1])
    assert mission.command(again) is Effect.DROP_TASK and mission.mode is Mode.IDLE
