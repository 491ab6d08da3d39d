"""Records, replay and the live view across real processes (issue 13, items 2 and 3).

One lockstep swarm runs to its time limit with `swarm record` beside it, writing an MCAP file
and serving Foxglove's WebSocket protocol at once. Then:

- the MCAP, read with the `mcap` reader (mcap.dev's, not the writer's library): one channel
  per key expression that a process published on, each with a JSON Schema that
  `jsonschema` accepts and that its messages validate against, and on every key exactly as
  many messages as its publisher counted (`diag`'s `published`, asked of every process);
- a WebSocket client speaking the Foxglove protocol (`websockets`, the scene decoded with
  `protobuf` from the schema the server advertises) gets a vehicle state that decodes as a
  `VehicleState`, and a scene whose boxes are the scenario's and whose vehicles stand at poses
  the sim published;
- `swarm plot RUN.mcap`'s true tracks are the Truth stream this test received itself;
- `swarm replay` of the file gives the same `swarm status` as the live run at its end.
"""

from __future__ import annotations

import asyncio
import base64
import json
import math
import os
import signal
import struct
import subprocess
import sys
import threading
from collections import defaultdict
from pathlib import Path
from typing import Any

import jsonschema
import msgspec
import pytest
import websockets
import zenoh
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

from messages.diag import Diagnostics
from messages.keys import Keys
from messages.sim import Truth
from messages.transport import client_config
from messages.vehicle import VehicleState
from sim.launcher import free_port
from sim.plot import trace_of_recording
from sim.recording import wait_for_token
from tests.integration.conftest import ROOT, Processes, wait_until

pytestmark = pytest.mark.integration

SCENARIO = """
name = "record"
seed = 4
[map]
width_m = 5.0
height_m = 3.0
obstacles = [{ xmin_m = 2.0, ymin_m = 1.0, xmax_m = 2.6, ymax_m = 2.0 }]
[[vehicles]]
id = 1
x_m = 0.6
y_m = 0.6
[[vehicles]]
id = 2
x_m = 0.6
y_m = 2.4
[[targets]]
id = "A"
x_m = 4.2
y_m = 0.8
[[targets]]
id = "B"
x_m = 4.2
y_m = 2.2
[central]
mode = "closest"
[success]
time_limit_s = 14.0
"""
BOX = (2.0, 1.0, 2.6, 2.0)
FLEET = "rec"
WAIT_S = 120.0  # any one wait below, far above what a loaded 2-core machine needs
STATUS_POLLS = 2  # statuses the recorder must log after the sim stopped (one may be mid-air)


class FoxgloveClient:
    """A Foxglove WebSocket client in a thread: subscribes to the scene and vehicle 1's state
    as they are advertised, and keeps what they bring."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.advertised: dict[int, dict[str, Any]] = {}
        self.messages: dict[str, list[bytes]] = defaultdict(list)
        self.done = threading.Event()
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)

    def wanted(self, topic: str) -> bool:
        return topic == "/scene" or topic == f"zs/{FLEET}/vehicle/1/state"

    def _run(self) -> None:
        try:
            asyncio.run(asyncio.wait_for(self._session(), WAIT_S))
        except BaseException as err:  # noqa: BLE001 - reported by the test, not lost
            self.error = err

    async def _session(self) -> None:
        async with websockets.connect(
            f"ws://127.0.0.1:{self.port}", subprotocols=["foxglove.sdk.v1"], max_size=None
        ) as ws:
            while not self.done.is_set():
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.5)
                except TimeoutError:
                    await self._subscribe_missing(ws)
                    continue
                if isinstance(frame, str):
                    self._on_text(json.loads(frame))
                    await self._subscribe_missing(ws)
                else:  # opcode 1: message data, subscription id (u32), log time (u64), payload
                    opcode, subscription = struct.unpack_from("<BI", frame)
                    if opcode == 1 and subscription in self.advertised:
                        self.messages[self.advertised[subscription]["topic"]].append(frame[13:])

    def _on_text(self, message: dict[str, Any]) -> None:
        if message.get("op") == "advertise":
            for channel in message["channels"]:
                if self.wanted(channel["topic"]):
                    self.advertised[channel["id"]] = channel | {"subscribed": False}
        elif message.get("op") == "status" and "Unknown channel" in message.get("message", ""):
            for channel in self.advertised.values():  # advertised before it was registered
                channel["subscribed"] = False

    async def _subscribe_missing(self, ws: Any) -> None:
        for cid, channel in self.advertised.items():
            if not channel["subscribed"] and len(self.messages[channel["topic"]]) == 0:
                channel["subscribed"] = True
                await ws.send(json.dumps({"op": "subscribe",
                                          "subscriptions": [{"id": cid, "channelId": cid}]}))


def scene_class(schema_b64: str) -> Any:
    """The message class of foxglove.SceneUpdate from the FileDescriptorSet advertised."""
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName("foxglove.SceneUpdate"))


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "central.cli", *args], cwd=ROOT,
                          capture_output=True, text=True, timeout=WAIT_S)


def sim_time_part(status: dict[str, Any]) -> dict[str, Any]:
    """Central's status without what it measures on the wall clock (how long the stopped sim
    and the links have been silent, and the warnings it raises on that: "(wall)") and without
    the reply's own sequence number."""
    vehicles = [{k: v for k, v in row.items() if k != "link_silent_s"}
                for row in status["vehicles"]]
    header = {k: v for k, v in status["header"].items() if k != "seq"}
    warnings = [w for w in status["warnings"] if "(wall)" not in w]
    rest = {k: v for k, v in status.items()
            if k not in ("sim_silent_s", "vehicles", "header", "warnings")}
    return rest | {"vehicles": vehicles, "header": header, "warnings": warnings}


def diagnostics(session: zenoh.Session, keys: Keys) -> list[Diagnostics]:
    decoder = msgspec.msgpack.Decoder(Diagnostics)
    replies = session.get(f"{keys.root}/diag/**", timeout=5.0)
    return [decoder.decode(r.ok.payload.to_bytes()) for r in replies if r.ok is not None]


def test_record_foxglove_replay(processes: Processes, tmp_path: Path) -> None:
    scenario = tmp_path / "record.toml"
    scenario.write_text(SCENARIO)
    record_file, plot_file = tmp_path / "run.mcap", tmp_path / "run.png"
    endpoint, ws_port, keys = f"tcp/127.0.0.1:{free_port()}", free_port(), Keys(FLEET)
    common = ["--connect", endpoint, "--fleet", FLEET]
    processes.start("router", "-m", "central.router", "--listen", endpoint, "--fleet", FLEET)
    truths: list[Truth] = []
    decode_truth = msgspec.msgpack.Decoder(Truth).decode
    with zenoh.open(client_config([endpoint])) as session:
        session.declare_subscriber(keys.truth,
                                   lambda s: truths.append(decode_truth(s.payload.to_bytes())))
        recorder = processes.start(
            "record", "-m", "central.record", "--out", str(record_file), "--foxglove-port",
            str(ws_port), "--scenario", str(scenario), *common,
        )
        assert wait_for_token(session, keys.alive("operator", f"record{recorder.pid}"), WAIT_S)
        client = FoxgloveClient(ws_port)
        client.thread.start()
        processes.start("sim", "-m", "sim", str(scenario), "--lockstep", *common)
        processes.start("central", "-m", "central", "--scenario", str(scenario), *common)
        for vehicle in (1, 2):
            processes.start(f"agent{vehicle}", "-m", "agent", "--id", str(vehicle), *common)
        wait_until(lambda: "sim stopped" in processes.log("sim"), WAIT_S, "the time limit")
        for vehicle in (1, 2):  # its watchdog's stop is the last thing an agent puts
            wait_until(lambda v=vehicle: "stopping the motors" in processes.log(f"agent{v}"),
                       WAIT_S, f"agent {vehicle}'s failsafe stop")

        def statuses_recorded() -> int:
            me = f"record{recorder.pid}"
            mine = [d for d in diagnostics(session, keys) if d.process_id == me]
            return mine[0].received.get(keys.central_status, 0) if mine else 0

        def published_now() -> dict[str, int]:
            counts: dict[str, int] = defaultdict(int)
            for diag in diagnostics(session, keys):
                for key, count in diag.published.items():
                    counts[key] += count
            return counts

        def quiet() -> dict[str, int] | None:
            """The publishers' counts once they stay the same over STATUS_POLLS statuses
            recorded."""
            before, polls = published_now(), statuses_recorded()
            wait_until(lambda: statuses_recorded() >= polls + STATUS_POLLS, WAIT_S,
                       "the recorder's statuses of the stopped run")
            after = published_now()
            return after if after == before else None

        published = wait_until(quiet, WAIT_S, "the publishers to go quiet")
        assert isinstance(published, dict)
        live_status = cli("status", "--json", *common)
        assert live_status.returncode == 0, live_status.stderr
        wait_until(lambda: all(client.messages[t] for t in (
            "/scene", f"zs/{FLEET}/vehicle/1/state")) or client.error, WAIT_S, "Foxglove data")
        client.done.set()
        client.thread.join(10)
        os.kill(recorder.pid, signal.SIGTERM)
        assert recorder.wait(WAIT_S) == 0, processes.log("record")
    assert client.error is None, repr(client.error)
    assert truths and truths[-1].vehicle_contact_count == 0

    # -- the MCAP, read with mcap.dev's reader --------------------------------------------
    with record_file.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        counts = summary.statistics.channel_message_counts
        channels = {c.topic: (c, summary.schemas[c.schema_id]) for c in summary.channels.values()}
        firsts: dict[str, bytes] = {}
        for _schema, channel, message in reader.iter_messages():
            firsts.setdefault(channel.topic, message.data)
    queried = {keys.scenario, keys.central_status}  # queryables, recorded as they answered
    assert set(channels) == set(published) | queried | {"/scene"}
    assert published[keys.truth] > 100 and published[keys.state(1)] > 10  # it really ran
    for topic, (channel, schema) in channels.items():
        if topic == "/scene":
            continue
        assert (channel.message_encoding, schema.encoding) == ("json", "jsonschema"), topic
        document = json.loads(schema.data)
        jsonschema.Draft202012Validator.check_schema(document)
        jsonschema.validate(json.loads(firsts[topic]), document)
        if topic not in queried:
            assert counts[channel.id] == published[topic], topic  # every message the bus had

    # -- Foxglove: a vehicle state and the scene -------------------------------------------
    state = msgspec.json.decode(client.messages[f"zs/{FLEET}/vehicle/1/state"][0],
                                type=VehicleState)
    assert state.vehicle_id == 1
    scene_channel = next(c for c in client.advertised.values() if c["topic"] == "/scene")
    assert scene_channel["schemaName"] == "foxglove.SceneUpdate"
    scene = scene_class(scene_channel["schema"]).FromString(client.messages["/scene"][-1])
    entities = {e.id: e for e in scene.entities}
    cube = entities["obstacle/0"].cubes[0]
    xmin, ymin, xmax, ymax = BOX
    assert math.isclose(cube.pose.position.x, (xmin + xmax) / 2)
    assert math.isclose(cube.pose.position.y, (ymin + ymax) / 2)
    assert (round(cube.size.x, 9), round(cube.size.y, 9)) == (round(xmax - xmin, 9),
                                                              round(ymax - ymin, 9))
    true_poses = {(p.vehicle_id, p.x_m, p.y_m) for t in truths for p in t.vehicles}
    for vehicle in (1, 2):
        body = entities[f"vehicle/{vehicle}"].cylinders[0].pose.position
        assert (vehicle, body.x, body.y) in true_poses  # drawn where the sim had it

    # -- swarm plot of the MCAP: the true tracks are the Truth stream ------------------------
    trace = trace_of_recording(record_file)
    for vehicle in (1, 2):
        seen = [[t.sim_time_ns / 1e9, p.x_m, p.y_m] for t in truths for p in t.vehicles
                if p.vehicle_id == vehicle]
        assert [list(s) for s in trace["vehicles"][str(vehicle)]["true"]] == seen
    plotted = cli("plot", str(record_file), "--out", str(plot_file))
    assert plotted.returncode == 0 and plot_file.stat().st_size > 0, plotted.stderr

    # -- swarm replay: the same status as the live run at its end ----------------------------
    for process in processes.started[2:]:  # the swarm goes; the router stays
        process.terminate()
        process.wait(WAIT_S)
    replay = processes.start("replay", "-m", "central.replay", str(record_file), "--speed",
                             "20", "--hold-s", str(WAIT_S), *common)
    wait_until(lambda: "replayed" in processes.log("replay"), WAIT_S, "the replay's end")
    replayed_status = cli("status", "--json", *common)
    assert replayed_status.returncode == 0, replayed_status.stderr
    assert sim_time_part(json.loads(replayed_status.stdout)) == sim_time_part(
        json.loads(live_status.stdout))
    replay.terminate()
