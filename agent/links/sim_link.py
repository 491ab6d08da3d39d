"""SimLink: the vehicle is the simulator's, reached over Zenoh."""

from __future__ import annotations

from collections.abc import Callable

from messages.sim import Actuation, Sensors
from messages.transport import Shell


class SimLink:
    """Sensors from `zs/{fleet}/sim/{vid}/sensors`, actuation to `.../actuation` (lockstep ack)."""

    def __init__(self, shell: Shell, vehicle_id: int) -> None:
        self._shell = shell
        self._vehicle_id = vehicle_id
        self._actuation_key = shell.keys.actuation(vehicle_id)

    def start(self, deliver: Callable[[Sensors], None]) -> None:
        # The shell's inbox is the agent's single queue: deliver is implicit there.
        del deliver
        self._shell.subscribe(self._shell.keys.sensors(self._vehicle_id), Sensors)

    def write(self, actuation: Actuation) -> None:
        self._shell.publish(self._actuation_key, actuation, express=True)

    def close(self) -> None:
        """Nothing of its own to release: the shell undeclares its subscriber."""
