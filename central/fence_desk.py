"""Central's geofence desk (issue 13, item 4): the operator's run-time fence (`swarm fence`),
checked, versioned and sent to every agent until each one's state acknowledges it.

A fence is refused (and the operator told why, in central's operator log) when a polygon is
not simple or leaves the map, or when a live vehicle stands (by its state) inside one of its
keep-out zones (it could not plan out). One outside the keep-in comes back on its own.
Otherwise it replaces the fence in force and its version goes up (to the request's seq, the
operator's clock, when that is higher: central's journal keeps no fence); the Geofence goes
out at once and again every RESEND_S while a live vehicle has not reported that version in
its VehicleState. The sim hears it too and judges it from then on (sim/fence.py).
No transport, no clock.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from typing import Any

from central.operator import OperatorDesk, Refused
from central.registry import VehicleRecord
from messages.fence import Geofence, GeofenceSpec, SetGeofence, fence_problems
from messages.header import Stamper
from messages.keys import Keys

_LOG = logging.getLogger("zenswarm.central")
RESEND_S = 1.0  # the Geofence again while a live vehicle has not acknowledged it (sim s)

Out = list[tuple[str, Any]]


def describe(fence: GeofenceSpec) -> str:
    """The fence in words, for the operator log."""
    if not fence.active:
        return "clear the geofence"
    keep_in = f"keep-in of {len(fence.keep_in_m)} vertices" if fence.keep_in_m else "no keep-in"
    return f"set the geofence: {keep_in}, {len(fence.keep_out)} keep-out zones"


class FenceDesk:
    """The run-time fence in force (None: the scenario's), its version and its resends."""

    def __init__(self, keys: Keys, stamper: Stamper, width_m: float, height_m: float) -> None:
        self.keys, self.stamper = keys, stamper
        self.width_m, self.height_m = width_m, height_m
        self.fence: GeofenceSpec | None = None
        self.version = 0
        self._sent_s = -math.inf

    def set(
        self,
        message: SetGeofence,
        operator: OperatorDesk,
        vehicles: Mapping[int, VehicleRecord],
        sim_ns: int,
    ) -> bool:
        """The operator's fence: applied (True) or refused with the reason logged."""

        def apply() -> None:
            self._check(message.fence, vehicles)
            # the request's seq (the operator's clock) when it is higher: a version a central
            # restarted without its fence still gives above the one the agents hold
            version = max(self.version + 1, message.header.seq)
            self.fence, self.version, self._sent_s = message.fence, version, -math.inf
            _LOG.info("geofence version %d: %s", self.version, describe(message.fence))

        return operator.request(message.header, describe(message.fence), sim_ns, apply)

    def _check(self, fence: GeofenceSpec, vehicles: Mapping[int, VehicleRecord]) -> None:
        points = [
            (f"vehicle {v}", f"vehicle {v}", r.state.x_m, r.state.y_m)
            for v, r in sorted(vehicles.items())
            if r.alive and r.state is not None
        ]
        # a vehicle outside the keep-in comes back; one inside a keep-out zone could not plan
        problems = fence_problems(fence, self.width_m, self.height_m, (), 0.0)
        keep_out = GeofenceSpec(keep_out=fence.keep_out)
        problems += fence_problems(keep_out, self.width_m, self.height_m, points, 0.0)
        if problems:
            path, reason = problems[0]
            if path.startswith("geofence."):  # a polygon: name it as the operator gave it
                where = path.removeprefix("geofence.").removesuffix(".polygon_m")
                raise Refused(f"{where}: {reason}")
            raise Refused(reason.split(": it must")[0])  # a vehicle inside a keep-out zone

    def send(self, now_s: float, sim_ns: int, vehicles: Mapping[int, VehicleRecord]) -> Out:
        """The Geofence, when it is new or due again for a live vehicle that lacks it."""
        if self.fence is None or now_s - self._sent_s < RESEND_S:
            return []
        lacking = [
            v
            for v, r in vehicles.items()
            if r.alive and (r.state is None or r.state.fence_version < self.version)
        ]
        if not lacking:
            return []
        self._sent_s = now_s
        key = self.keys.geofence
        header = self.stamper.header(key, sim_ns)
        return [(key, Geofence(header=header, version=self.version, fence=self.fence))]
