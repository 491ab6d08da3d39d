"""Which clock central decides on, and when it handles what arrives.

In the field (no sim clock) and beside a real-time sim, central handles every message as it
comes, on the host's monotonic clock. In lockstep (the sim's Clock says so, or a TickBarrier
comes), what arrives waits for the sim's next TickBarrier; it is then handled in one batch, in
the order of its senders (each sender's own order kept), at the barrier's sim time, and central
answers the barrier. Deadlines and retries are then in sim time, and the same scenario and seed
give the same decisions at the same ticks on every run.

zenoh-python hands each subscriber's samples over on a thread of its own: a barrier can
overtake the states and camera frame sent before it. The barrier names the newest of each
(header.seq), and the batch waits until they are here, at most WAIT_FOR_REPORTS_S of wall time
(a lost message must not stop the swarm). Pure: no transport, no clock of its own.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

from messages.central import BidRequest
from messages.command import Command
from messages.sim import CameraFrame, Clock, TickBarrier
from messages.vehicle import Bid, Health, VehicleState

_LOG = logging.getLogger("zenswarm.central")
NS = 1_000_000_000
WAIT_FOR_REPORTS_S = 0.5  # loopback delivers in well under a millisecond; only a loss waits
REPORT_KINDS = (VehicleState, Bid, Health)  # the order of TickBarrier.reports' seqs
Batch = tuple[float, list[Any], TickBarrier | None]  # (now_s, messages, barrier answered)


def sender_of(message: Any) -> str:
    header = getattr(message, "header", None)
    return str(getattr(header, "sender", ""))


@dataclass
class Pacer:
    """lockstep: central is on the sim clock. pending: what waits for the next barrier.
    seen: (vehicle id, kind) -> newest header.seq received; camera_seq likewise.
    command_seqs, bid_request_seq: the newest of central's own, for its TickAnswer."""

    lockstep: bool = False
    pending: list[Any] = field(default_factory=list)
    barrier: TickBarrier | None = None
    barrier_since_s: float = 0.0
    seen: dict[tuple[int, type], int] = field(default_factory=dict)
    camera_seq: int = -1
    command_seqs: dict[int, int] = field(default_factory=dict)
    bid_request_seq: int = -1

    def offer(self, message: Any, host_now_s: float) -> list[Batch]:
        """What to handle now, given one more message: nothing, the message itself (field,
        real time), or in lockstep the batch of a barrier whose reports are all here."""
        match message:
            case Clock():
                self.lockstep = message.lockstep
                return []
            case TickBarrier():
                self.lockstep = True
                out = self._release(host_now_s, force=True)  # an older one: go on without
                self.barrier, self.barrier_since_s = message, host_now_s
                return out + self._release(host_now_s)
        if isinstance(message, REPORT_KINDS):
            key = (message.vehicle_id, type(message))
            self.seen[key] = max(self.seen.get(key, -1), message.header.seq)
        elif isinstance(message, CameraFrame):
            self.camera_seq = max(self.camera_seq, message.header.seq)
        if not self.lockstep:
            return [(host_now_s, [message], None)]
        self.pending.append(message)
        return self._release(host_now_s)

    def poll(self, host_now_s: float) -> list[Batch]:
        """A barrier that has waited WAIT_FOR_REPORTS_S is handled with what came."""
        return self._release(host_now_s)

    def _complete(self, barrier: TickBarrier) -> bool:
        if self.camera_seq < barrier.camera_seq:
            return False
        return all(
            self.seen.get((vehicle_id, kind), -1) >= seq
            for vehicle_id, seqs in barrier.reports.items()
            for kind, seq in zip(REPORT_KINDS, seqs, strict=True)
        )

    def _release(self, host_now_s: float, force: bool = False) -> list[Batch]:
        barrier = self.barrier
        if barrier is None:
            return []
        if not (force or self._complete(barrier)):
            if host_now_s - self.barrier_since_s < WAIT_FOR_REPORTS_S:
                return []
            _LOG.warning("tick %d: handled without some of the reports it names", barrier.tick)
            self._give_up(barrier)
        batch = sorted(self.pending, key=sender_of)  # stable: each sender's order is kept
        self.pending, self.barrier = [], None
        return [(barrier.sim_time_ns / NS, batch, barrier)]

    def _give_up(self, barrier: TickBarrier) -> None:
        """What a barrier named and never came is not waited for again: a restarted central
        never hears the reports sent before it subscribed (a vehicle's Health goes out only
        when it changes), and every later barrier names them until they change."""
        self.camera_seq = max(self.camera_seq, barrier.camera_seq)
        for vehicle_id, seqs in barrier.reports.items():
            for kind, seq in zip(REPORT_KINDS, seqs, strict=True):
                key = (vehicle_id, kind)
                self.seen[key] = max(self.seen.get(key, -1), seq)

    def note_sent(self, message: Any) -> None:
        """One of central's own messages, as published (for the next TickAnswer)."""
        if isinstance(message, BidRequest):
            self.bid_request_seq = message.header.seq
        elif isinstance(message, Command):
            self.command_seqs[message.vehicle_id] = message.header.seq
