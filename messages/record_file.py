"""What a recording of a swarm holds (MCAP, https://mcap.dev), and reading one back.

One MCAP channel per key expression (`zs/{fleet}/vehicle/3/state`, ...), its messages JSON,
with a JSON Schema made from the msgspec type of the key's row in the topic table
(messages/topics.py), so that Foxglove shows every field by name. Queryables are recorded as
what they answered: `sim/scenario` once, as {"toml": text}; `central/status` about twice a
second. Log times are wall-clock ns at the recorder; every message's own header keeps its
stamp (sim time). A channel `/scene` holds the 3D scene (foxglove.SceneUpdate, protobuf).

JSON has no NaN: msgspec writes a NaN (central's status gives a vehicle with no state yet a NaN
position) as null, and reading it back puts a NaN wherever a float field holds a null.

Pure of transport: `mcap` (the reader of mcap.dev) and msgspec only.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec
import msgspec.inspect as mi
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

from messages.topics import Kind, Topic, TopicError, topic_of

SCENARIO_SCHEMA: dict[str, Any] = {
    "title": "Scenario",
    "description": "the scenario's TOML text, as the sim's queryable answers it",
    "type": "object",
    "properties": {"toml": {"type": "string"}},
    "required": ["toml"],
}
SCENE_TOPIC = "/scene"
# the recorder closes a chunk at this size: a recorder that is killed loses at most this much
# of its file's end (what is before is read without the summary, which only close() writes)
CHUNK_BYTES = 128 * 1024


class RecordError(Exception):
    """A file that is no recording of zenswarm (not MCAP, or without a scenario)."""


def message_schema(topic: Topic) -> dict[str, Any]:
    """The JSON Schema of a topic's messages (msgspec's, draft 2020-12), titled by its type."""
    if topic.message is bytes:
        return SCENARIO_SCHEMA
    schema = msgspec.json.schema(topic.message)
    schema.setdefault("title", " | ".join(topic.message_names()))
    return schema


def schema_name(topic: Topic) -> str:
    return "zenswarm." + "_or_".join(topic.message_names())


def root_of(key: str) -> str:
    """The `zs/{fleet}` root of a full key."""
    parts = key.split("/")
    if len(parts) < 3 or parts[0] != "zs":
        raise TopicError(f"{key!r} is not a zenswarm key (zs/{{fleet}}/...)")
    return "/".join(parts[:2])


@dataclass(frozen=True)
class Recorded:
    """One message of a recording: its key, its row, the decoded message (None for the
    scenario, whose text is `text`), the recorder's log time (ns) and the JSON as recorded."""

    key: str
    topic: Topic
    message: Any
    log_time_ns: int
    data: bytes


class Recording:
    """A recording read back: its scenario text, fleet root and messages in log-time order."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.complete = True  # False: the file has no summary (its recorder was killed)
        try:
            with self.path.open("rb") as stream:
                reader = make_reader(stream)
                try:
                    self.counts = _channel_counts(reader)
                except McapError:
                    self.complete, self.counts = False, {}
            text = next((str(json.loads(r.data)["toml"]) for r in self.messages()
                         if r.topic.kind is Kind.QUERYABLE and r.message is None), None)
        except (OSError, ValueError, EOFError, McapError) as err:
            raise RecordError(f"{self.path}: not a readable MCAP recording ({err})") from None
        if text is None:
            raise RecordError(f"{self.path}: no sim/scenario channel: not a zenswarm recording")
        self.scenario_text: str = text

    def messages(self) -> Iterator[Recorded]:
        """Every message on a key-expression channel, decoded with its row's type."""
        decoders: dict[str, tuple[Topic, Any]] = {}
        with self.path.open("rb") as stream:
            for channel, message in _records(stream, self.complete):
                if not channel.topic.startswith("zs/"):
                    continue
                found = decoders.get(channel.topic)
                if found is None:
                    topic, _values = topic_of(root_of(channel.topic), channel.topic)
                    decoder = None if topic.message is bytes else _JsonDecoder(topic.message)
                    found = decoders[channel.topic] = (topic, decoder)
                topic, decoder = found
                decoded = decoder.decode(message.data) if decoder is not None else None
                yield Recorded(channel.topic, topic, decoded, message.log_time, message.data)


class _JsonDecoder:
    """A message type's JSON decoder that reads a null in a float field as the NaN it was."""

    def __init__(self, message_type: Any) -> None:
        self.type = message_type
        self.info = mi.type_info(message_type)
        self.typed = msgspec.json.Decoder(message_type)

    def decode(self, data: bytes) -> Any:
        try:
            return self.typed.decode(data)
        except msgspec.ValidationError:  # a NaN, written as null (or a true error: raised)
            raw = msgspec.json.decode(data)
            return msgspec.convert(_nan_for_null(raw, self.info), self.type)


def _nan_for_null(value: Any, info: Any) -> Any:
    """`value` (JSON builtins) with None -> NaN where `info` (msgspec.inspect) is a float."""
    if value is None:
        floats = isinstance(info, mi.FloatType) or (
            isinstance(info, mi.UnionType)
            and not any(isinstance(t, mi.NoneType) for t in info.types)
            and any(isinstance(t, mi.FloatType) for t in info.types)
        )
        return math.nan if floats else None
    if isinstance(info, mi.StructType) and isinstance(value, dict):
        for f in info.fields:
            if f.encode_name in value:
                value[f.encode_name] = _nan_for_null(value[f.encode_name], f.type)
    elif isinstance(info, mi.UnionType) and isinstance(value, dict):
        for option in info.types:  # a tagged union: the struct whose tag the value carries
            if isinstance(option, mi.StructType) and (
                option.tag_field is None or value.get(option.tag_field) == option.tag
            ):
                return _nan_for_null(value, option)
    elif isinstance(info, mi.VarTupleType | mi.ListType) and isinstance(value, list):
        return [_nan_for_null(item, info.item_type) for item in value]
    elif isinstance(info, mi.TupleType) and isinstance(value, list):
        return [_nan_for_null(v, t) for v, t in zip(value, info.item_types, strict=False)]
    elif isinstance(info, mi.DictType) and isinstance(value, dict):
        return {k: _nan_for_null(v, info.value_type) for k, v in value.items()}
    return value


def _channel_counts(reader: Any) -> dict[str, int]:
    """Messages per channel topic, from the file's statistics."""
    summary = reader.get_summary()
    if summary is None or summary.statistics is None:
        return {}
    by_id = summary.statistics.channel_message_counts
    return {channel.topic: by_id.get(cid, 0) for cid, channel in summary.channels.items()}


def _records(stream: Any, complete: bool) -> Iterator[tuple[Any, Any]]:
    """(channel, message) in log-time order; a file without its summary is read from the
    start to where it ends (the recorder writes in log-time order)."""
    if complete:
        for _schema, channel, message in make_reader(stream).iter_messages(log_time_order=True):
            yield channel, message
        return
    channels: dict[int, Channel] = {}
    try:
        for record in StreamReader(stream).records:  # chunks decompressed, record by record
            if isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message) and record.channel_id in channels:
                yield channels[record.channel_id], record
    except (EndOfFile, struct.error):  # cut off inside a record
        return


def is_queryable(topic: Topic) -> bool:
    return topic.kind is Kind.QUERYABLE
