"""What central takes from the bus once it has decoded it: the checks only it can make.

The transport has already refused values out of bounds (NaN, inf), senders that are not who
the key says and replays (messages/admission.py). Here, with central's own knowledge:

- its clock is the sim's time as the camera stamps it (CentralNode.sim_ns), and a frame whose
  capture time would move that clock further than the sim can run is refused (ClockGuard);
  a vehicle's stamps never move it (one VehicleState stamped 2**62 made every vehicle look
  silent), and a vehicle's message stamped far ahead of it is refused;
- a vehicle that is not in the scenario's fleet, and a camera target that is not among the
  scenario's targets (the sim shows only those), are unknown: refused;
- a target off the map (a camera fix, an operator's AddTarget) is refused.

A refused message is counted on its key with its reason in the process's Rejections (the
Shell's, so Diagnostics shows it) and central never handles it.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from messages.admission import ClockGuard, Refusal, off_map, stamp_problem
from messages.central import AddTarget
from messages.codec import Rejections
from messages.scenario import MapSpec
from messages.sightings import Sightings
from messages.sim import CameraFrame
from messages.vehicle import Bid, Health, VehicleState

# How far ahead of central's clock (s) a vehicle's stamp may be: the agents stamp with the
# sim time of their newest Sensors, which leads the camera's by its latency and period
# (tenths of a second); 10 s is far above that.
AHEAD_S = 10.0


class CentralInbound:
    """Central's admission: `admit(now_s, key, message, clock_ns)` is True for a message to
    handle; a refused one is counted in `rejections`. now_s: the host's monotonic clock;
    clock_ns: central's sim clock, None before the first camera frame (0 is a clock: the
    first frame's, and forged states stamped an hour ahead at sim time 0 once went through)."""

    def __init__(
        self,
        world: MapSpec,
        vehicle_ids: Iterable[int],
        target_ids: Iterable[str],
        rejections: Rejections | None = None,
    ) -> None:
        self.world = world
        self.vehicle_ids = frozenset(vehicle_ids)
        self.target_ids = frozenset(target_ids)
        self.rejections = rejections if rejections is not None else Rejections()
        self.clock = ClockGuard()

    def admit(self, now_s: float, key: str, message: Any, clock_ns: int | None) -> bool:
        refusal = self._refusal(now_s, message, clock_ns)
        if refusal is None:
            if isinstance(message, CameraFrame):
                self.clock.advance(message.capture_ns, now_s)
            return True
        reason, detail = refusal
        header = getattr(message, "header", None)
        sender = header.sender if header is not None else "?"
        self.rejections.reject(key, sender, detail, reason, accepted=True)
        return False

    def _refusal(self, now_s: float, message: Any, clock_ns: int | None) -> Refusal | None:
        match message:
            case CameraFrame():
                return self._frame(now_s, message)
            case VehicleState() | Bid() | Health() | Sightings():
                if message.vehicle_id not in self.vehicle_ids:
                    known = ", ".join(str(v) for v in sorted(self.vehicle_ids))
                    return "unknown", f"vehicle {message.vehicle_id} is not in the fleet ({known})"
                found = stamp_problem(message.header.stamp_ns, clock_ns, AHEAD_S)
                return ("stamp", found) if found is not None else None
            case AddTarget():
                found = self._off_map(f"target {message.target_id}", message.x_m, message.y_m)
                return ("off_map", found) if found is not None else None
        return None

    def _frame(self, now_s: float, frame: CameraFrame) -> Refusal | None:
        found = self.clock.check(frame.capture_ns, now_s)
        if found is not None:
            return "stamp", found
        for fix in frame.fixes:
            if fix.object_kind != "target":
                continue
            if fix.object_id not in self.target_ids:
                return "unknown", f"target {fix.object_id!r} is not among the scenario's targets"
            where = self._off_map(f"target {fix.object_id}", fix.x_m, fix.y_m)
            if where is not None:
                return "off_map", where
        return None

    def _off_map(self, what: str, x_m: float, y_m: float) -> str | None:
        return off_map(what, x_m, y_m, self.world.width_m, self.world.height_m)
