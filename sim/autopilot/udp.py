"""Px4UdpEndpoint: a Px4Autopilot on UDP, on PX4 SITL's ports, with optional MAVLink 2 signing.

PX4 SITL instance i binds 14580 + i and sends to 14540 + i (the offboard API side: MAVSDK,
MAVROS, our agent), and binds 18570 + i and sends to 14550 (the ground station). Like PX4, a
channel answers whoever last sent to it once someone has. All ports are parameters.
Signing (when a key is given): outgoing frames are signed; incoming frames that are unsigned,
wrongly signed or replayed are dropped by pymavlink's parser and counted in `rejected_frames`.
"""

from __future__ import annotations

import socket
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mav

from sim.autopilot.core import Inbound, Px4Autopilot
from sim.autopilot.vehicle import InnerSetpoint, VehicleState

MAX_DATAGRAM = 65535
MAX_DATAGRAMS_PER_STEP = 512
SIGNING_EPOCH_S = 1420070400  # 2015-01-01, the origin of MAVLink 2 signing timestamps


def signing_timestamp_now() -> int:
    """A MAVLink 2 signing timestamp (10 us units since 2015-01-01) from the wall clock."""
    return int((time.time() - SIGNING_EPOCH_S) * 100_000)


@dataclass(frozen=True, slots=True)
class SitlPorts:
    offboard_local: int
    offboard_remote: int
    gcs_local: int
    gcs_remote: int

    @staticmethod
    def for_instance(i: int) -> SitlPorts:
        return SitlPorts(14580 + i, 14540 + i, 18570 + i, 14550)


class _Writer:
    """The file-like object pymavlink's MAVLink.send writes packed frames to."""

    def __init__(self, sock: socket.socket, remote: tuple[str, int]) -> None:
        self.sock, self.remote = sock, remote

    def write(self, buf: bytes) -> None:
        try:
            self.sock.sendto(buf, self.remote)
        except OSError:
            pass  # nobody listening yet (ICMP unreachable on loopback): UDP is lossy anyway


class MavlinkUdpChannel:
    """One UDP socket speaking MAVLink 2 as (system_id, component_id)."""

    def __init__(
        self,
        host: str,
        local_port: int,
        remote_port: int,
        *,
        system_id: int,
        component_id: int = mav.MAV_COMP_ID_AUTOPILOT1,
        signing_key: bytes | None = None,
        link_id: int = 0,
    ) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, local_port))
        self.sock.setblocking(False)
        self._writer = _Writer(self.sock, (host, remote_port))
        self.mav = mav.MAVLink(self._writer, system_id, component_id)
        self.mav.robust_parsing = True
        self.rejected_frames = 0
        if signing_key is not None:
            if len(signing_key) != 32:
                raise ValueError("a MAVLink 2 signing key is 32 bytes")
            self.mav.signing.secret_key = signing_key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = link_id
            self.mav.signing.timestamp = signing_timestamp_now()

    @property
    def local_port(self) -> int:
        return int(self.sock.getsockname()[1])

    def receive(self) -> list[mav.MAVLink_message]:
        """Every message that has arrived (non-blocking), bad frames counted and dropped."""
        out: list[mav.MAVLink_message] = []
        for _ in range(MAX_DATAGRAMS_PER_STEP):
            try:
                data, sender = self.sock.recvfrom(MAX_DATAGRAM)
            except BlockingIOError:
                break
            except ConnectionRefusedError:
                continue  # a stale ICMP error for an earlier send: not a datagram
            self._writer.remote = sender
            for msg in self.mav.parse_buffer(data) or []:
                if msg.get_type() == "BAD_DATA":
                    self.rejected_frames += 1
                else:
                    out.append(msg)
        return out

    def send(self, msg: mav.MAVLink_message) -> None:
        self.mav.send(msg)

    def close(self) -> None:
        self.sock.close()


class Px4UdpEndpoint:
    """The autopilot's two MAVLink channels (0: offboard API, 1: ground station)."""

    def __init__(
        self,
        autopilot: Px4Autopilot,
        ports: SitlPorts,
        *,
        host: str = "127.0.0.1",
        signing_key: bytes | None = None,
    ) -> None:
        self.autopilot = autopilot
        self.channels = [
            MavlinkUdpChannel(
                host,
                local,
                remote,
                system_id=autopilot.system_id,
                signing_key=signing_key,
                link_id=i,
            )
            for i, (local, remote) in enumerate(
                ((ports.offboard_local, ports.offboard_remote), (ports.gcs_local, ports.gcs_remote))
            )
        ]

    @property
    def rejected_frames(self) -> int:
        return sum(c.rejected_frames for c in self.channels)

    def step(self, now_s: float, vehicle: VehicleState) -> InnerSetpoint:
        """Read every channel, step the autopilot at now_s, send what it produced."""
        inbound = [Inbound(i, m) for i, c in enumerate(self.channels) for m in c.receive()]
        result = self.autopilot.step(now_s, inbound, vehicle)
        for out in result.outbound:
            targets = self.channels if out.channel is None else [self.channels[out.channel]]
            for channel in targets:
                channel.send(out.msg)
        return result.setpoint

    def close(self) -> None:
        for channel in self.channels:
            channel.close()
