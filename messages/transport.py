"""The Zenoh transport shell shared by every process: sessions, publishing, decoding, presence.

This is the only place (with the process entry points) that imports zenoh. Callbacks run on
Zenoh's threads: they decode, count, and put the message in the process's inbox; the process
loop does the work.
"""

from __future__ import annotations

import argparse
import gc
import json
import logging
import os
import queue
import re
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import msgspec
import zenoh

from messages.admission import Admission
from messages.argtypes import endpoint, fleet, positive_float
from messages.codec import Decoder, Rejections, encode
from messages.diag import Diagnostics
from messages.header import Header
from messages.keys import Keys
from messages.scenario import Scenario, ScenarioError, load_scenario, load_scenario_text
from messages.topics import Congestion, Kind, Topic, TopicError, topic_of

_LOG = logging.getLogger("zenswarm.transport")

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
DEFAULT_FLEET = "default"
SCENARIO_RETRY_S = 0.2  # between two asks of the sim for its scenario
STOP_POLL_S = 0.2  # how often a process waiting for its stop looks (wait_for_stop)
RECONNECT = {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 1.5}


def add_connection_args(parser: argparse.ArgumentParser, connect_timeout_s: float = 10.0) -> None:
    """The connection flags every process shares (and --log-level). connect_timeout_s: the
    default wait for the router (operator commands wait less than processes do)."""
    parser.add_argument("--log-level", default="INFO", help="DEBUG, INFO, WARNING (default INFO)")
    group = parser.add_argument_group("connection")
    group.add_argument(
        "--connect",
        action="append",
        type=endpoint,
        metavar="ENDPOINT",
        help=f"Zenoh router endpoint to connect to (repeatable; default {DEFAULT_ENDPOINT})",
    )
    group.add_argument(
        "--fleet",
        type=fleet,
        default=os.environ.get("ZENSWARM_FLEET", DEFAULT_FLEET),
        help="fleet name: swarms on one router with different fleets never mix "
        "(default: $ZENSWARM_FLEET or 'default')",
    )
    group.add_argument(
        "--config",
        metavar="FILE.json5",
        help="a Zenoh configuration file (TLS, access control...); flags given here override it",
    )
    group.add_argument(
        "--connect-timeout-s",
        type=positive_float,
        default=connect_timeout_s,
        help=f"how long to wait for the router at start (s, > 0; default {connect_timeout_s:g})",
    )


def client_config(
    endpoints: list[str] | None,
    config_file: str | None = None,
    connect_timeout_s: float = 10.0,
) -> zenoh.Config:
    """A Zenoh client configuration: connects to the router, multicast scouting off."""
    config = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    config.insert_json5("mode", json.dumps("client"))
    config.insert_json5("connect/endpoints", json.dumps(endpoints or [DEFAULT_ENDPOINT]))
    config.insert_json5("connect/timeout_ms", json.dumps(int(connect_timeout_s * 1000)))
    config.insert_json5("connect/retry", json.dumps(RECONNECT))
    config.insert_json5("scouting/multicast/enabled", "false")
    return config


def router_config(listen: list[str], config_file: str | None = None) -> zenoh.Config:
    """A Zenoh router configuration listening on `listen`, multicast scouting off."""
    config = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    config.insert_json5("mode", json.dumps("router"))
    config.insert_json5("listen/endpoints", json.dumps(listen))
    config.insert_json5("scouting/multicast/enabled", "false")
    return config


def open_client(args: argparse.Namespace) -> zenoh.Session:
    """Open a client session from the shared connection flags; raises a ConnectionError whose
    message is one line naming the endpoints."""
    return open_session(args.connect, args.config, args.connect_timeout_s)


def open_session(
    endpoints: list[str] | None, config_file: str | None = None, connect_timeout_s: float = 10.0
) -> zenoh.Session:
    """A client session on `endpoints`; a ConnectionError, one line naming them, if not."""
    named = ", ".join(endpoints or [DEFAULT_ENDPOINT])
    try:
        return zenoh.open(client_config(endpoints, config_file, connect_timeout_s))
    except zenoh.ZError as err:
        reason = zenoh_reason(err)
        if "Timeout" in reason or "Unable to connect" in reason:
            reason = f"no router answered within {connect_timeout_s:g} s"
        raise ConnectionError(f"cannot reach a Zenoh router at {named}: {reason}") from None
    except OSError as err:  # the --config file
        raise ConnectionError(f"cannot read the Zenoh configuration {config_file}: {err}") from None


def zenoh_reason(err: Exception) -> str:
    """Zenoh's error as one line for a user: its own message, without the library's source
    paths (`at /root/.cargo/.../orchestrator.rs:388.`) or its Rust debug wrapping."""
    text = str(err)
    inner = re.search(r'msg: "((?:[^"\\]|\\.)*)"', text)
    if inner:
        text = inner.group(1)
    text = re.sub(r"\s*at \S+\.rs:\d+\.?", "", text)
    return " ".join(text.split()).rstrip(".:[ ")


@dataclass(frozen=True)
class Inbound:
    """One decoded message, the key expression it arrived on and when (time.monotonic(), s:
    how long it waited in the inbox is what a late tick is made of)."""

    key: str
    message: Any
    arrived_s: float = 0.0


class Shell:
    """A process's link to the swarm: publishers, decoding subscribers, presence, diagnostics.

    Every decoded message lands in `inbox` (bounded: when full, the oldest is dropped and counted
    as an overflow rather than blocking Zenoh's threads).
    """

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        role: str,
        process_id: str | int,
        inbox_size: int = 10_000,
    ) -> None:
        self.session = session
        self.keys = keys
        self.role = role
        self.process_id = str(process_id)
        self.rejections = Rejections()
        self.admission = Admission()  # sender and replay checks on every decoded sample
        self.inbox: queue.Queue[Inbound] = queue.Queue(maxsize=inbox_size)
        self.stop = threading.Event()
        self.overflows = 0
        self.published: dict[str, int] = {}  # key -> samples put (Diagnostics.published)
        self._publishers: dict[str, tuple[zenoh.Publisher, tuple[type, ...]]] = {}
        # streams block until the run is known to be real time (messages/topics.py Qos.stream)
        self.lockstep = True
        self._declared: list[Any] = []
        self._token: zenoh.LivelinessToken | None = None
        diag_key = keys.diag(role, self.process_id)
        self._own(diag_key, "publish", Kind.QUERYABLE)
        self._declared.append(session.declare_queryable(diag_key, self._reply_diagnostics))

    def _own(self, key: str, side: str, kind: Kind) -> Topic:
        """The table's row of `key`; a TopicError unless this process's role may use it on
        `side` (a programming error: the table, messages/topics.py, says who owns what)."""
        topic, values = topic_of(self.keys.root, key, kind)
        topic.check(side, self.role, self.process_id, values)
        return topic

    def announce(self) -> None:
        """Declare this process's liveliness token: call it once every subscriber is declared,
        so that a peer that sees the token can rely on being heard."""
        if self._token is None:
            key = self.keys.alive(self.role, self.process_id)
            self._own(key, "publish", Kind.LIVELINESS)
            self._token = self.session.liveliness().declare_token(key)

    # -- outgoing -----------------------------------------------------------------------------
    def set_lockstep(self, lockstep: bool) -> None:
        """The run is lockstep (streams block) or real time (streams drop under congestion):
        publishers are declared again with the QoS of the new mode when they are next used."""
        if lockstep == self.lockstep:
            return
        self.lockstep = lockstep
        publishers, self._publishers = self._publishers, {}
        for publisher, _types in publishers.values():
            publisher.undeclare()

    def publish(self, key: str, message: Any, express: bool | None = None) -> None:
        """Encode and publish `message` on `key`, with the QoS of its row in the topic table
        (publishers are declared once per key). A key this role does not own, a message of
        another type than the row's, or an `express` that contradicts the row: TopicError."""
        declared = self._publishers.get(key)
        if declared is None:
            topic = self._own(key, "publish", Kind.PUBSUB)
            if express is not None and express != topic.qos.express:
                raise TopicError(f"{topic.template!r} is express={topic.qos.express} in the table")
            publisher = self.session.declare_publisher(
                key,
                congestion_control=zenoh.CongestionControl.BLOCK
                if topic.qos.congestion_in(self.lockstep) is Congestion.BLOCK
                else zenoh.CongestionControl.DROP,
                express=topic.qos.express,
                reliability=zenoh.Reliability.RELIABLE
                if topic.qos.reliable
                else zenoh.Reliability.BEST_EFFORT,
            )
            declared = (publisher, topic.message_types())
            self._publishers[key] = declared
        publisher, types = declared
        if not isinstance(message, types):
            raise TopicError(f"{type(message).__name__} published on {key}: the table says "
                             f"{' | '.join(t.__name__ for t in types)}")
        publisher.put(encode(message))
        self.published[key] = self.published.get(key, 0) + 1

    # -- incoming -----------------------------------------------------------------------------
    def subscribe(self, key: str, message_type: Any = None) -> None:
        """Decode every sample on `key` as the type of its row in the topic table and queue it
        in the inbox. `message_type`, if given, must be the row's (a TopicError if not)."""
        topic = self._own(key, "subscribe", Kind.PUBSUB)
        if message_type is not None and message_type != topic.message:
            raise TopicError(f"{key} carries {topic.message}, not {message_type}")
        decoder: Decoder[Any] = Decoder(topic.message, self.rejections, self.admission.check)

        def on_sample(sample: zenoh.Sample) -> None:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            sample_key = str(sample.key_expr)
            message = decoder.decode(sample_key, sample.payload.to_bytes())
            if message is not None:
                self._enqueue(Inbound(sample_key, message, time.monotonic()))

        self._declared.append(self.session.declare_subscriber(key, on_sample))

    def watch_alive(self, pattern: str, on_change: Callable[[str, bool], None]) -> None:
        """Call on_change(key, alive) as liveliness tokens matching `pattern` come and go."""
        self._own(pattern, "subscribe", Kind.LIVELINESS)

        def on_sample(sample: zenoh.Sample) -> None:
            on_change(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT)

        subscriber = self.session.liveliness().declare_subscriber(pattern, on_sample, history=True)
        self._declared.append(subscriber)

    def serve(self, key: str, reply: Callable[[], Any]) -> None:
        """Answer queries on `key` with the msgpack encoding of reply() (a queryable of this
        role's in the topic table)."""
        self._own(key, "publish", Kind.QUERYABLE)

        def on_query(query: zenoh.Query) -> None:
            try:
                query.reply(key, encode(reply()))
            except Exception as err:  # a bad reply must never kill Zenoh's thread
                _LOG.exception("query on %s failed", key)
                query.reply_err(str(err))

        self._declared.append(self.session.declare_queryable(key, on_query))

    def _enqueue(self, item: Inbound) -> None:
        while True:
            try:
                self.inbox.put_nowait(item)
                return
            except queue.Full:
                try:
                    self.inbox.get_nowait()
                    self.overflows += 1
                except queue.Empty:
                    pass

    def drain(self, first_timeout_s: float | None = None) -> list[Inbound]:
        """Everything in the inbox; waits up to first_timeout_s for the first item (None: none)."""
        items: list[Inbound] = []
        if first_timeout_s is not None:
            try:
                items.append(self.inbox.get(timeout=first_timeout_s))
            except queue.Empty:
                return items
        while True:
            try:
                items.append(self.inbox.get_nowait())
            except queue.Empty:
                return items

    def diagnostics(self, stamp_ns: int = 0) -> Diagnostics:
        received, rejected = self.rejections.snapshot()
        return Diagnostics(
            header=Header(stamp_ns=stamp_ns, sender=f"{self.role}/{self.process_id}", seq=0),
            role=self.role,
            process_id=self.process_id,
            pid=os.getpid(),
            received=received,
            rejected=rejected,
            rejected_reasons=self.rejections.by_reason(),
            published=dict(self.published),
        )

    def _reply_diagnostics(self, query: zenoh.Query) -> None:
        query.reply(self.keys.diag(self.role, self.process_id), encode(self.diagnostics()))

    def close(self) -> None:
        """Undeclare everything; the caller closes the session."""
        for entity in self._declared:
            try:
                entity.undeclare()
            except zenoh.ZError:
                pass
        if self._token is not None:
            self._token.undeclare()


def install_stop_signals(stop: threading.Event) -> None:
    """SIGTERM and SIGINT set `stop`; the loop then exits and the session closes."""

    def handler(signum: int, _frame: object) -> None:
        _LOG.info("signal %d: stopping", signum)
        stop.set()

    signal.signal(signal.SIGTERM, handler)
    signal.signal(signal.SIGINT, handler)


def wait_for_stop(stop: threading.Event) -> None:
    """Block until `stop` is set, waking every STOP_POLL_S. Not stop.wait() alone: a signal
    that the kernel delivers to one of Zenoh's threads does not interrupt the main thread's
    untimed wait, so Python never ran the handler; a router took SIGTERM and kept running
    until the test's SIGKILL 10 s later."""
    while not stop.wait(STOP_POLL_S):
        pass


def query_one(session: zenoh.Session, key: str, message_type: Any, timeout_s: float = 2.0) -> Any:
    """The first decodable reply to a query on `key`, or None when nobody answers in time."""
    decoder = msgspec.msgpack.Decoder(message_type)
    for reply in session.get(key, timeout=timeout_s):
        if reply.ok is None:
            continue
        try:
            return decoder.decode(reply.ok.payload.to_bytes())
        except (msgspec.DecodeError, msgspec.ValidationError):
            continue
    return None


def settle_heap() -> None:
    """Call before a process's main loop: one full collection, then every object made so far
    (the imported modules, numba's compiled kernels, scipy, the node) moved out of the cyclic
    collector's reach (gc.freeze). Without it each full collection walks those millions of
    objects again: py-spy on a lockstep agent found 65 % of its samples in gc_collect_main.
    What the loop allocates is still collected as before."""
    gc.collect()
    gc.freeze()
    gc.enable()  # the entry points (agent/__main__.py, ...) load their modules without it


def setup_logging(level: str = "INFO") -> None:
    logging.basicConfig(
        level=getattr(logging, level.upper(), logging.INFO),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )


def obtain_scenario(
    session: zenoh.Session, keys: Keys, path: str | None, timeout_s: float
) -> tuple[Scenario, str, str]:
    """The scenario from `path`, or else from the sim's queryable: (scenario, text, source)."""
    if path:
        scenario, text = load_scenario(path)
        return scenario, text, path
    # asked again until timeout_s: a query that no queryable matches yet ends at once, so a
    # process started before the sim (or while it imports) would give up in milliseconds
    deadline = time.monotonic() + timeout_s
    payload = query_one(session, keys.scenario, bytes, timeout_s)
    while payload is None and time.monotonic() < deadline:
        time.sleep(SCENARIO_RETRY_S)
        payload = query_one(session, keys.scenario, bytes, max(0.1, deadline - time.monotonic()))
    if payload is None:
        raise ScenarioError(
            f"no scenario file given and no simulator answered on {keys.scenario} "
            f"in {timeout_s:g} s"
        )
    text = payload.decode("utf-8")
    return load_scenario_text(text, keys.scenario), text, keys.scenario


def run_client(
    name: str, args: argparse.Namespace, body: Callable[[zenoh.Session, Keys], int]
) -> int:
    """Open the client session of process `name` and run body(session, keys) in it.

    A router that cannot be reached exits 3 and a bad scenario exits 2, each with one clear line
    on stderr; the session is closed however body ends.
    """
    settle_heap()
    setup_logging(args.log_level)
    keys = Keys(args.fleet)
    try:
        session = open_client(args)
    except ConnectionError as err:
        print(f"swarm {name}: {err}", file=sys.stderr)
        return 3
    with session:
        try:
            return body(session, keys)
        except ScenarioError as err:
            print(f"swarm {name}: {err}", file=sys.stderr)
            return 2
