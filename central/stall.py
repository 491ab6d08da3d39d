"""A unit that makes no progress on its target gives it up, so that another can take it.

A target can be out of its unit's reach while the unit keeps trying: another vehicle stands
on it (one released there after a freeze or a partition, idle and in the way), or the only
way in is held by a vehicle that will not move. The unit then circles or waits in GOING and
never reports BLOCKED, and the target would be neither done nor failed for good. Central
watches each unit's own `path_remaining_m` toward its current target: when it has not come
down by `progress_m` below its best for `stall_s` of the unit's own clock (its states'
stamps: sim time when simulated, whatever the pace), the target is taken
back (its shortened route or a Release, acknowledged before new work, as for any revoked
unit), put up again with every unit that gave it up left out (decide.py), and the operator
is told. The unit in the way, idle and nearest, then wins it. When no unit is left that
may, or GIVE_UPS_REPORTED units have given it up, it is reported "left unassigned" and
retried later by all (a vehicle landed on it for good makes that a cycle of reports, never
a silent loss).

Rendezvous targets (timed arrivals: a unit may wait on purpose) and named targets are not
watched. No transport, no clock.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from central.commands import Commands, Out
from central.registry import Board, TargetStatus, VehicleRecord
from messages.vehicle import Mode

_LOG = logging.getLogger("zenswarm.central")
# a target that this many units gave up is reported failed ("left unassigned", as when no
# unit can reach it) and retried by all stall_s later: something other than one unit's way
# in (a vehicle landed on it) is likely, and the operator hears of it within 2 x stall_s
GIVE_UPS_REPORTED = 2
# the remaining path grew by more than this: a new path (a replan around something found, or
# the first path of a leg, whose states may still carry the last leg's end for a tick or
# two), measured afresh; a unit circling a target it cannot get onto varies by a body's width
NEW_PATH_M = 1.0
NS = 1_000_000_000


@dataclass
class _Best:
    target_id: str
    remaining_m: float
    since_s: float


class StallWatch:
    """stall_s: how long (the unit's own clock, its state stamps, s) a unit may go without
    progress; progress_m: how much its remaining path must shrink to count as progress (m)."""

    def __init__(self, board: Board, commands: Commands, stall_s: float, progress_m: float) -> None:
        self.board, self.commands = board, commands
        self.stall_s, self.progress_m = stall_s, progress_m
        self._best: dict[int, _Best] = {}

    def check(self, now_s: float) -> Out:
        out: Out = []
        for vehicle_id, record in sorted(self.board.vehicles.items()):
            target_id = self._watched(record)
            if target_id is None or record.state is None:
                self._best.pop(vehicle_id, None)
                continue
            remaining_m = record.state.path_remaining_m
            # the time the unit had to make progress in is its own: the stamps of its states
            # (sim time in a simulated run, the vehicle's clock on a real one), not central's
            # wall clock: an overloaded real-time sim at 0.1 x real time gave 12 s of wall
            # time only 1.2 s to drive in (the 64-agent city: 394 give-ups)
            vehicle_s = record.state.header.stamp_ns / NS
            best = self._best.get(vehicle_id)
            if (
                best is None
                or best.target_id != target_id
                or (remaining_m > best.remaining_m + NEW_PATH_M)
            ):
                self._best[vehicle_id] = _Best(target_id, remaining_m, vehicle_s)
            elif remaining_m <= best.remaining_m - self.progress_m:
                best.remaining_m, best.since_s = remaining_m, vehicle_s
            elif vehicle_s - best.since_s >= self.stall_s:
                del self._best[vehicle_id]
                out += self._give_up(now_s, record, target_id, best.remaining_m)
        return out

    def _watched(self, record: VehicleRecord) -> str | None:
        """The target this unit is driving to, if it is one central gave it alone."""
        state = record.state
        if state is None or state.mode is not Mode.GOING or not record.acknowledged:
            return None
        target = self.board.targets.get(state.task_id)
        if target is None or state.task_id not in record.plan:
            return None
        if target.units > 1 or target.for_vehicles or target.status is not TargetStatus.ASSIGNED:
            return None
        return target.target_id

    def _give_up(self, now_s: float, record: VehicleRecord, target_id: str, best_m: float) -> Out:
        board = self.board
        target = board.targets[target_id]
        kept = [t for t in record.plan if t != target_id]
        board.warn(
            f"vehicle {record.vehicle_id} made no progress toward {target_id} for "
            f"{self.stall_s:.0f} s ({best_m:.2f} m left); {target_id} put up again, "
            f"its plan now {kept}"
        )
        target.status, target.vehicle_ids = TargetStatus.PENDING, []
        target.stalled_ids.add(record.vehicle_id)
        if len(target.stalled_ids) >= GIVE_UPS_REPORTED:
            _LOG.info(
                "target %s left unassigned: %d units made no progress toward it",
                target_id,
                len(target.stalled_ids),
            )
            target.stalled_ids.clear()
            target.retry_after_s = now_s + self.stall_s
        board.dirty = True
        out = self.commands.plan(now_s, record, kept)
        if record.command is not None:  # no new work until it has acknowledged this
            record.revoked, record.revoke_id = True, record.command.command_id
        return out
