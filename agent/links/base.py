"""The contract between an agent and its vehicle."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

from messages.sim import Actuation, Sensors


class VehicleLink(Protocol):
    """Where an agent gets its vehicle's sensors and sends its actuator commands.

    start(deliver): begin delivering every Sensors reading to `deliver` (called from the link's
        own thread; it only queues). Readings carry the vehicle's time in header.stamp_ns.
    write(actuation): send motor commands; must not block for long.
    close(): stop delivering and release the link.
    Implementations: SimLink (over Zenoh to the simulator); a MAVLink link comes with deployment.
    """

    def start(self, deliver: Callable[[Sensors], None]) -> None: ...

    def write(self, actuation: Actuation) -> None: ...

    def close(self) -> None: ...
