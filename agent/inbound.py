"""What an agent takes from the bus once it has decoded it: the checks only it can make.

The transport has already refused values out of bounds (NaN, inf), senders that are not who
the key says and replays (messages/admission.py). Here, with the agent's own state: a point
to plan to off this map (a bid request's target, a GoTo or a route stop, the camera's fix of
this vehicle), a stamp far ahead of the vehicle's clock (its newest Sensors), and a command id
that jumps. A refused message is counted on its key with its reason in the process's
Rejections (the Shell's, so Diagnostics shows it) and the node never sees it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from agent.patrol import zone_problem
from agent.planning.grid import GridSpec
from messages.admission import CommandGate, Refusal, off_map, stamp_problem
from messages.central import BidRequest
from messages.codec import Rejections
from messages.command import Drive, Follow, FollowRoute, GoTo, Hold, Land, Patrol, Release
from messages.fence import Geofence, fence_problems
from messages.keys import Keys
from messages.operator import ManualControl
from messages.scenario import MapSpec
from messages.sim import CameraFrame, Sensors
from messages.vehicle import Intent

# How far ahead of the vehicle's clock (s) a peer's stamp may be. The peers stamp with the
# same sim time; central's clock (the camera's) lags it by the camera latency. 10 s is far
# above any such lag and far below a stamp that could freeze a neighbour's Intent (the
# newest stamp wins in agent/neighbours.py) or a command's ordering for a mission's length.
AHEAD_S = 10.0


class AgentInbound:
    """The agent's admission: `admit(inbox, clock_ns, last_command_id)` returns the messages
    to act on, in order; the others are counted in `rejections`."""

    def __init__(self, vehicle_id: int, keys: Keys, world: MapSpec) -> None:
        self.vehicle_id, self.keys, self.world = vehicle_id, keys, world
        self.spec = GridSpec.covering(world.width_m, world.height_m, world.cell_m)  # Patrol
        self.rejections = Rejections()  # the process puts the Shell's here
        self.commands = CommandGate()

    def admit(self, inbox: Sequence[Any], clock_ns: int | None, last_command_id: int) -> list[Any]:
        readings = [
            m.header.stamp_ns
            for m in inbox
            if isinstance(m, Sensors) and m.vehicle_id == self.vehicle_id
        ]
        clock = max([clock_ns or 0, *readings]) if readings or clock_ns else None
        kept: list[Any] = []
        for message in inbox:
            refusal = self._refusal(message, clock, last_command_id)
            if refusal is None:
                kept.append(message)
                continue
            reason, detail = refusal
            sender = message.header.sender
            self.rejections.reject(self._key(message), sender, detail, reason, accepted=True)
        return kept

    def _refusal(self, message: Any, clock_ns: int | None, last_command_id: int) -> Refusal | None:
        match message:
            case BidRequest():
                for target in message.targets:
                    found = self._off_map(f"target {target.target_id}", target.x_m, target.y_m)
                    if found:
                        return "off_map", found
                return self._stamp(message.header.stamp_ns, clock_ns)
            case (
                GoTo() | FollowRoute() | Hold() | Land() | Release() | Follow() | Patrol() | Drive()
            ):
                if message.vehicle_id != self.vehicle_id:
                    return None  # the node ignores it (the transport refuses it on our key)
                return self._command(message, clock_ns, last_command_id)
            case Intent() | ManualControl():
                return self._stamp(message.header.stamp_ns, clock_ns)
            case CameraFrame():
                for fix in message.fixes:
                    if fix.object_kind == "vehicle" and fix.object_id == str(self.vehicle_id):
                        found = self._off_map("this vehicle's fix", fix.x_m, fix.y_m)
                        if found:
                            return "off_map", found
                return self._stamp(message.capture_ns, clock_ns)
            case Geofence():  # a polygon not simple or off this map: the fence is not applied
                world = self.world
                bad = fence_problems(message.fence, world.width_m, world.height_m, (), 0.0)
                return ("invalid", f"{bad[0][0]}: {bad[0][1]}") if bad else None
        return None

    def _command(
        self,
        command: GoTo | FollowRoute | Hold | Land | Release | Follow | Patrol | Drive,
        clock_ns: int | None,
        last_command_id: int,
    ) -> Refusal | None:
        if isinstance(command, GoTo):
            found = self._off_map(f"goal {command.target_id}", command.x_m, command.y_m)
            if found:
                return "off_map", found
        if isinstance(command, Patrol) and (found := zone_problem(command, self.spec)):
            return "invalid", found  # the zone does not fit this map
        if isinstance(command, Follow) and command.keep_in is not None:
            if found := zone_problem(command.keep_in, self.spec):
                return "invalid", f"keep-in: {found}"
        if isinstance(command, FollowRoute):
            for stop in command.stops:
                found = self._off_map(f"stop {stop.target_id}", stop.x_m, stop.y_m)
                if found:
                    return "off_map", found
        stamp = self._stamp(command.header.stamp_ns, clock_ns)
        if stamp is not None:
            return stamp
        header = command.header
        jump = self.commands.check(header.sender, header.seq, command.command_id, last_command_id)
        return ("command_jump", jump) if jump is not None else None

    def _off_map(self, what: str, x_m: float, y_m: float) -> str | None:
        return off_map(what, x_m, y_m, self.world.width_m, self.world.height_m)

    @staticmethod
    def _stamp(stamp_ns: int, clock_ns: int | None) -> Refusal | None:
        found = stamp_problem(stamp_ns, clock_ns, AHEAD_S)
        return ("stamp", found) if found is not None else None

    def _key(self, message: Any) -> str:
        match message:
            case BidRequest():
                return self.keys.bid_request
            case Intent():
                return self.keys.intent(message.vehicle_id)
            case CameraFrame():
                return self.keys.camera
            case ManualControl():
                return self.keys.manual(message.vehicle_id)
            case Geofence():
                return self.keys.geofence
        return self.keys.command(self.vehicle_id)
