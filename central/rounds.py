"""Central's bidding rounds: which targets to put up, whom to ask, and when a round closes.

Every allocation starts with a round: central names the targets (BidRequest), every unit
asked answers with its own path lengths (Bid, computed onboard), and the round closes when
every asked unit has answered or its deadline passes (central's clock: sim time in lockstep,
the host's monotonic clock in the field). Targets for named vehicles go first, then a
rendezvous when enough units are free, then one target at a time (closest) or the whole
fleet's plan (auction, routes). No transport, no clock.
"""

from __future__ import annotations

from collections.abc import Callable

from central.commands import Out
from central.registry import BidRound, Board, TargetRecord, TargetStatus, VehicleRecord
from messages.central import BidRequest, TargetInfo
from messages.command import Follow
from messages.header import Stamper
from messages.keys import Keys
from messages.vehicle import Bid, HealthLevel, Mode

FREE_MODES = (Mode.IDLE, Mode.ARRIVED, Mode.PATROLLING)  # a patrolling unit has no task
ABLE_MODES = (*FREE_MODES, Mode.GOING, Mode.BLOCKED)  # can take a new plan


class Rounds:
    """withholds(vehicle_id): the operator keeps it out of allocation; reserves(target): a
    held vehicle keeps it (central/operator.py)."""

    def __init__(
        self,
        board: Board,
        keys: Keys,
        stamper: Stamper,
        bid_deadline_s: float,
        withholds: Callable[[int], bool],
        reserves: Callable[[TargetRecord], bool],
    ) -> None:
        self.board, self.keys, self.stamper = board, keys, stamper
        self.bid_deadline_s = bid_deadline_s
        self.withholds, self.reserves = withholds, reserves
        self.next_round_id = 1

    # -- who can take work -----------------------------------------------------------------
    def usable(self, vehicle: VehicleRecord) -> bool:
        return (
            vehicle.alive
            and not vehicle.silent
            and not vehicle.revoked
            and vehicle.health != HealthLevel.CRITICAL
            and not self.withholds(vehicle.vehicle_id)
        )

    def free_vehicles(self) -> list[int]:
        """Live vehicles with a known state, no plan from central, standing in a free mode, and
        not sent to follow a free agent: until it acknowledges the Follow, a unit still reports
        itself free (idle, patrolling), and neither a round nor the surveillance zones may
        take it back (they did: Patrol and Follow replaced each other at every tick)."""
        return sorted(
            v.vehicle_id
            for v in self.board.vehicles.values()
            if self.usable(v)
            and v.state is not None
            and not v.plan
            and v.state.mode in FREE_MODES
            and not isinstance(v.command, Follow)
        )

    def followers(self) -> list[int]:
        """Usable vehicles with a known state whose last command is a Follow."""
        return sorted(
            v.vehicle_id
            for v in self.board.vehicles.values()
            if self.usable(v) and v.state is not None and isinstance(v.command, Follow)
        )

    def can_replan(self, vehicle: VehicleRecord) -> bool:
        """Live, known, and not part of a rendezvous: its fleet plan may be redone."""
        if not self.usable(vehicle) or vehicle.state is None:
            return False
        if vehicle.state.mode not in ABLE_MODES:
            return False
        targets = self.board.targets
        return all(targets[t].units == 1 and not targets[t].for_vehicles for t in vehicle.plan)

    # -- the round -------------------------------------------------------------------------
    def on_bid(self, bid: Bid) -> None:
        current = self.board.round
        if current and bid.round_id == current.round_id and bid.vehicle_id in current.asked:
            current.bids[bid.vehicle_id] = bid

    def cancel(self, target_id: str) -> None:
        """Drop the open bidding round if it names this target: its others wait again."""
        board = self.board
        current = board.round
        if current is None or target_id not in current.target_ids:
            return
        for other in current.target_ids:
            if board.targets[other].status is TargetStatus.BIDDING:
                board.targets[other].status = TargetStatus.PENDING
        board.round, board.dirty = None, True

    def closing(self, now_s: float) -> BidRound | None:
        """The open round if it is complete or late (it is closed: the caller decides)."""
        current = self.board.round
        if current is not None and (
            set(current.bids) >= current.asked or now_s >= current.deadline_s
        ):
            self.board.round = None
            return current
        return None

    def open(self, now_s: float) -> Out:
        """Open the next round if there is work and units to ask (none open now)."""
        board = self.board
        waiting = sorted(
            (
                t
                for t in board.targets.values()
                if t.status is TargetStatus.PENDING and now_s >= t.retry_after_s
            ),
            key=lambda t: (t.seen_ns, t.target_id),
        )
        free = self.free_vehicles()
        for named in (t for t in waiting if t.for_vehicles):
            if set(named.for_vehicles) <= set(free):
                return self._ask(
                    now_s, [named], set(named.for_vehicles), rendezvous=named.units > 1, named=True
                )
        waiting = [t for t in waiting if not t.for_vehicles]
        meeting = next((t for t in waiting if t.units > 1), None)
        if meeting is not None and len(free) >= meeting.units:
            return self._ask(now_s, [meeting], set(free), rendezvous=True)
        if board.mode == "closest":
            single = [t for t in waiting if t.units == 1]
            return self._ask(now_s, single[:1], set(free), rendezvous=False) if free else []
        if not board.dirty:
            return []
        able = {v.vehicle_id for v in board.vehicles.values() if self.can_replan(v)}
        # a target already given is put up again only if its unit may take a new plan: one
        # that must first acknowledge a shortened plan (revoked) keeps what it was left
        fleet = sorted(
            (
                t
                for t in board.targets.values()
                if t.units == 1
                and not t.for_vehicles
                and not self.reserves(t)
                and (
                    (t.status is TargetStatus.ASSIGNED and set(t.vehicle_ids) <= able)
                    or (t.status is TargetStatus.PENDING and now_s >= t.retry_after_s)
                )
            ),
            key=lambda t: (t.seen_ns, t.target_id),
        )
        board.dirty = False
        if not fleet or not able or not any(t.status is TargetStatus.PENDING for t in fleet):
            return []
        return self._ask(now_s, fleet, able, rendezvous=False)

    def _ask(
        self,
        now_s: float,
        targets: list[TargetRecord],
        asked: set[int],
        rendezvous: bool,
        named: bool = False,
    ) -> Out:
        if not targets or not asked:
            return []
        for target in targets:
            if target.status is TargetStatus.PENDING:
                target.status = TargetStatus.BIDDING
        current = BidRound(
            self.next_round_id,
            tuple(t.target_id for t in targets),
            asked,
            now_s + self.bid_deadline_s,
            rendezvous,
            named=named,
        )
        self.board.round = current
        self.next_round_id += 1
        key = self.keys.bid_request
        infos = tuple(TargetInfo(target_id=t.target_id, x_m=t.x_m, y_m=t.y_m) for t in targets)
        request = BidRequest(
            header=self.stamper.header(key, self.board.sim_ns),
            round_id=current.round_id,
            targets=infos,
        )
        return [(key, request)]
