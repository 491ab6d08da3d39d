"""`swarm record`: every topic of a running swarm into an MCAP file (messages/record_file.py
says what it holds), and/or served live to Foxglove over its WebSocket protocol
(foxglove-sdk), with the 3D scene (central/scene.py). `swarm up --record` and
`swarm up --foxglove` run it beside the swarm, started before the sim so that nothing is
missed.

It subscribes, as the operator, to every pub/sub row of the topic table; each message is
decoded and checked as every process does (a malformed one is dropped and counted in its
`diag`), then logged as JSON on the channel of its key. Central's status is asked about twice
a second and logged on `central/status`. Ctrl-C (or SIGTERM) closes the file.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import foxglove
import foxglove.mcap
import msgspec
import zenoh
from foxglove.channels import SceneUpdateChannel

from central.scene import SceneState
from central.status import OPERATOR_CONNECT_TIMEOUT_S, resolve_connection
from messages.argtypes import number, positive_float
from messages.central import CentralStatus
from messages.keys import Keys
from messages.record_file import CHUNK_BYTES, SCENE_TOPIC, message_schema, schema_name
from messages.scenario import ScenarioError, load_scenario_text
from messages.topics import TOPICS, Kind, topic_of
from messages.transport import (
    Shell,
    add_connection_args,
    install_stop_signals,
    obtain_scenario,
    query_one,
    run_client,
    settle_heap,
)

_LOG = logging.getLogger("zenswarm.record")
STATUS_PERIOD_S = 0.5  # central's status is asked this often
SCENE_PERIOD_S = 0.1  # the scene is redrawn at most this often (10 Hz)
PROGRESS_PERIOD_S = 5.0  # a line of counts this often on the log
SCENARIO_TIMEOUT_S = 10.0  # a recorder started before the sim waits this long for its scenario
port_number = number(int, 1, 65535)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="swarm record",
        description="Record every topic of a running swarm into an MCAP file (one channel per "
        "key expression, JSON with a JSON Schema, and the 3D scene), and/or serve it live to "
        "Foxglove (connect Foxglove to ws://HOST:PORT). Stops on Ctrl-C or after --duration-s.",
    )
    parser.add_argument("--out", type=Path, help="the MCAP file to write (must not exist)")
    parser.add_argument(
        "--foxglove-port",
        type=port_number,
        help="serve the run live to Foxglove on ws://--foxglove-host:PORT (1-65535)",
    )
    parser.add_argument(
        "--foxglove-host", default="127.0.0.1", help="address the WebSocket server binds to"
    )
    parser.add_argument(
        "--scenario", help="the run's scenario file (default: asked of the running sim)"
    )
    parser.add_argument(
        "--duration-s", type=positive_float, help="stop after this much wall time (s, > 0)"
    )
    parser.add_argument("--run", help="a run folder of `swarm up` (its connection.json)")
    add_connection_args(parser, OPERATOR_CONNECT_TIMEOUT_S)
    return parser


class Recorder:
    """Decoded messages -> the Foxglove channels of their keys (whatever sinks the context
    has: an MCAP writer, a WebSocket server) and the scene."""

    def __init__(self, context: foxglove.Context, scenario_text: str, root: str) -> None:
        self.context, self.root = context, root
        self.channels: dict[str, foxglove.Channel] = {}
        self.counts: dict[str, int] = {}
        self.scene = SceneState(load_scenario_text(scenario_text, "the recorded scenario"))
        self.scene_channel = SceneUpdateChannel(SCENE_TOPIC, context=context)
        self._scene_due_s = 0.0
        self._encoder = msgspec.json.Encoder()
        self.log(f"{root}/sim/scenario", {"toml": scenario_text})

    def channel(self, key: str) -> foxglove.Channel:
        """The channel of `key`, made on its first message with its row's schema (the topic
        table is searched once per key, not per message)."""
        found = self.channels.get(key)
        if found is None:
            topic, _values = topic_of(self.root, key)
            schema = foxglove.Schema(
                name=schema_name(topic),
                encoding="jsonschema",
                data=self._encoder.encode(message_schema(topic)),
            )
            found = foxglove.Channel(
                key, schema=schema, message_encoding="json", context=self.context
            )
            self.channels[key] = found
        return found

    def log(self, key: str, message: Any) -> None:
        """Log one message (a msgspec struct, or a dict for the scenario) on its key's channel."""
        self.channel(key).log(self._encoder.encode(message), log_time=time.time_ns())
        self.counts[key] = self.counts.get(key, 0) + 1
        if self.scene.feed(message):
            now_s = time.monotonic()
            if now_s >= self._scene_due_s:
                self._scene_due_s = now_s + SCENE_PERIOD_S
                self.scene_channel.log(self.scene.update(), log_time=time.time_ns())


def subscribe_everything(shell: Shell) -> None:
    """Every pub/sub row of the topic table, for every vehicle (the operator reads them all)."""
    for topic in TOPICS:
        if topic.kind is Kind.PUBSUB:
            shell.subscribe(topic.key(shell.keys.root))


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.out is None and args.foxglove_port is None:
        print("swarm record: nothing to do: give --out FILE.mcap and/or --foxglove-port PORT",
              file=sys.stderr)
        return 2
    if args.out is not None and args.out.exists():
        print(f"swarm record: {args.out} exists; choose another --out", file=sys.stderr)
        return 2
    if args.out is not None and not args.out.parent.is_dir():
        print(f"swarm record: no folder {args.out.parent} for --out", file=sys.stderr)
        return 2
    if args.scenario and not Path(args.scenario).is_file():
        print(f"swarm record: no scenario file {args.scenario}", file=sys.stderr)
        return 2
    resolve_connection(args)
    return run_client("record", args, lambda session, keys: _record(session, keys, args))


def _record(session: zenoh.Session, keys: Keys, args: argparse.Namespace) -> int:
    stop = threading.Event()
    install_stop_signals(stop)
    shell = Shell(session, keys, "operator", f"record{os.getpid()}", inbox_size=200_000)
    subscribe_everything(shell)  # before the scenario is asked: nothing published is missed
    shell.announce()
    try:
        _scenario, text, source = obtain_scenario(session, keys, args.scenario, SCENARIO_TIMEOUT_S)
    except ScenarioError as err:
        print(f"swarm record: {err}", file=sys.stderr)
        return 2
    context = foxglove.Context()
    options = foxglove.mcap.MCAPWriteOptions(chunk_size=CHUNK_BYTES)
    try:
        writer = (
            foxglove.open_mcap(args.out, context=context, writer_options=options)
            if args.out
            else None
        )
    except OSError as err:  # not writable, or taken meanwhile
        print(f"swarm record: cannot write {args.out}: {err}", file=sys.stderr)
        return 2
    server = None
    if args.foxglove_port is not None:
        try:
            server = foxglove.start_server(
                name=f"zenswarm {keys.fleet}", host=args.foxglove_host,
                port=args.foxglove_port, context=context,
            )
        except Exception as err:  # the SDK's own error type: a port in use, an address
            print(f"swarm record: cannot serve Foxglove on {args.foxglove_host}:"
                  f"{args.foxglove_port}: {err}", file=sys.stderr)
            return 1
        _LOG.info("Foxglove: connect to ws://%s:%d", args.foxglove_host, args.foxglove_port)
    recorder = Recorder(context, text, keys.root)
    _LOG.info("recording fleet %s (scenario from %s)%s", keys.fleet, source,
              f" into {args.out}" if args.out else "")
    try:
        _loop(shell, recorder, keys, stop, args.duration_s)
    finally:
        if writer is not None:
            writer.close()
        if server is not None:
            server.stop()
        shell.close()
    total = sum(recorder.counts.values())
    _LOG.info("recorded %d messages on %d keys%s", total, len(recorder.counts),
              f" into {args.out}" if args.out else "")
    return 0


def _loop(
    shell: Shell, recorder: Recorder, keys: Keys, stop: threading.Event, duration_s: float | None
) -> None:
    started_s = time.monotonic()
    status_due_s = progress_due_s = started_s
    settle_heap()
    while not stop.is_set():
        for item in shell.drain(first_timeout_s=0.05):
            recorder.log(item.key, item.message)
        now_s = time.monotonic()
        if now_s >= status_due_s:
            status_due_s = now_s + STATUS_PERIOD_S
            status = query_one(shell.session, keys.central_status, CentralStatus, 0.5)
            if status is not None:
                recorder.log(keys.central_status, status)
                shell.rejections.accept(keys.central_status)  # counted in its diag, as received
        if now_s >= progress_due_s:
            progress_due_s = now_s + PROGRESS_PERIOD_S
            _LOG.info("%d messages on %d keys so far", sum(recorder.counts.values()),
                      len(recorder.counts))
        if duration_s is not None and now_s - started_s >= duration_s:
            break
    for item in shell.drain():  # what arrived before the stop
        recorder.log(item.key, item.message)


if __name__ == "__main__":
    sys.exit(main())
