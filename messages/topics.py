"""The one table of every topic of zenswarm: key, message type, QoS, who publishes, who reads.

Each row is a key template under `zs/{fleet}/` with its placeholders: `{vid}` a vehicle id,
`{role}` and `{id}` a process's role and id. The transport shell declares every publisher,
subscriber, queryable and liveliness token from this table (and refuses what a role does not
own), the README's topic table is checked against it (tests/messages/test_topics.py), and the
router's access control is generated from it (messages/acl.py).

A row's publishers are the roles that put on it (for a queryable: the role that answers; for a
liveliness token: the roles that declare one); its subscribers are the roles that read it (for
a queryable: the roles that query it). `own` on a side means an agent there uses only its own
vehicle id in `{vid}` (and `{id}`), and every role only its own role in `{role}`.

Pure: no zenoh, no I/O.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from types import UnionType
from typing import Any, get_args

from messages.central import AddTarget, Assignment, BidRequest, CentralStatus, SetMode
from messages.command import Command
from messages.diag import Diagnostics
from messages.fence import Geofence, SetGeofence
from messages.keys import ROLES
from messages.operator import ManualControl, RemoveTarget, VehicleOrder
from messages.sightings import Sightings
from messages.sim import (
    Actuation,
    CameraFrame,
    Clock,
    FaultList,
    InjectFault,
    Sensors,
    TickAnswer,
    TickBarrier,
    Truth,
)
from messages.vehicle import Bid, Health, Intent, PathPlan, VehicleState


class TopicError(Exception):
    """A programming error: a key no topic has, or a role using a topic it does not own."""


class Kind(enum.Enum):
    PUBSUB = "pub/sub"
    QUERYABLE = "queryable"
    LIVELINESS = "liveliness"


class Congestion(enum.Enum):
    BLOCK = "block"  # a slow reader slows the writer: nothing is lost (ZENOH-NOTES)
    DROP = "drop"


@dataclass(frozen=True)
class Qos:
    """A publisher's quality of service: reliability, congestion control, express (no
    batching: sent at once, for the lockstep's critical path)."""

    reliable: bool = True
    congestion: Congestion = Congestion.BLOCK
    express: bool = False
    # a stream: each sample supersedes the one before. In a real-time run it drops under
    # congestion, so that a slow subscriber loses samples instead of stalling the publisher
    # and, through the router, everyone the publisher sends to (64 agents in real time on 2
    # cores: with BLOCK the sim's readings reached its agents 9 s late). In lockstep it blocks:
    # every tick waits for its samples, and zenoh's DROP does lose samples in a burst
    stream: bool = False

    def congestion_in(self, lockstep: bool) -> Congestion:
        return Congestion.DROP if self.stream and not lockstep else self.congestion

    def text(self) -> str:
        congestion = self.congestion.value + (" (real time: drop)" if self.stream else "")
        words = ["reliable" if self.reliable else "best effort", congestion]
        return ", ".join(words + (["express"] if self.express else []))


RELIABLE = Qos()
EXPRESS = Qos(express=True)
STREAM = Qos(stream=True)
EXPRESS_STREAM = Qos(express=True, stream=True)
PLACEHOLDERS = ("{vid}", "{role}", "{id}")


@dataclass(frozen=True)
class Topic:
    """One row of the table (see the module docstring)."""

    template: str
    message: Any  # a msgspec Struct type, a union of them, or bytes
    kind: Kind
    publishers: tuple[str, ...]
    subscribers: tuple[str, ...]
    qos: Qos = RELIABLE
    own_publish: bool = False
    own_subscribe: bool = False

    @property
    def chunks(self) -> tuple[str, ...]:
        return tuple(self.template.split("/"))

    def message_types(self) -> tuple[type, ...]:
        if isinstance(self.message, UnionType):
            return tuple(get_args(self.message))
        return (self.message,)

    def message_names(self) -> tuple[str, ...]:
        return tuple(t.__name__ for t in self.message_types())

    def bind(self, relative_key: str) -> dict[str, str] | None:
        """The placeholder values of `relative_key` (chunks may be `*`, a last chunk `**`), or
        None when the key is not this topic's."""
        parts = relative_key.split("/")
        if parts and parts[-1] == "**":
            parts = parts[:-1] + ["*"] * (len(self.chunks) - len(parts) + 1)
        if len(parts) != len(self.chunks):
            return None
        values: dict[str, str] = {}
        for part, chunk in zip(parts, self.chunks, strict=True):
            if chunk in PLACEHOLDERS:
                if not _fits(chunk, part):
                    return None
                values[chunk[1:-1]] = part
            elif part != chunk:
                return None
        return values

    def key(self, root: str, **values: str | int) -> str:
        """The full key of this topic with placeholders filled (missing ones become `*`)."""
        chunks = [
            str(values.get(c[1:-1], "*")) if c in PLACEHOLDERS else c for c in self.chunks
        ]
        return "/".join([root, *chunks])

    def check(self, side: str, role: str, process_id: str, values: dict[str, str]) -> None:
        """Raise a TopicError unless `role` (process `process_id`) may use this topic on
        `side` ("publish" or "subscribe") with these placeholder values."""
        roles = self.publishers if side == "publish" else self.subscribers
        if role not in roles:
            raise TopicError(
                f"role {role!r} may not {side} {self.template!r} (only {', '.join(roles)})"
            )
        own = self.own_publish if side == "publish" else self.own_subscribe
        if not own:
            return
        if values.get("role", role) != role:
            raise TopicError(f"{role} {process_id} may not {side} {self.template!r} as {values}")
        if role == "agent":
            for name in ("vid", "id"):
                if values.get(name, process_id) != process_id:
                    raise TopicError(
                        f"agent {process_id} may {side} {self.template!r} only for its own "
                        f"vehicle, not {name}={values[name]}"
                    )


def _fits(placeholder: str, part: str) -> bool:
    if part == "*":
        return True
    if placeholder == "{vid}":
        return part.isdigit()
    if placeholder == "{role}":
        return part in ROLES
    return part not in ("", "**")


ALL_CLIENTS = ("sim", "central", "agent", "operator")

TOPICS: tuple[Topic, ...] = (
    Topic("clock", Clock, Kind.PUBSUB, ("sim",), ("agent", "central", "operator"),
          STREAM),
    Topic("sim/{vid}/sensors", Sensors, Kind.PUBSUB, ("sim",), ("agent", "operator"),
          EXPRESS_STREAM, own_subscribe=True),
    Topic("sim/{vid}/actuation", Actuation, Kind.PUBSUB, ("agent",), ("sim", "operator"),
          EXPRESS_STREAM, own_publish=True),
    Topic("sim/barrier", TickBarrier, Kind.PUBSUB, ("sim",), ("central", "operator"), EXPRESS),
    Topic("central/tick", TickAnswer, Kind.PUBSUB, ("central",), ("sim", "operator"), EXPRESS),
    Topic("camera/fixes", CameraFrame, Kind.PUBSUB, ("sim",), ("agent", "central", "operator"),
          STREAM),
    Topic("sim/truth", Truth, Kind.PUBSUB, ("sim",), ("operator",), STREAM),
    Topic("sim/scenario", bytes, Kind.QUERYABLE, ("sim",), ("agent", "central", "operator")),
    Topic("sim/faults", InjectFault, Kind.PUBSUB, ("operator",), ("sim", "operator")),
    Topic("sim/faults/list", FaultList, Kind.QUERYABLE, ("sim",), ("operator",)),
    Topic("vehicle/{vid}/state", VehicleState, Kind.PUBSUB, ("agent",), ("central", "operator"),
          STREAM, own_publish=True),
    Topic("vehicle/{vid}/bid", Bid, Kind.PUBSUB, ("agent",), ("central", "operator"),
          own_publish=True),
    Topic("vehicle/{vid}/intent", Intent, Kind.PUBSUB, ("agent",), ("agent", "operator"), STREAM,
          own_publish=True),
    Topic("vehicle/{vid}/health", Health, Kind.PUBSUB, ("agent",), ("central", "operator"),
          own_publish=True),
    Topic("vehicle/{vid}/path", PathPlan, Kind.PUBSUB, ("agent",), ("operator",),
          own_publish=True),
    Topic("vehicle/{vid}/sightings", Sightings, Kind.PUBSUB, ("agent",), ("central", "operator"),
          own_publish=True),
    Topic("vehicle/{vid}/command", Command, Kind.PUBSUB, ("central",), ("agent", "operator"),
          own_subscribe=True),
    Topic("vehicle/{vid}/manual", ManualControl, Kind.PUBSUB, ("operator",), ("agent", "operator"),
          own_subscribe=True),
    Topic("central/bid_request", BidRequest, Kind.PUBSUB, ("central",), ("agent", "operator")),
    Topic("central/assignment", Assignment, Kind.PUBSUB, ("central",), ("operator",)),
    Topic("central/command", SetMode, Kind.PUBSUB, ("operator",), ("central", "operator")),
    Topic("central/targets", AddTarget, Kind.PUBSUB, ("operator",), ("central", "operator")),
    Topic("central/targets/remove", RemoveTarget, Kind.PUBSUB, ("operator",),
          ("central", "operator")),
    Topic("central/orders", VehicleOrder, Kind.PUBSUB, ("operator",), ("central", "operator")),
    Topic("central/fence", SetGeofence, Kind.PUBSUB, ("operator",), ("central", "operator")),
    Topic("central/geofence", Geofence, Kind.PUBSUB, ("central",), ("sim", "agent", "operator")),
    Topic("central/status", CentralStatus, Kind.QUERYABLE, ("central",), ("operator",)),
    Topic("alive/{role}/{id}", bytes, Kind.LIVELINESS, ("router", *ALL_CLIENTS), ALL_CLIENTS,
          own_publish=True),
    Topic("diag/{role}/{id}", Diagnostics, Kind.QUERYABLE, ALL_CLIENTS, ("operator",),
          own_publish=True),
)


def topic_of(root: str, key: str, kind: Kind | None = None) -> tuple[Topic, dict[str, str]]:
    """The row of a full key (or pattern) under `root` and its placeholder values; a
    TopicError when no row (of `kind`, if given) has it."""
    prefix = root + "/"
    if key.startswith(prefix):
        relative = key[len(prefix) :]
        for topic in TOPICS:
            if kind is not None and topic.kind != kind:
                continue
            values = topic.bind(relative)
            if values is not None:
                return topic, values
    raise TopicError(f"{key!r} is no {kind.value + ' ' if kind else ''}topic of {root}/ in "
                     "messages/topics.py")
