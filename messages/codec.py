"""Encoding and decoding on the wire: msgpack via msgspec, encoders/decoders built once.

A sample that fails to decode, has the wrong type, or comes from a peer with another schema
version is dropped and counted; it is logged once per sender and key per minute. Decoding never
raises into a process loop.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from typing import Any, Generic, TypeVar

import msgspec

from messages.header import SCHEMA_VERSION

T = TypeVar("T")

_LOG = logging.getLogger("zenswarm.codec")
_LOG_EVERY_S = 60.0

_encoder = msgspec.msgpack.Encoder()
_json_encoder = msgspec.json.Encoder()


def encode(message: Any) -> bytes:
    """msgpack bytes of a message struct."""
    return _encoder.encode(message)


def to_json(message: Any) -> bytes:
    """JSON bytes of a message struct, for logs and tools."""
    return _json_encoder.encode(message)


class Rejections:
    """Counts of accepted and rejected samples per key expression, for one process."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.received: Counter[str] = Counter()
        self.rejected: Counter[str] = Counter()
        self._last_log: dict[tuple[str, str], float] = {}

    def accept(self, key: str) -> None:
        with self._lock:
            self.received[key] += 1

    def reject(self, key: str, sender: str, reason: str) -> None:
        with self._lock:
            self.rejected[key] += 1
            now = time.monotonic()
            last = self._last_log.get((key, sender))
            if last is not None and now - last < _LOG_EVERY_S:
                return
            self._last_log[(key, sender)] = now
            count = self.rejected[key]
        _LOG.warning("rejected sample on %s from %s (%d so far): %s", key, sender, count, reason)

    def snapshot(self) -> tuple[dict[str, int], dict[str, int]]:
        with self._lock:
            return dict(self.received), dict(self.rejected)


class Decoder(Generic[T]):
    """Decodes one message type (or union) from msgpack; bad input becomes None and a count."""

    def __init__(self, message_type: type[T] | Any, rejections: Rejections) -> None:
        self._decoder: msgspec.msgpack.Decoder[T] = msgspec.msgpack.Decoder(message_type)
        self._rejections = rejections

    def decode(self, key: str, payload: bytes, sender_hint: str = "?") -> T | None:
        try:
            message = self._decoder.decode(payload)
        except (msgspec.DecodeError, msgspec.ValidationError) as err:
            self._rejections.reject(key, sender_hint, str(err))
            return None
        header = getattr(message, "header", None)
        if header is not None and header.schema_version != SCHEMA_VERSION:
            self._rejections.reject(
                key,
                header.sender,
                f"schema version {header.schema_version}, expected {SCHEMA_VERSION}",
            )
            return None
        self._rejections.accept(key)
        return message
