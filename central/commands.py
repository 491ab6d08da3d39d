"""Central's commands to the vehicles, with their acknowledgements.

Every command carries a command id, unique for this central across restarts (the journal keeps
the highest one given: a restarted central continues above it, since an agent ignores an id
not above the last one it applied). A command is resent every `command_retry_s` until the
vehicle's state reports an id at least as high (VehicleState.last_command_id, the ack).
No transport, no clock: now_s is passed in.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from central.homing import Homing
from central.registry import Board, VehicleRecord
from messages.command import (
    Drive,
    Follow,
    FollowRoute,
    GoTo,
    Hold,
    KeepIn,
    Land,
    Patrol,
    Release,
    RouteStop,
)
from messages.header import Stamper
from messages.keys import Keys

_LOG = logging.getLogger("zenswarm.central")
Out = list[tuple[str, Any]]
Order = type[Hold] | type[Land] | type[Release] | type[Drive]
Stops = Land | Release | Drive  # commands after which a vehicle has none of its old plan


class Commands:
    """board: the shared registry; homing: the home stops of closed tours; retry_s: the
    time (central's clock, s) after which an unacknowledged command is sent again.
    on_issue(vehicle_id, command): called for every new command (the journal)."""

    def __init__(
        self,
        board: Board,
        keys: Keys,
        stamper: Stamper,
        homing: Homing,
        retry_s: float,
        on_issue: Callable[[int, Any], None] | None = None,
    ) -> None:
        self.board, self.keys, self.stamper = board, keys, stamper
        self.homing, self.retry_s = homing, retry_s
        self.next_command_id = 1
        self.on_issue = on_issue or (lambda _vehicle_id, _command: None)

    def _new_id(self) -> int:
        command_id = self.next_command_id
        self.next_command_id += 1
        return command_id

    def note_acked(self, command_id: int) -> None:
        """A vehicle reports it applied this id: never give it (or below) again."""
        self.next_command_id = max(self.next_command_id, command_id + 1)

    def order(self, now_s: float, record: VehicleRecord, kind: Order) -> Out:
        """Command the vehicle Hold, Land, Release or Drive (resent until acknowledged)."""
        header = self.stamper.header(self.keys.command(record.vehicle_id), self.board.sim_ns)
        record.command = kind(
            header=header, vehicle_id=record.vehicle_id, command_id=self._new_id()
        )
        return self._issue(now_s, record)

    def follow(
        self, now_s: float, record: VehicleRecord, target_id: str, keep_in: KeepIn | None = None
    ) -> Out:
        """Command the vehicle to trail the free agent target_id (resent until acknowledged),
        inside keep_in if given; it keeps no plan of fixed targets (central/follow_policy.py)."""
        header = self.stamper.header(self.keys.command(record.vehicle_id), self.board.sim_ns)
        record.command = Follow(
            header=header,
            vehicle_id=record.vehicle_id,
            command_id=self._new_id(),
            target_id=target_id,
            keep_in=keep_in,
        )
        return self._issue(now_s, record)

    def patrol(
        self,
        now_s: float,
        record: VehicleRecord,
        rows: int,
        cols: int,
        cell_m: float,
        zone_runs: tuple[int, ...],
    ) -> Out:
        """Command the vehicle to patrol a zone (central/patrols.py; resent until acked)."""
        header = self.stamper.header(self.keys.command(record.vehicle_id), self.board.sim_ns)
        record.command = Patrol(
            header=header,
            vehicle_id=record.vehicle_id,
            command_id=self._new_id(),
            rows=rows,
            cols=cols,
            cell_m=cell_m,
            zone_runs=zone_runs,
        )
        return self._issue(now_s, record)

    def plan(
        self, now_s: float, record: VehicleRecord, plan: list[str], arrive_at_ns: int = 0
    ) -> Out:
        """Command a vehicle to follow `plan` (target ids) unless it already does."""
        if plan == record.plan and arrive_at_ns == 0:
            return []
        had_plan = bool(record.plan)
        record.plan = plan
        # every plan a vehicle is told, on the sim clock: the record the chaos judge rebuilds
        # plans from (tests/integration/chaos_judge.py)
        _LOG.info("t=%.3f s: vehicle %d plan %s", self.board.sim_ns / 1e9, record.vehicle_id, plan)
        header = self.stamper.header(self.keys.command(record.vehicle_id), self.board.sim_ns)
        vehicle_id, command_id = record.vehicle_id, self._new_id()
        targets = self.board.targets
        home = self.homing.home_stop(vehicle_id, command_id) if not arrive_at_ns else None
        if not plan:
            if not had_plan:
                return []
            record.command = (
                Release(header=header, vehicle_id=vehicle_id, command_id=command_id)
                if home is None  # else its targets went to others: it flies home
                else FollowRoute(
                    header=header, vehicle_id=vehicle_id, command_id=command_id, stops=(home,)
                )
            )
        elif len(plan) == 1 and home is None:
            target = targets[plan[0]]
            x_m, y_m = target.slots_xy.get(vehicle_id, target.xy)
            record.command = GoTo(
                header=header,
                vehicle_id=vehicle_id,
                command_id=command_id,
                target_id=target.target_id,
                x_m=x_m,
                y_m=y_m,
                arrive_at_ns=arrive_at_ns,
                z_m=target.z_m,
            )
        else:
            stops = tuple(
                RouteStop(target_id=t, x_m=targets[t].x_m, y_m=targets[t].y_m, z_m=targets[t].z_m)
                for t in plan
            ) + ((home,) if home is not None else ())
            record.command = FollowRoute(
                header=header, vehicle_id=vehicle_id, command_id=command_id, stops=stops
            )
        return self._issue(now_s, record)

    def _issue(self, now_s: float, record: VehicleRecord) -> Out:
        record.acknowledged = False
        if record.revoked and record.revoke_id is None and isinstance(record.command, Stops):
            record.revoke_id = record.command.command_id  # it drops the old plan: it revokes
        self.on_issue(record.vehicle_id, record.command)
        return self.send(now_s, record)

    def send(self, now_s: float, record: VehicleRecord) -> Out:
        record.last_sent_s = now_s
        return [(self.keys.command(record.vehicle_id), record.command)]

    def resend(self, now_s: float) -> Out:
        """Every live vehicle's unacknowledged command whose retry time has come."""
        out: Out = []
        for record in self.board.vehicles.values():
            if (
                record.alive
                and not record.acknowledged
                and record.command is not None
                and now_s - record.last_sent_s >= self.retry_s
            ):
                out += self.send(now_s, record)
        return out
