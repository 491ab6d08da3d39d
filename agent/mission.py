"""The mission: what the vehicle is doing (its Mode), its route and task, and ONE table of
how commands and what the tick finds move it from mode to mode.

TRANSITIONS maps (mode, event) to the next mode and the effect the node carries out. A pair
not in the table is ignored. `None` as next mode means "unchanged until the leg's plan
decides": a leg's start is followed by PATH_OK (-> GOING) or PATH_BLOCKED (-> BLOCKED).
Pure: no transport, no clock; the node plans and tracks, this module only decides.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from agent.pipeline import NS
from messages.command import (
    Drive,
    Follow,
    FollowRoute,
    GoTo,
    Hold,
    Land,
    Patrol,
    Release,
    RouteStop,
)
from messages.vehicle import Mode


class Event(enum.Enum):
    """What happens to a mission."""

    GO_TO = "go_to"  # a GoTo, or a FollowRoute with stops not visited yet: a leg begins
    ALL_VISITED = "all_visited"  # a FollowRoute whose stops were all visited already
    HOLD = "hold"  # command Hold
    LAND = "land"  # command Land
    RELEASE = "release"  # command Release
    PATH_OK = "path_ok"  # the leg's plan, or a replan, found a path
    PATH_BLOCKED = "path_blocked"  # it found none
    ARRIVED = "arrived"  # the route's last stop is reached
    STOP_REACHED = "stop_reached"  # a stop is reached, more remain: the next leg begins
    STOP_REACHED_CENTRAL_LOST = "stop_reached_central_lost"  # ... with central lost: failsafe
    CRITICAL_FAULT = "critical_fault"  # self-diagnosis found a critical fault
    FOLLOW = "follow"  # command Follow: trail a moving target (issue 12)
    PATROL = "patrol"  # command Patrol: the task goes, the zone's loop begins (agent/patrol.py)
    DRIVE = "drive"  # command Drive: the task goes, the operator drives (pipeline/manual.py)


class Effect(enum.Enum):
    """What the node does on a transition."""

    NONE = "none"  # nothing but the mode
    START_LEG = "start_leg"  # plan to the route's first stop (PATH_OK or PATH_BLOCKED follows)
    FOLLOW = "follow"  # follow the new path
    STOP = "stop"  # follow nothing, drop the replanner; the task is kept
    DROP_TASK = "drop_task"  # as STOP, and forget the route and the task
    START_FOLLOW = "start_follow"  # as STOP, then trail the task's target (pipeline/follow.py)
    PATROL = "patrol"  # forget the route and the task, follow the zone's loop
    DRIVE = "drive"  # as DROP_TASK, then drive the operator's setpoints (pipeline/manual.py)


@dataclass(frozen=True)
class Transition:
    next_mode: Mode | None  # None: unchanged (a leg starts, its plan decides)
    effect: Effect


ANY = tuple(Mode)
NOT_LANDED = tuple(m for m in Mode if m is not Mode.LANDED)
GOING = (Mode.GOING,)
MOVING = (Mode.GOING, Mode.PATROLLING)  # following a path
# fmt: off
_ROWS: tuple[tuple[tuple[Mode, ...], Event, Mode | None, Effect], ...] = (
    # from modes  event                            next mode     effect
    (ANY,         Event.GO_TO,                     None,         Effect.START_LEG),
    (ANY,         Event.ALL_VISITED,               Mode.IDLE,    Effect.DROP_TASK),
    (ANY,         Event.HOLD,                      Mode.HOLDING, Effect.STOP),
    (ANY,         Event.LAND,                      Mode.LANDED,  Effect.DROP_TASK),
    (ANY,         Event.RELEASE,                   Mode.IDLE,    Effect.DROP_TASK),
    (ANY,         Event.PATH_OK,                   Mode.GOING,   Effect.FOLLOW),
    (ANY,         Event.PATH_BLOCKED,              Mode.BLOCKED, Effect.STOP),
    (GOING,       Event.ARRIVED,                   Mode.ARRIVED, Effect.STOP),
    (GOING,       Event.STOP_REACHED,              None,         Effect.START_LEG),
    (GOING,       Event.STOP_REACHED_CENTRAL_LOST, Mode.HOLDING, Effect.DROP_TASK),
    (NOT_LANDED,  Event.CRITICAL_FAULT,            Mode.LANDED,  Effect.DROP_TASK),
    (ANY,         Event.FOLLOW,                    Mode.FOLLOWING, Effect.START_FOLLOW),
    (ANY,         Event.PATROL,                    Mode.PATROLLING, Effect.PATROL),
    (NOT_LANDED,  Event.DRIVE,                     Mode.DRIVEN,  Effect.DRIVE),
)
# fmt: on
TRANSITIONS: dict[tuple[Mode, Event], Transition] = {
    (mode, event): Transition(next_mode, effect)
    for modes, event, next_mode, effect in _ROWS
    for mode in modes
}

Command = GoTo | Hold | Land | FollowRoute | Release | Follow | Patrol | Drive


@dataclass
class Mission:
    """The mission's state. route: the stops still to visit, the current one first; visited:
    the target ids reached, in order; arrive_at_s: the rendezvous time of the current task
    (sim s, None: as soon as possible); last_command_id: the newest command taken;
    manual_hold: driven, and the dead-man holds it (no setpoint for its deadman_s)."""

    mode: Mode = Mode.IDLE
    task_id: str = ""
    goal_xy: tuple[float, float] | None = None
    route: list[RouteStop] = field(default_factory=list)
    visited: list[str] = field(default_factory=list)
    arrive_at_s: float | None = None
    last_command_id: int = -1
    manual_hold: bool = False

    def on(self, event: Event) -> Effect:
        """Take the table's transition for (mode, event); the effect is the node's to do."""
        transition = TRANSITIONS.get((self.mode, event))
        if transition is None:
            return Effect.NONE
        if transition.next_mode is not None:
            self.mode = transition.next_mode
        if transition.effect in (Effect.DROP_TASK, Effect.PATROL, Effect.DRIVE):
            self.route, self.task_id, self.goal_xy = [], "", None
        elif transition.effect is Effect.START_LEG:
            stop = self.route[0]
            self.task_id, self.goal_xy = stop.target_id, (stop.x_m, stop.y_m)
        return transition.effect

    def command(self, command: Command) -> Effect | None:
        """A command from central; None for a resend of one already taken."""
        if command.command_id <= self.last_command_id:
            return None
        self.last_command_id = command.command_id
        match command:
            case GoTo():
                self.arrive_at_s = command.arrive_at_ns / NS if command.arrive_at_ns else None
                self.route = [
                    RouteStop(
                        target_id=command.target_id,
                        x_m=command.x_m,
                        y_m=command.y_m,
                        z_m=command.z_m,
                    )
                ]
                return self.on(Event.GO_TO)
            case FollowRoute():
                self.arrive_at_s = None
                self.route = [s for s in command.stops if s.target_id not in self.visited]
                return self.on(Event.GO_TO if self.route else Event.ALL_VISITED)
            case Hold():
                return self.on(Event.HOLD)
            case Land():
                return self.on(Event.LAND)
            case Release():
                return self.on(Event.RELEASE)
            case Follow():
                self.arrive_at_s, self.route, self.goal_xy = None, [], None
                self.task_id = command.target_id
                return self.on(Event.FOLLOW)
            case Patrol():
                self.arrive_at_s = None
                return self.on(Event.PATROL)
            case Drive():
                self.arrive_at_s = None
                return self.on(Event.DRIVE)

    def arrived(self, central_lost: bool) -> Effect:
        """The current stop is reached: note it, then go on to the next one, or stay there;
        with central lost, hold there (failsafe) instead of going on alone."""
        self.visited.append(self.task_id)
        self.route = self.route[1:]
        if self.route and central_lost:
            return self.on(Event.STOP_REACHED_CENTRAL_LOST)
        return self.on(Event.STOP_REACHED if self.route else Event.ARRIVED)


@dataclass
class CentralWatch:
    """Central's presence, for the failsafe: lost_ns is when its token went (sim ns, None
    while it is up); it counts as lost once gone for longer than timeout_s."""

    timeout_s: float
    lost_ns: int | None = None

    def set_alive(self, alive: bool, now_ns: int) -> None:
        if alive:
            self.lost_ns = None
        elif self.lost_ns is None:
            self.lost_ns = now_ns

    def lost(self, now_ns: int | None) -> bool:
        if self.lost_ns is None or now_ns is None:
            return False
        return (now_ns - self.lost_ns) / NS > self.timeout_s
