"""Central's side of following free agents (issue 12, items 2 and 6(a)).

Tracking: every Sightings message from a fleet vehicle and every free_agent fix of the camera
(the camera shows a free agent once some vehicle saw it) feed one MultiTargetTracker
(central/tracking/tracker.py: a constant-velocity filter per target, tentative -> confirmed
-> lost). One scan per camera frame, at the frame's capture time; a vehicle's sightings of
the same instant that come after the frame go into the next scan (the tracker's reorder
window puts them back in time order).

Reaction "closest" (paper II.C.4 (a)): when a track with an id is confirmed and nobody follows
it, the idle ground unit closest to it by path (central/surveillance/reaction.py
closest_idle_unit: Dijkstra on the inflated grid's free cells) is sent Follow(target_id). An
idle unit is a free one (central/rounds.py free_vehicles: live, no plan, idle or arrived) not
already following. When nobody has seen the target for `[follow] release_after_s`, the
follower gets a Release and is free again. A follower that is lost (silent, dead, critical)
or given other work (its last command is no longer that Follow) stops counting as one, so
the next tick sends another. Meanwhile the surveillance zones (central/patrols.py) are
re-divided among the units left idle.

Reaction "zones" (paper II.C.4 (b)): the surveillance zones are fixed (central/patrols.py
keeps the followers in the pool). The owner of the zone a confirmed track is in
(central/surveillance/reaction.py zone_owner) is sent Follow(target_id) with its zone as the
keep-in, so it stops at the zone's edge. When the track crosses into another zone whose owner
is free, that owner is sent the Follow and the previous follower a Release (it is free, and
central/patrols.py sends it its Patrol again): a handoff, logged and kept in `handoffs`. An
owner that is busy (following another target) or gone leaves the follower as it is.

Reaction "none": tracks are kept, nobody is sent. The reaction can change at run time
(`swarm mode --reaction`, SetMode): the followers sent so far keep their target.
No transport, no clock: times are the sim's (board.sim_ns and the sightings' stamps).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np

from agent.planning.grid import GridSpec, OccupancyGrid
from central.commands import Commands, Out
from central.registry import Board, VehicleRecord
from central.surveillance.division import grid_graph
from central.surveillance.policy import Zones
from central.surveillance.reaction import closest_idle_unit, zone_owner
from central.tracking.tracker import MultiTargetTracker, TrackerParams, TrackStatus
from messages.command import Follow, KeepIn, Release
from messages.scenario import Scenario
from messages.scenario_follow import FollowSpec
from messages.sightings import Sightings
from messages.sim import CameraFrame
from messages.vehicle import HealthLevel
from messages.zone import zone_runs

_LOG = logging.getLogger("zenswarm.central")
NS = 1_000_000_000
CAMERA_SENSOR_ID = 0  # the overhead camera as a sensor (vehicle ids start at 1)
MIN_NOISE_M = 1e-3  # a fix stated noiseless would make the innovation covariance singular


@dataclass(frozen=True)
class Seen:
    """One fix of a free agent for the tracker (its SightingLike)."""

    target_id: str | None
    x_m: float
    y_m: float
    stamp_s: float
    sensor_id: int
    noise_std_m: float


@dataclass
class Follower:
    """Who follows target_id, and when the target was last seen (sim s)."""

    vehicle_id: int
    last_seen_s: float


@dataclass(frozen=True)
class Handoff:
    """In reaction "zones": target_id went from from_id to to_id at sim_s (sim s), seen at
    (x_m, y_m)."""

    sim_s: float
    target_id: str
    from_id: int
    to_id: int
    x_m: float
    y_m: float


class FollowPolicy:
    """reaction: "closest", "zones" or "none" (the module's docstring); grid: central's
    inflated planning map (the path metric); follower_ids: the units that can follow (ground
    robots)."""

    def __init__(
        self,
        reaction: str,
        spec: FollowSpec,
        grid: OccupancyGrid,
        follower_ids: Sequence[int],
    ) -> None:
        self.reaction, self.spec = reaction, spec
        self.tracker = MultiTargetTracker(TrackerParams(accel_psd_m2ps3=spec.accel_psd_m2ps3))
        self.grid_spec: GridSpec = grid.spec
        self.graph = grid_graph(~np.asarray(grid.inflated, dtype=bool), grid.spec.cell_m)
        self.follower_ids = frozenset(follower_ids)
        self.pending: list[Seen] = []
        self.confirmed: dict[str, tuple[float, float, float]] = {}  # id -> (x, y, stamp_s)
        self.followers: dict[str, Follower] = {}
        self.scans = 0
        self.handoffs: list[Handoff] = []
        # reaction "zones": the surveillance zones now (central/patrols.py), None before any
        self.zones: Callable[[], Zones | None] = lambda: None

    # -- inputs ----------------------------------------------------------------------------
    def on_sightings(self, message: Sightings) -> None:
        for s in message.sightings:
            self.pending.append(
                Seen(
                    s.target_id or None,
                    s.x_m,
                    s.y_m,
                    s.stamp_ns / NS,
                    message.vehicle_id,
                    max(s.noise_std_m, MIN_NOISE_M),
                )
            )

    def on_camera(self, frame: CameraFrame) -> None:
        """The frame's free agents, then one scan of everything pending."""
        stamp_s = frame.capture_ns / NS
        for fix in frame.fixes:
            if fix.object_kind == "free_agent":
                self.pending.append(
                    Seen(
                        fix.object_id,
                        fix.x_m,
                        fix.y_m,
                        stamp_s,
                        CAMERA_SENSOR_ID,
                        max(frame.position_std_m, MIN_NOISE_M),
                    )
                )
        seen, self.pending = self.pending, []
        self.scans += 1
        for track in self.tracker.step(seen, stamp_s):
            if track.target_id is None:
                continue  # an anonymous track has no id a vehicle could follow
            key = str(track.target_id)
            if track.status is TrackStatus.CONFIRMED:
                self.confirmed[key] = (track.x_m, track.y_m, track.stamp_s)
                if key in self.followers:
                    self.followers[key].last_seen_s = track.stamp_s
            elif track.status is TrackStatus.LOST:
                self.confirmed.pop(key, None)

    # -- the reaction ----------------------------------------------------------------------
    def busy(self, vehicle_id: int) -> bool:
        return any(f.vehicle_id == vehicle_id for f in self.followers.values())

    def tick(self, now_s: float, board: Board, commands: Commands, free_ids: Sequence[int]) -> Out:
        """Release the followers of targets unseen for release_after_s, forget followers
        that are gone, send the closest idle unit to each confirmed target nobody follows."""
        out: Out = []
        sim_s = board.sim_ns / NS
        for target_id, follower in sorted(self.followers.items()):
            record = board.vehicles.get(follower.vehicle_id)
            if record is None or not _still_following(record, target_id):
                _LOG.info("target %s: follower %d is gone", target_id, follower.vehicle_id)
                del self.followers[target_id]
            elif sim_s - follower.last_seen_s > self.spec.release_after_s:
                _LOG.info(
                    "t=%.2f s: target %s unseen for %.1f s: vehicle %d released",
                    sim_s,
                    target_id,
                    sim_s - follower.last_seen_s,
                    follower.vehicle_id,
                )
                del self.followers[target_id]
                out += commands.order(now_s, record, Release)
        if self.reaction == "zones":
            return out + self._zone_owners(now_s, board, commands, free_ids)
        if self.reaction != "closest":
            return out
        for target_id, (x_m, y_m, stamp_s) in sorted(self.confirmed.items()):
            if target_id in self.followers:
                continue
            idle = [
                v
                for v in free_ids
                if v in self.follower_ids and not self.busy(v) and board.vehicles[v].state
            ]
            positions = {v: _xy(board.vehicles[v]) for v in idle}
            reaction = closest_idle_unit(self.graph, self.grid_spec, positions, idle, (x_m, y_m))
            if reaction.follower_id is None:
                continue
            record = board.vehicles[reaction.follower_id]
            _LOG.info(
                "t=%.2f s: target %s confirmed at (%.2f, %.2f): vehicle %d follows (%.2f m)",
                sim_s,
                target_id,
                x_m,
                y_m,
                record.vehicle_id,
                reaction.path_m,
            )
            self.followers[target_id] = Follower(record.vehicle_id, stamp_s)
            out += commands.follow(now_s, record, target_id)
        return out

    def _zone_owners(
        self, now_s: float, board: Board, commands: Commands, free_ids: Sequence[int]
    ) -> Out:
        """Reaction (b): each confirmed track to the owner of its zone, handed over at the
        borders (see the module's docstring)."""
        zones, out = self.zones(), cast(Out, [])
        if zones is None:
            return out
        sim_s = board.sim_ns / NS
        for target_id, (x_m, y_m, stamp_s) in sorted(self.confirmed.items()):
            owner = zone_owner(zones.labels, zones.unit_ids, self.grid_spec, (x_m, y_m))
            current = self.followers.get(target_id)
            current_id = current.vehicle_id if current is not None else None
            if (
                owner is None
                or owner == current_id
                or owner not in free_ids
                or owner not in self.follower_ids
                or self.busy(owner)
            ):
                continue
            record = board.vehicles[owner]
            if current_id is None:
                _LOG.info(
                    "t=%.2f s: target %s confirmed at (%.2f, %.2f) in the zone of vehicle %d",
                    sim_s,
                    target_id,
                    x_m,
                    y_m,
                    owner,
                )
            else:
                _LOG.info(
                    "t=%.2f s: target %s at (%.2f, %.2f) crossed into the zone of vehicle %d: "
                    "handoff from vehicle %d",
                    sim_s,
                    target_id,
                    x_m,
                    y_m,
                    owner,
                    current_id,
                )
                self.handoffs.append(Handoff(sim_s, target_id, current_id, owner, x_m, y_m))
                out += commands.order(now_s, board.vehicles[current_id], Release)
            self.followers[target_id] = Follower(owner, stamp_s)
            out += commands.follow(now_s, record, target_id, self._keep_in(zones, owner))
        return out

    def _keep_in(self, zones: Zones, unit_id: int) -> KeepIn:
        spec = self.grid_spec
        runs = zone_runs(zones.zone(unit_id).ravel().tolist())
        return KeepIn(rows=spec.rows, cols=spec.cols, cell_m=spec.cell_m, zone_runs=runs)


def follow_policy(
    scenario: Scenario, reaction: str, grid: OccupancyGrid | None
) -> FollowPolicy | None:
    """The policy of a scenario: its [follow] section, every vehicle a follower (ground robots
    trail on the ground, quadrotors from above: agent/quad_tasks.py); None without a map
    (the path metric needs one)."""
    if grid is None:
        return None
    return FollowPolicy(reaction, scenario.follow, grid, [v.id for v in scenario.vehicles])


def _xy(record: VehicleRecord) -> tuple[float, float]:
    assert record.state is not None
    return record.state.x_m, record.state.y_m


def _still_following(record: VehicleRecord, target_id: str) -> bool:
    """Live, heard, not critical, and its last command is still the Follow of target_id."""
    command = record.command
    return (
        record.alive
        and not record.silent
        and record.health != HealthLevel.CRITICAL
        and isinstance(command, Follow)
        and command.target_id == target_id
    )
