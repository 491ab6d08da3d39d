"""What a recording holds, read back (messages/record_file.py), written by the recorder's own
channels (central/record.py `Recorder`) into foxglove-sdk's MCAP writer, with no swarm: every
row's JSON Schema is one that `jsonschema` accepts, messages come back equal and in order, and
a file cut short (a recorder killed before its summary) still gives what was written before
the cut, in order."""

from __future__ import annotations

import math

import foxglove
import foxglove.mcap
import jsonschema
import pytest
from mcap.reader import make_reader

from central.record import Recorder
from messages.central import CentralStatus, VehicleEntry
from messages.header import Header
from messages.keys import Keys
from messages.record_file import CHUNK_BYTES, RecordError, Recording, message_schema
from messages.topics import TOPICS, Kind
from messages.vehicle import HealthLevel, Mode, VehicleState

SCENARIO = """
name = "record-file"
[map]
width_m = 4.0
height_m = 3.0
[[vehicles]]
id = 1
x_m = 0.5
y_m = 0.5
"""
KEYS = Keys("file")


def state(i: int) -> VehicleState:
    return VehicleState(
        header=Header(stamp_ns=i * 50_000_000, sender="agent/1", seq=i), vehicle_id=1,
        x_m=0.5 + 0.001 * i, y_m=0.5, yaw_rad=0.0, speed_mps=0.1, turn_rate_radps=0.0,
        position_std_m=0.01, carrot_x_m=1.0, carrot_y_m=0.5, mode=Mode.IDLE,
    )


def write(path: object, count: int) -> list[VehicleState]:
    context = foxglove.Context()
    writer = foxglove.open_mcap(
        path, context=context,
        writer_options=foxglove.mcap.MCAPWriteOptions(chunk_size=CHUNK_BYTES),
    )
    recorder = Recorder(context, SCENARIO, KEYS.root)
    states = [state(i) for i in range(count)]
    for message in states:
        recorder.log(KEYS.state(1), message)
    writer.close()
    return states


@pytest.mark.parametrize("topic", [t for t in TOPICS if t.kind is not Kind.LIVELINESS],
                         ids=lambda t: t.template)
def test_every_rows_schema_is_valid_json_schema(topic: object) -> None:
    jsonschema.Draft202012Validator.check_schema(message_schema(topic))  # type: ignore[arg-type]


def test_a_recording_reads_back_equal_and_in_order(tmp_path: object) -> None:
    path = tmp_path / "run.mcap"  # type: ignore[operator]
    states = write(path, 200)
    recording = Recording(path)
    assert recording.complete and "record-file" in recording.scenario_text
    back = [r.message for r in recording.messages() if r.key == KEYS.state(1)]
    assert back == states
    assert recording.counts[KEYS.state(1)] == len(states)
    with path.open("rb") as stream:  # the writer's summary, read by mcap.dev's reader
        summary = make_reader(stream).get_summary()
    assert summary is not None and {c.topic for c in summary.channels.values()} == {
        KEYS.scenario, KEYS.state(1), "/scene"}  # the scene drawn from the states


def test_a_file_cut_short_gives_what_came_before_the_cut(tmp_path: object) -> None:
    path = tmp_path / "run.mcap"  # type: ignore[operator]
    states = write(path, 6000)  # several chunks of CHUNK_BYTES
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"  # type: ignore[operator]
    cut.write_bytes(data[: len(data) * 2 // 3])
    recording = Recording(cut)
    assert not recording.complete
    back = [r.message for r in recording.messages() if r.key == KEYS.state(1)]
    assert 0 < len(back) < len(states) and back == states[: len(back)]


def test_a_nan_recorded_as_null_reads_back_as_nan(tmp_path: object) -> None:
    """Central's status gives a vehicle with no state a NaN position; JSON writes it null."""
    context = foxglove.Context()
    path = tmp_path / "nan.mcap"  # type: ignore[operator]
    writer = foxglove.open_mcap(path, context=context)
    recorder = Recorder(context, SCENARIO, KEYS.root)
    entry = VehicleEntry(vehicle_id=1, alive=True, x_m=math.nan, y_m=0.5, yaw_rad=math.nan,
                         mode=Mode.IDLE, task_id="", health=HealthLevel.OK, last_seen_ns=0)
    status = CentralStatus(header=Header(stamp_ns=1, sender="central/0", seq=1),
                           vehicles=(entry,), targets=())
    recorder.log(KEYS.central_status, status)
    writer.close()
    (back,) = [r.message for r in Recording(path).messages() if r.key == KEYS.central_status]
    (vehicle,) = back.vehicles
    assert math.isnan(vehicle.x_m) and math.isnan(vehicle.yaw_rad) and vehicle.y_m == 0.5
    assert back.header == status.header


def test_what_is_no_recording_is_refused_with_its_name(tmp_path: object) -> None:
    junk = tmp_path / "junk.mcap"  # type: ignore[operator]
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(RecordError, match="junk.mcap: not a readable MCAP"):
        Recording(junk)
    with pytest.raises(RecordError, match="No such file"):
        Recording(tmp_path / "missing.mcap")  # type: ignore[operator]
