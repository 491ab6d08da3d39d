"""`swarm replay RUN.mcap`: publish a recording (`swarm record`, `swarm up --record`) over
Zenoh again, at its own pace times --speed, so that `swarm status`, `swarm watch` and Foxglove
(`swarm record --foxglove-port` beside it) work on it as on the live run.

Every message goes back on its key, msgpack-encoded as the processes sent it; the queryables
the recording holds are answered from it: the sim's scenario, and central's status as it was
last recorded before the replay's present. With --fleet the keys move to another fleet's root.

It speaks for every role at once (sim, central, agents), so it needs a router without access
control: against `swarm up --secure`'s router its puts are refused, as they must be.
"""

from __future__ import annotations

import argparse
import functools
import logging
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import zenoh

from messages.argtypes import positive_float
from messages.codec import encode
from messages.keys import Keys
from messages.record_file import Recorded, RecordError, Recording, root_of
from messages.topics import Kind
from messages.transport import add_connection_args, install_stop_signals, run_client

_LOG = logging.getLogger("zenswarm.replay")
MAX_SLEEP_S = 0.2  # the pacing sleeps at most this long at a time, so a stop is seen at once


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm replay",
        description="Publish a recorded run (an MCAP file of `swarm record`) over Zenoh again, "
        "so that swarm status, swarm watch and Foxglove show it. Needs a router without access "
        "control (e.g. `swarm router --listen tcp/127.0.0.1:7447`).",
    )
    parser.add_argument("recording", type=Path, help="the MCAP file")
    parser.add_argument(
        "--speed", type=positive_float, default=1.0, help="times the recorded pace (> 0; default 1)"
    )
    parser.add_argument(
        "--hold-s",
        type=positive_float,
        default=None,
        help="after the last message, keep answering queries (status, scenario) this long "
        "(s, > 0; default: stop at once)",
    )
    add_connection_args(parser, 2.0)
    return parser


class Replayer:
    """The recording's messages, put on their keys at their pace; the queryables' newest."""

    def __init__(self, session: zenoh.Session, recording: Recording, root: str | None) -> None:
        self.session, self.recording, self.root = session, recording, root
        self.answers: dict[str, bytes] = {}  # queryable key -> the encoded newest answer
        self.lock = threading.Lock()
        self.published = 0
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._queryables: dict[str, Any] = {}

    def key(self, recorded_key: str) -> str:
        if self.root is None:
            return recorded_key
        return self.root + recorded_key[len(root_of(recorded_key)) :]

    def play(self, speed: float, stop: threading.Event) -> None:
        started_s: float | None = None
        first_ns = 0
        for item in self.recording.messages():
            if started_s is None:
                started_s, first_ns = time.monotonic(), item.log_time_ns
            due_s = started_s + (item.log_time_ns - first_ns) / 1e9 / speed
            while not stop.is_set() and (wait := due_s - time.monotonic()) > 0:
                time.sleep(min(wait, MAX_SLEEP_S))
            if stop.is_set():
                return
            self.emit(item)

    def emit(self, item: Recorded) -> None:
        key = self.key(item.key)
        if item.topic.kind is Kind.QUERYABLE:
            payload = (
                encode(item.message)
                if item.message is not None
                else self.recording.scenario_text.encode()
            )
            with self.lock:
                self.answers[key] = payload
            if key not in self._queryables:
                self._queryables[key] = self.session.declare_queryable(
                    key, functools.partial(self._answer, key=key)
                )
            return
        publisher = self._publishers.get(key)
        if publisher is None:
            publisher = self._publishers[key] = self.session.declare_publisher(
                key, congestion_control=zenoh.CongestionControl.BLOCK
            )
        publisher.put(encode(item.message))
        self.published += 1

    def _answer(self, query: zenoh.Query, key: str) -> None:
        with self.lock:
            payload = self.answers.get(key)
        if payload is not None:
            query.reply(key, payload)


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        recording = Recording(args.recording)
    except RecordError as err:
        print(f"swarm replay: {err}", file=sys.stderr)
        return 2
    fleet_given = "--fleet" in (argv if argv is not None else sys.argv)
    return run_client(
        "replay", args, lambda session, keys: _replay(session, keys, recording, args, fleet_given)
    )


def _replay(
    session: zenoh.Session,
    keys: Keys,
    recording: Recording,
    args: argparse.Namespace,
    fleet_given: bool,
) -> int:
    stop = threading.Event()
    install_stop_signals(stop)
    replayer = Replayer(session, recording, keys.root if fleet_given else None)
    total = sum(n for topic, n in recording.counts.items() if topic.startswith("zs/"))
    _LOG.info("replaying %s: %d messages at %g x", args.recording, total, args.speed)
    replayer.play(args.speed, stop)
    _LOG.info("replayed %d messages", replayer.published)
    if args.hold_s is not None and not stop.is_set():
        stop.wait(args.hold_s)
    return 0


if __name__ == "__main__":
    sys.exit(main())
