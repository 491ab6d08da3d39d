"""Surveillance in central's loop: the idle pool's zones go to its units as Patrol commands.

Each tick the pool is central's free vehicles (patrolling ones included) at their reported
positions; the policy (central/surveillance/policy.py) divides again when the pool has
changed and settled. A unit of the pool whose last command is not the Patrol of its current
zone (it was released, held and released, or arrived and is free again) is sent it; central's
commands resend it until it is acknowledged.

In reaction "zones" (paper II.C.4 (b), central/follow_policy.py) the zones are fixed: the pool
keeps the units sent to follow (each stays in its zone), so it changes only when a unit is
lost or joins, and only then is the area divided again.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from typing import Any

from central.commands import Commands, Out
from central.config import CentralConfig
from central.costs import PlannerCosts
from central.registry import Board, VehicleRecord
from central.surveillance.policy import SurveillancePolicy, Zones
from messages.central import ZoneEntry
from messages.command import Follow, KeepIn, Patrol
from messages.zone import zone_runs

_LOG = logging.getLogger("zenswarm.central")


class Patrols:
    """free_vehicles(): the ids central may give work to now (Rounds.free_vehicles);
    followers(): the live ids sent to follow a free agent; fixed(): True while the reaction is
    "zones" (the followers keep their zones)."""

    def __init__(
        self,
        policy: SurveillancePolicy,
        board: Board,
        commands: Commands,
        free_vehicles: Callable[[], list[int]],
        followers: Callable[[], list[int]] = list,
        fixed: Callable[[], bool] = lambda: False,
    ) -> None:
        self.policy, self.board, self.commands = policy, board, commands
        self.free_vehicles, self.followers, self.fixed = free_vehicles, followers, fixed
        self.sent: dict[int, tuple[Zones, Any]] = {}  # unit -> (zones, the Patrol sent)

    def step(self, now_s: float) -> Out:
        vehicles = self.board.vehicles
        free = self.free_vehicles()
        pool = sorted({*free, *self.followers()}) if self.fixed() else free
        xy = {v: (state.x_m, state.y_m) for v in pool if (state := vehicles[v].state) is not None}
        idle = {v: xy[v] for v in free if v in xy}
        zones = self.policy.update(now_s, xy)
        if zones is not None:
            _LOG.info(
                "t=%.3f s: surveillance zones for %s, areas %s cells, largest/smallest %.3f",
                self.board.sim_ns / 1e9,
                list(zones.unit_ids),
                zones.divided_areas_cells.tolist(),
                zones.balance_ratio,
            )
        zones = self.policy.zones
        out: Out = []
        if zones is None:
            return out
        spec = self.policy.grid.spec
        for unit_id in zones.unit_ids:
            record = vehicles[unit_id]
            sent = self.sent.get(unit_id)
            if unit_id not in idle or (
                sent is not None and sent[0] is zones and record.command is sent[1]
            ):
                continue
            runs = zone_runs(zones.zone(unit_id).ravel().tolist())
            out += self.commands.patrol(now_s, record, spec.rows, spec.cols, spec.cell_m, runs)
            self.sent[unit_id] = (zones, record.command)
        return out


def surveillance_policy(config: CentralConfig, costs: PlannerCosts) -> SurveillancePolicy | None:
    """The policy when the scenario's `[central] surveillance` is on (it needs the map)."""
    if not config.surveillance or costs.grid is None:
        return None
    return SurveillancePolicy(costs.grid)


def zone_entries(vehicles: Iterable[VehicleRecord]) -> tuple[ZoneEntry, ...]:
    """The zone of every live unit whose last command gave it one (a Patrol, or a Follow
    with a keep-in), by vehicle id: what central's status shows (`swarm watch`)."""
    entries = []
    for record in sorted(vehicles, key=lambda r: r.vehicle_id):
        command = record.command
        zone = command.keep_in if isinstance(command, Follow) else command
        if record.alive and isinstance(zone, Patrol | KeepIn):
            entries.append(
                ZoneEntry(
                    vehicle_id=record.vehicle_id,
                    rows=zone.rows,
                    cols=zone.cols,
                    cell_m=zone.cell_m,
                    zone_runs=zone.zone_runs,
                )
            )
    return tuple(entries)
