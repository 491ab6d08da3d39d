"""Central's decisions: a closed bidding round's bids -> plans -> commands and an Assignment.

The usable bids of a round (healthy units first, paper V) go to the allocator of the mode
(central/allocate.py: closest, auction, routes) or, for a rendezvous, to plan_rendezvous
(one arrival time for k units, slots around the target). Targets nobody can take wait and
are retried a deadline later. No transport, no clock.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from central.allocate import allocate
from central.assignment.rendezvous import Candidate, plan_rendezvous
from central.assignment.slots import choose_slots
from central.commands import Commands, Out
from central.homing import Homing
from central.registry import BidRound, Board, Point, TargetRecord, TargetStatus
from central.rounds import Rounds
from messages.central import Assignment
from messages.header import Stamper
from messages.keys import Keys
from messages.vehicle import BidCost, HealthLevel

_LOG = logging.getLogger("zenswarm.central")
Costs = dict[int, dict[str, BidCost]]


class Decider:
    """priorities: vehicle id -> priority for staggered arrivals. between: path lengths
    between points on central's map. slot_spacing_m, is_free, approach: where the units of a
    rendezvous stand (central/assignment/slots.py). retry_s: how long a target nobody could
    take waits before it is put up again (central's clock, s)."""

    def __init__(
        self,
        board: Board,
        keys: Keys,
        stamper: Stamper,
        rounds: Rounds,
        commands: Commands,
        homing: Homing,
        settings: DecideSettings,
    ) -> None:
        self.board, self.keys, self.stamper = board, keys, stamper
        self.rounds, self.commands, self.homing = rounds, commands, homing
        self.settings = settings

    def decide(self, now_s: float, current: BidRound) -> Out:
        kept = self._kept_by_late(current)
        costs = self._costs(current, kept)
        if current.rendezvous:
            return self._decide_rendezvous(now_s, current, costs)
        board, settings = self.board, self.settings
        targets = [board.targets[t] for t in current.target_ids if t not in kept]
        if not targets:
            return []
        lengths = {
            v: [
                c[t.target_id].path_length_m
                if t.target_id in c and c[t.target_id].reachable and v not in t.stalled_ids
                else math.inf
                for t in targets
            ]
            for v, c in costs.items()
        }
        options, between = self.homing.options(
            sorted(lengths), [t.xy for t in targets], settings.between
        )
        allocation = allocate(
            "closest" if current.named else board.mode,
            board.objective,
            [t.target_id for t in targets],
            [t.xy for t in targets],
            lengths,
            between,
            options,
        )
        for target_id, why in allocation.unassigned.items():
            _LOG.info("target %s left unassigned: %s", target_id, why)
        out: Out = []
        planned = {t for plan in allocation.plans.values() for t in plan}
        for target in targets:
            if target.target_id in planned:
                target.status = TargetStatus.ASSIGNED
                target.vehicle_ids = [
                    v for v, p in allocation.plans.items() if target.target_id in p
                ]
            else:
                target.status, target.vehicle_ids = TargetStatus.PENDING, []
                target.retry_after_s = now_s + settings.retry_s
                target.stalled_ids.clear()  # reported unassigned: its retry is open to all
        for vehicle_id in sorted(costs):
            plan = list(allocation.plans.get(vehicle_id, ()))
            out += self.commands.plan(now_s, board.vehicles[vehicle_id], plan)
        # a unit left out of this round (degraded while healthy ones cover the targets) whose
        # targets were in it is told it lost them, or it would fly its old route to targets
        # now planned for others (a double assignment)
        in_round = {t.target_id for t in targets}
        for vehicle_id, record in sorted(board.vehicles.items()):
            if vehicle_id in costs or not record.plan or not in_round & set(record.plan):
                continue
            if not self.rounds.usable(record):
                continue  # silent or lost: health_policy takes its targets back and revokes
            left = [t for t in record.plan if t not in in_round]
            out += self.commands.plan(now_s, record, left)
            if record.command is not None:  # no new work until it has acknowledged this
                record.revoked, record.revoke_id = True, record.command.command_id
        _LOG.info("%s (%s): %s", allocation.method, board.objective, allocation.plans)
        out.append(
            self._assignment(
                current, costs, allocation.method, allocation.plans, allocation.route_lengths_m, {}
            )
        )
        return out

    def _kept_by_late(self, current: BidRound) -> set[str]:
        """The round's targets held by a unit that was asked and did not bid in time: it keeps
        them. A late bid is not a lost unit: an overloaded agent answers late, and taking its
        targets from it each round redistributes the fleet among whoever answered, round after
        round, so that no one gets anywhere. A unit that is really gone goes silent or drops
        its liveliness token, and central/health_policy.py takes its targets back."""
        if current.rendezvous or current.named:
            return set()
        kept: set[str] = set()
        for vehicle_id in current.asked - set(current.bids):
            record = self.board.vehicles.get(vehicle_id)
            if record is not None and record.plan and self.rounds.usable(record):
                kept |= set(record.plan) & set(current.target_ids)
        if kept:
            _LOG.info("round %d: %s kept by units that did not bid in time", current.round_id,
                      sorted(kept))
        return kept

    def _costs(self, current: BidRound, kept: set[str]) -> Costs:
        """The usable bids of a round: vehicle -> target -> cost, for units still able."""
        board = self.board
        costs: Costs = {}
        for vehicle_id, bid in current.bids.items():
            record = board.vehicles.get(vehicle_id)
            if record is None or not record.alive or not bid.costs:
                continue
            if current.rendezvous or current.named or board.mode == "closest":
                if not (bid.available and vehicle_id in self.rounds.free_vehicles()):
                    continue
            elif not self.rounds.can_replan(record):
                continue
            costs[vehicle_id] = {c.target_id: c for c in bid.costs}
        healthy = {v: c for v, c in costs.items() if board.vehicles[v].health == HealthLevel.OK}
        wanted = set(current.target_ids) - kept
        covered = {t for c in healthy.values() for t, cost in c.items() if cost.reachable}
        needed = max((board.targets[t].units for t in wanted), default=1)
        if covered >= wanted and len(healthy) >= needed:
            return healthy  # a degraded unit is used only when no healthy one can do the task
        return costs

    def _decide_rendezvous(self, now_s: float, current: BidRound, costs: Costs) -> Out:
        board, settings = self.board, self.settings
        (target_id,) = current.target_ids
        target = board.targets[target_id]
        candidates = {
            v: Candidate(
                c[target_id].path_length_m, c[target_id].min_travel_s, settings.priorities.get(v, 0)
            )
            for v, c in costs.items()
            if target_id in c and c[target_id].reachable
        }
        meeting = plan_rendezvous(
            candidates, target.units, target.stagger_s, settings.rendezvous_margin_s
        )
        if meeting is None:
            target.status = TargetStatus.PENDING
            target.retry_after_s = now_s + settings.retry_s
            _LOG.warning(
                "too few free units can reach rendezvous %s (%d needed)", target_id, target.units
            )
            return [self._assignment(current, costs, "rendezvous", {}, {}, {})]
        target.status, target.vehicle_ids = TargetStatus.ASSIGNED, list(meeting.units)
        target.arrive_at_ns = {v: board.sim_ns + int(t * 1e9) for v, t in meeting.arrival_s.items()}
        target.slots_xy = self._slots(target, meeting.units)
        out: Out = []
        for vehicle_id in meeting.units:
            out += self.commands.plan(
                now_s, board.vehicles[vehicle_id], [target_id], target.arrive_at_ns[vehicle_id]
            )
        plans = {v: (target_id,) for v in meeting.units}
        lengths = {v: candidates[v].path_length_m for v in meeting.units}
        out.append(
            self._assignment(
                current, costs, "rendezvous", plans, lengths, target.arrive_at_ns, target.slots_xy
            )
        )
        return out

    def _slots(self, target: TargetRecord, units: Sequence[int]) -> dict[int, Point]:
        """Where each unit of a rendezvous stands: distinct slots around the target."""
        settings = self.settings
        coming_from = {}
        for v in units:
            state = self.board.vehicles[v].state
            here = (state.x_m, state.y_m) if state is not None else target.xy
            coming_from[v] = settings.approach(here, target.xy)
        slots = choose_slots(target.xy, coming_from, settings.slot_spacing_m, settings.is_free)
        if slots is None:
            self.board.warn(
                f"rendezvous {target.target_id}: no free slots around it; all meet on it"
            )
            return {v: target.xy for v in units}
        return slots

    def _assignment(
        self,
        current: BidRound,
        costs: Costs,
        method: str,
        plans: Mapping[int, tuple[str, ...]],
        lengths: Mapping[int, float],
        arrivals_ns: Mapping[int, int],
        slots_xy: Mapping[int, Point] | None = None,
    ) -> tuple[str, Assignment]:
        board = self.board
        key = self.keys.assignment
        first = current.target_ids[0]
        units = tuple(sorted(plans))
        states = {v: board.vehicles[v].state for v in costs}
        return key, Assignment(
            header=self.stamper.header(key, board.sim_ns),
            round_id=current.round_id,
            target_id=first,
            vehicle_id=next((v for v in units if first in plans[v]), 0),
            bids={v: c[first] for v, c in costs.items() if first in c},
            free_vehicles=tuple(sorted(current.asked)),
            vehicle_ids=units,
            arrivals_ns=dict(arrivals_ns),
            method=method,
            objective=board.objective,
            routes={v: tuple(p) for v, p in plans.items()},
            route_lengths_m=dict(lengths),
            unit_xy={v: (s.x_m, s.y_m) for v, s in states.items() if s is not None},
            target_xy={t: board.targets[t].xy for t in current.target_ids},
            slots_xy=dict(slots_xy or {}),
        )


class DecideSettings:
    """The decision's fixed inputs (see Decider)."""

    def __init__(
        self,
        retry_s: float,
        rendezvous_margin_s: float,
        priorities: Mapping[int, int],
        between: Callable[[Sequence[Point]], np.ndarray],
        slot_spacing_m: float = 0.0,
        is_free: Callable[[float, float], bool] | None = None,
        approach: Callable[[Point, Point], Point] | None = None,
    ) -> None:
        self.retry_s, self.rendezvous_margin_s = retry_s, rendezvous_margin_s
        self.priorities = dict(priorities)
        self.between = between
        self.slot_spacing_m, self.is_free = slot_spacing_m, is_free
        self.approach = approach or (lambda start, _goal: start)
