"""The sim's judgement of the geofence (issue 13, item 4), from its true state only.

Every vehicle's body centre at every physics sub-step (the samples the contact check uses,
sim/node.py) inside a keep-out zone (its polygon, and its height band for a quadrotor; a
ground robot's centre is at z = 0) counts one violation. A run with any is not a success
(sim/verdict.py). A fence central sets at run time (`swarm fence`: its Geofence, which the sim
reads like the agents) replaces the scenario's from the tick it arrives. Leaving the keep-in is
not counted here: a kidnap fault does it on purpose, and the agent's report of it is judged from
central's warnings.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from messages.fence import GeofenceSpec

FIRST_KEPT = 20  # the first violations kept with their time, vehicle and zone


@dataclass
class FenceJudge:
    """Counts true positions inside keep-out zones. first: (at_s, vehicle, zone index)."""

    fence: GeofenceSpec
    violations: int = 0
    first: list[tuple[float, int, int]] = field(default_factory=list)
    version: int = 0  # central's run-time Geofence judged (0: the scenario's)

    def replace(self, version: int, fence: GeofenceSpec) -> bool:
        """Central's newer fence is the one judged from now on; False for a resend."""
        if version <= self.version:
            return False
        self.version, self.fence = version, fence
        return True

    def observe(self, at_s: float, ids: Sequence[int], positions_m: np.ndarray) -> None:
        """One sub-step: positions_m (vehicles, 3) true body centres (m, world), in ids' order."""
        if not self.fence.keep_out:
            return
        for vehicle_id, (x_m, y_m, z_m) in zip(ids, positions_m, strict=True):
            zone = self.fence.keep_out_at(float(x_m), float(y_m), float(z_m))
            if zone is not None:
                self.violations += 1
                if len(self.first) < FIRST_KEPT:
                    self.first.append((at_s, vehicle_id, zone))
