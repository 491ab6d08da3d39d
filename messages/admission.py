"""Admission: is a well-formed message also believable? Pure checks, no I/O, no clock.

Values out of their bounds (NaN, inf, a coordinate of 1e300) never get this far: msgspec
refuses them while decoding (messages/bounds.py). What is left is what only the key, the
sender's history or the receiver's own state can tell:

- sender: Header.sender must be a role that publishes on the key, and for a vehicle's own
  keys (state, intent, health, path, bid, actuation) that very vehicle; a message's
  vehicle_id must be the one its key names (`sender_problem`).
- replay: per sender and key, a sequence number below the last one accepted with a stamp no
  newer is a replay (`ReplayGuard`). A repeat of the last accepted message passes: central
  resends a command with its header unchanged until it is acknowledged, and receivers
  de-duplicate by content (commands by id, operator requests by (sender, seq)). A sender that
  restarts counts from seq 0 again but with a newer stamp, so it is heard (and, until its
  seq passes the old one, a replay of before its restart with a higher seq is not caught:
  a sender that restarts without a newer stamp must not be locked out). The remembered stamp
  moves at most 1 s per message, so a forged message with a huge seq and a far stamp, which
  the receiver then refuses, locks its stream out for at most 1 s of the stream's time; a
  stream's very first message is taken as it is (a corner: right after a receiver starts).
- stamp: a stamp far ahead of the receiver's clock (`stamp_problem`), and a clock that would
  move faster than the sim can run (`ClockGuard`): one message must not move a clock.
- off map: a point the receiver would plan to (a target, a goal) off its map (`off_map`).
- command jump: a command id far beyond the last one applied is taken only when sent again
  (`CommandGate`): central resends until acknowledged, a single forged message is not.

The transport runs `sender_problem` and `ReplayGuard` on every decoded sample
(`Admission.check`, passed to codec.Decoder); nodes run the others with their own state
(agent/inbound.py, central/inbound.py) and count refusals in the same Rejections, so
Diagnostics lists them per key and reason.

What this cannot stop: a message that is right in every respect but sent by someone else
(a forged sender with a fresh sequence number). That is for authentication and access
control (TLS, the router's ACL); these checks make sure no single message can crash a
process, move a clock, or stop a vehicle listening.
"""

from __future__ import annotations

import functools
import threading
from dataclasses import dataclass, field
from typing import Any, Literal

from messages.topics import Kind, TopicError, topic_of

NS = 1_000_000_000

Reason = Literal[
    "malformed",  # not msgpack, or not the struct (codec)
    "invalid",  # the wrong type, or a value out of its bounds: NaN, inf... (codec)
    "schema",  # another schema version (codec)
    "sender",  # Header.sender or vehicle_id is not who the key says
    "replay",  # sequence number went backwards with no newer stamp
    "stamp",  # stamp far from the receiver's clock
    "off_map",  # a point the receiver would go to or plan to is off its map
    "command_jump",  # a command id far past the last one applied, sent once
    "unknown",  # names a vehicle or target that the receiver's scenario does not have
]
Refusal = tuple[Reason, str]
"""Why a message is refused: the reason (counted) and the words (logged)."""

STREAM_STEP_NS = 10**9  # 1 s: below central's state timeout, so no vehicle looks silent
MAX_TRACKED = 10_000  # (sender, key) pairs the replay guard remembers; the oldest go first


@dataclass(frozen=True)
class PublisherRule:
    """Who may publish on a key: roles; vehicle_id: the vehicle the key names (None: none);
    own: the sender must be that vehicle's agent (agent/<vehicle_id>)."""

    roles: frozenset[str]
    vehicle_id: int | None = None
    own: bool = False


@functools.lru_cache(maxsize=4096)  # bounded: keys come from the network
def publisher_rule(key: str) -> PublisherRule | None:
    """The rule for a pub/sub key (zs/<fleet>/...) from its row of the topic table
    (messages/topics.py); None for keys of no row."""
    root = "/".join(key.split("/")[:2])
    try:
        topic, values = topic_of(root, key, Kind.PUBSUB)
    except TopicError:
        return None
    vid = values.get("vid", "")
    vehicle_id = int(vid) if vid.isdigit() else None
    own = topic.own_publish and vehicle_id is not None
    return PublisherRule(frozenset(topic.publishers), vehicle_id, own=own)


def sender_problem(key: str, message: Any) -> str | None:
    """Why the message cannot be from who may publish on `key`; None when it can."""
    rule = publisher_rule(key)
    header = getattr(message, "header", None)
    if rule is None or header is None:
        return None
    role, _, ident = header.sender.partition("/")
    if role not in rule.roles:
        allowed = ", ".join(sorted(rule.roles))
        return f"sender {header.sender!r} may not publish on {key} (only {allowed})"
    if rule.vehicle_id is None:
        return None
    vehicle_id = getattr(message, "vehicle_id", None)
    if vehicle_id is not None and vehicle_id != rule.vehicle_id:
        return f"vehicle_id {vehicle_id} on the key of vehicle {rule.vehicle_id}"
    if rule.own and ident != str(rule.vehicle_id):
        return f"sender {header.sender!r} is not vehicle {rule.vehicle_id}'s agent"
    return None


@dataclass
class ReplayGuard:
    """The newest (seq, stamp_ns) accepted per (sender, key). Operator CLIs ("operator/...") are
    not tracked: every request of theirs is applied once by (sender, seq) where it lands."""

    _last: dict[tuple[str, str], tuple[int, int]] = field(default_factory=dict)

    def check(self, key: str, sender: str, seq: int, stamp_ns: int) -> str | None:
        """Why this is a replay (None: it is not); remember it when it is not."""
        if sender.startswith("operator/"):
            return None
        pair = (sender, key)
        last = self._last.get(pair)
        if last is not None:
            last_seq, last_stamp_ns = last
            if seq < last_seq and stamp_ns <= last_stamp_ns:
                return (
                    f"replay: seq {seq} after {last_seq} from {sender}, stamp "
                    f"{stamp_ns / NS:.3f} s not newer than {last_stamp_ns / NS:.3f} s"
                )
            # the newest stamp moves at most STREAM_STEP_NS per message: one forged message
            # with a far stamp (and a huge seq) cannot make the real stream look replayed
            # for more than that of its own time
            stamp_ns = max(last_stamp_ns, min(stamp_ns, last_stamp_ns + STREAM_STEP_NS))
            del self._last[pair]  # re-inserted last: the dict stays in order of use
        elif len(self._last) >= MAX_TRACKED:
            del self._last[next(iter(self._last))]
        self._last[pair] = (seq, stamp_ns)
        return None


class Admission:
    """The transport's checks on every decoded sample: sender, then replay. Thread-safe (the
    samples of different keys are decoded on different Zenoh threads)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.replays = ReplayGuard()

    def check(self, key: str, message: Any) -> Refusal | None:
        problem = sender_problem(key, message)
        if problem is not None:
            return "sender", problem
        header = getattr(message, "header", None)
        if header is None:
            return None
        with self._lock:
            replay = self.replays.check(key, header.sender, header.seq, header.stamp_ns)
        return ("replay", replay) if replay is not None else None


def stamp_problem(stamp_ns: int, clock_ns: int | None, ahead_s: float) -> str | None:
    """Why a stamp is too far ahead of the receiver's clock (None: it is not, or the clock is
    not known yet). Stamps behind are the replay guard's: a resent command is rightly old."""
    if clock_ns is None or stamp_ns <= clock_ns + ahead_s * NS:
        return None
    return (
        f"stamp {stamp_ns / NS:.3f} s is {(stamp_ns - clock_ns) / NS:.3f} s ahead of this "
        f"receiver's clock {clock_ns / NS:.3f} s (at most {ahead_s:g} s)"
    )


@dataclass
class ClockGuard:
    """A clock taken from one sender's stamps (central's sim time from the camera), which no
    single message may move far: a stamp is believable when it is at most slack_s plus
    max_rate x the wall time elapsed since the clock last moved ahead of it. The sim runs at
    realtime_speed in real time and as fast as the agents answer in lockstep: max_rate 100
    is far above both on this kind of machine (2 cores: lockstep runs a few times real time),
    and a gap in the stream (the camera went quiet) widens what is believable as it lasts.
    now_s: the receiver's wall (monotonic) clock, passed in."""

    max_rate: float = 100.0
    slack_s: float = 2.0
    clock_ns: int | None = None
    moved_at_s: float = 0.0

    def check(self, stamp_ns: int, now_s: float) -> str | None:
        if self.clock_ns is None:
            return None
        allowed_s = self.slack_s + self.max_rate * max(0.0, now_s - self.moved_at_s)
        if stamp_ns <= self.clock_ns + allowed_s * NS:
            return None
        return (
            f"stamp {stamp_ns / NS:.3f} s would move the clock from {self.clock_ns / NS:.3f} s "
            f"by more than {allowed_s:.1f} s (slack {self.slack_s:g} s + {self.max_rate:g} x "
            f"the {max(0.0, now_s - self.moved_at_s):.2f} s of wall time since it moved)"
        )

    def advance(self, stamp_ns: int, now_s: float) -> None:
        """Move the clock to an accepted stamp (never back)."""
        if self.clock_ns is None or stamp_ns > self.clock_ns:
            self.clock_ns, self.moved_at_s = stamp_ns, now_s


def off_map(what: str, x_m: float, y_m: float, width_m: float, height_m: float) -> str | None:
    """Why (x_m, y_m) is not on the map [0, width_m] x [0, height_m]; None when it is."""
    if 0.0 <= x_m <= width_m and 0.0 <= y_m <= height_m:
        return None
    return f"{what} at ({x_m:g}, {y_m:g}) m is off the {width_m:g} x {height_m:g} m map"


@dataclass
class CommandGate:
    """Command ids that jump. Central numbers its commands from 1 across the fleet, so the
    ids one vehicle sees rise by the commands sent to the others in between: up to a few
    per vehicle and round. max_jump (1000) is far above that (64 vehicles, 15 rounds) and
    far below a forged 1e9. A jump beyond it is taken only when the very same command comes
    again (central resends until its state acknowledges it; it then costs one retry); one
    forged command is refused, and the vehicle keeps obeying central."""

    max_jump: int = 1000
    _refused: tuple[str, int, int] | None = None  # (sender, command id, seq) refused once

    def check(self, sender: str, seq: int, command_id: int, last_id: int) -> str | None:
        if command_id <= last_id or command_id - max(last_id, 0) <= self.max_jump:
            return None
        again = (sender, command_id, seq)
        if self._refused == again:
            self._refused = None
            return None
        self._refused = again
        return (
            f"command id {command_id} jumps {command_id - last_id} past the last applied "
            f"{last_id} (at most {self.max_jump}); taken if the same command comes again"
        )
