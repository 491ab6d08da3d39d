"""Commands to one vehicle, from central or the operator: a tagged union on the field "cmd"."""

from __future__ import annotations

from typing import Annotated

import msgspec

from messages.bounds import Metres, Name, Serial, StampNs, VehicleId
from messages.header import Header


class _CommandBase(msgspec.Struct, frozen=True, kw_only=True, tag_field="cmd"):
    """Fields common to every command.

    command_id: unique per issuer; the agent reports the last one it applied in its state.
    """

    header: Header
    vehicle_id: VehicleId
    command_id: Serial


class GoTo(_CommandBase, frozen=True, kw_only=True, tag="goto"):
    """Plan a path to (x_m, y_m) in the world frame and follow it; the task is target_id.

    arrive_at_ns: when set (> 0), the time to arrive (timed carrot); 0 means as fast as allowed.
    z_m: the height (m, world z) a quadrotor is to reach there (an operator's target); None:
        the scenario target's z_m, else the cruise altitude. Ground robots ignore it.
    """

    target_id: Name
    x_m: Metres
    y_m: Metres
    arrive_at_ns: StampNs = 0
    z_m: Metres | None = None


class Hold(_CommandBase, frozen=True, kw_only=True, tag="hold"):
    """Stop where you are and keep the task (resume with a new GoTo)."""


class Land(_CommandBase, frozen=True, kw_only=True, tag="land"):
    """Drop the task, stop and switch the actuators off (ground robots: stop safely)."""


class RouteStop(msgspec.Struct, frozen=True, kw_only=True):
    """One target of a route: its id and position (world frame, m); z_m as in GoTo."""

    target_id: Name
    x_m: Metres
    y_m: Metres
    z_m: Metres | None = None


class FollowRoute(_CommandBase, frozen=True, kw_only=True, tag="route"):
    """Visit these targets in order (many targets per unit, paper Fig. 4), replacing any task.

    The agent reports each target it reaches in VehicleState.visited_ids.
    """

    stops: tuple[RouteStop, ...]


class Release(_CommandBase, frozen=True, kw_only=True, tag="release"):
    """Drop the task and stand still, free for another (a reallocation gave it nothing)."""


# A zone's run lengths: at most this many (messages/zone.py); 4096 runs of up to 3 bytes in
# msgpack are under 13 KB, far below a Zenoh sample's default size (64 KiB batches).
ZONE_RUNS_MAX = 4096
ZoneRuns = Annotated[
    tuple[Annotated[int, msgspec.Meta(ge=0, le=2**31)], ...], msgspec.Meta(max_length=ZONE_RUNS_MAX)
]
GridSide = Annotated[int, msgspec.Meta(ge=1, le=100_000)]


class KeepIn(msgspec.Struct, frozen=True, kw_only=True):
    """A zone of the scenario map's grid that a follower must not leave (reaction mode (b),
    `[central] reaction = "zones"`): the same fields as a Patrol's zone."""

    rows: GridSide
    cols: GridSide
    cell_m: Annotated[float, msgspec.Meta(gt=0, le=1e3)]
    zone_runs: ZoneRuns


class Follow(_CommandBase, frozen=True, kw_only=True, tag="follow"):
    """Trail the free agent target_id (scenario [[free_agents]], issue 12) at the scenario's
    `[follow] d_trail_m`, replacing any task: the agent estimates the target itself from the
    camera's fixes of that id and its own sightings (agent/pipeline/follow.py) and reports
    mode "following" with task_id = target_id until a Release, Hold, Land or new task.

    keep_in: when set, the zone the follower stays in (it stops at the zone's edge rather than
    cross it; central hands the target to the next zone's owner). An agent whose grid differs
    refuses the command."""

    target_id: Name
    keep_in: KeepIn | None = None


class Patrol(_CommandBase, frozen=True, kw_only=True, tag="patrol"):
    """Patrol this zone (surveillance, paper II.C.4), over and over, replacing any task, until
    another command comes. The zone is a set of cells of the scenario map's grid (rows x
    cols cells of cell_m, from the map's origin; agent/planning/grid.py GridSpec.covering):
    zone_runs are the run lengths of the row-major cells, alternately outside and inside the
    zone, starting outside (messages/zone.py). An agent whose grid differs refuses it."""

    rows: GridSide
    cols: GridSide
    cell_m: Annotated[float, msgspec.Meta(gt=0, le=1e3)]
    zone_runs: ZoneRuns


class Drive(_CommandBase, frozen=True, kw_only=True, tag="drive"):
    """Drop the task and follow the operator's manual setpoints (ManualControl on
    vehicle/{vid}/manual, `swarm drive`) until another command: mode "driven"; hold (zero
    speed, VehicleState.manual_hold) while none has come for its deadman_s."""


Command = GoTo | Hold | Land | FollowRoute | Release | Follow | Patrol | Drive
