"""MavlinkLink's setup: link URLs, the signing key and timestamp store, and its typed errors.

Pure (stdlib only), so it is tested without a connection. MAVLink 2 signing timestamps are
10 us ticks since 2015-01-01 00:00 UTC and must rise per (link id, system, component) stream,
also across restarts: hence the persisted timestamp next to the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlparse

SIGNING_EPOCH_S = 1420070400
TICKS_PER_S = 100_000
MAV_RESULT_NAMES = {
    0: "ACCEPTED",
    1: "TEMPORARILY_REJECTED",
    2: "DENIED",
    3: "UNSUPPORTED",
    4: "FAILED",
    5: "IN_PROGRESS",
    6: "CANCELLED",
}


class LinkError(Exception):
    """Base of the link's errors."""


class LinkTimeout(LinkError):
    """No autopilot heartbeat within the bound."""


class CommandTimeout(LinkError):
    def __init__(self, command: int, attempts: int) -> None:
        super().__init__(f"command {command}: no COMMAND_ACK after {attempts} attempts")
        self.command, self.attempts = command, attempts


class CommandDenied(LinkError):
    """The autopilot answered with a result other than ACCEPTED; `reason` is the STATUSTEXT
    it sent meanwhile, if any."""

    def __init__(self, command: int, result: int, reason: str | None) -> None:
        name = MAV_RESULT_NAMES.get(result, str(result))
        super().__init__(f"command {command}: {name}" + (f" ({reason})" if reason else ""))
        self.command, self.result, self.reason = command, result, reason


@dataclass(frozen=True, slots=True)
class SigningConfig:
    key_path: Path
    timestamp_path: Path | None = None  # default: the key's path + ".timestamp"
    link_id: int = 0

    def stamp_path(self) -> Path:
        return self.timestamp_path or self.key_path.with_name(self.key_path.name + ".timestamp")


def connection_args(url: str) -> tuple[str, int]:
    """A link URL -> (pymavlink device string, baud). ValueError names a bad URL."""
    parsed = urlparse(url)
    scheme, netloc = parsed.scheme, parsed.netloc
    if scheme == "serial":
        device, _, baud = parsed.path.rpartition(":")
        if not device or not baud.isdigit():
            raise ValueError(f"{url!r}: expected serial:///dev/NAME:BAUD")
        return device, int(baud)
    if scheme in ("udpin", "udpout", "tcp", "udp"):
        host, _, port = netloc.rpartition(":")
        if not port.isdigit():
            raise ValueError(f"{url!r}: expected {scheme}://HOST:PORT")
        if scheme == "udp":  # MAVSDK's udp://[host]:port listens
            return f"udpin:{host or '0.0.0.0'}:{port}", 0
        if not host:
            raise ValueError(f"{url!r}: expected {scheme}://HOST:PORT")
        return f"{scheme}:{host}:{port}", 0
    raise ValueError(f"{url!r}: scheme must be serial, udpin, udpout, tcp or udp")


def load_signing(config: SigningConfig, wall_s: float) -> tuple[bytes, int]:
    """The key and the first timestamp: max(wall clock, persisted + 1 s) in 10 us ticks (the
    1 s margin covers frames signed after the last persist)."""
    key = config.key_path.read_bytes()
    if len(key) != 32:
        raise ValueError(f"{config.key_path}: a MAVLink 2 signing key is 32 bytes, got {len(key)}")
    now_ticks = int(max(wall_s - SIGNING_EPOCH_S, 0.0) * TICKS_PER_S)
    path = config.stamp_path()
    persisted = int(path.read_text().strip() or 0) if path.exists() else 0
    return key, max(now_ticks, persisted + TICKS_PER_S if persisted else 0)


def persist_timestamp(path: Path, ticks: int) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(f"{ticks}\n")
    tmp.replace(path)
